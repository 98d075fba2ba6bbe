"""Light: sun position, clear-sky spectral irradiance, sky radiance, drift, analytic reference.

Modules: :mod:`twin.light.sun` (pvlib solar position, world-frame sun direction),
:mod:`twin.light.irradiance` (SPECTRL2 direct-normal and diffuse-horizontal [W m-2 nm-1]),
:mod:`twin.light.sky` (isotropic and CIE clear-sky radiance, view factors),
:mod:`twin.light.drift` (passing-cloud multiplier), :mod:`twin.light.analytic` (radiance of
an unoccluded Lambertian plane). pvlib and pandas load lazily, inside the functions that use
them, so ``import twin.light`` stays light.
"""

from twin.light.analytic import lambertian_plane_radiance, plane_irradiance
from twin.light.drift import IrradianceDrift, drift_multiplier
from twin.light.irradiance import Irradiance, spectral_irradiance
from twin.light.sky import (
    SKY_MODELS,
    ground_irradiance_factor,
    sky_irradiance_unoccluded,
    sky_radiance,
)
from twin.light.sun import SunPosition, sun_direction_world, sun_position

__all__ = [
    "SKY_MODELS",
    "Irradiance",
    "IrradianceDrift",
    "SunPosition",
    "drift_multiplier",
    "ground_irradiance_factor",
    "lambertian_plane_radiance",
    "plane_irradiance",
    "sky_irradiance_unoccluded",
    "sky_radiance",
    "spectral_irradiance",
    "sun_direction_world",
    "sun_position",
]
