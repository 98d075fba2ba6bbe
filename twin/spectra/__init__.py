"""Spectra on the twin's 1 nm grid (400-1000 nm): MS bands, PROSPECT-D, materials, colour.

Modules: :mod:`twin.spectra.grid` (the grid, resampling), :mod:`twin.spectra.bands` (the MS
camera's 25 bands, band integration), :mod:`twin.spectra.prospect` (PROSPECT-D leaf R and T),
:mod:`twin.spectra.materials` (scene materials by key, leaves from traits),
:mod:`twin.spectra.colour` (CIE 1931 → white-balanced sRGB). Only numpy loads at import;
scipy loads inside PROSPECT-D.
"""

from twin.spectra.bands import band_qe, band_weights, integrate_bands, load_bands
from twin.spectra.colour import radiance_to_rgb8, reflectance_to_rgb8, rgb_weights
from twin.spectra.grid import PROSPECT_WAVELENGTHS_NM, WAVELENGTHS_NM
from twin.spectra.materials import MATERIAL_KEYS, Material, get_material, leaf_material
from twin.spectra.prospect import LeafSpectra, LeafTraits, prospect_d

__all__ = [
    "MATERIAL_KEYS",
    "PROSPECT_WAVELENGTHS_NM",
    "WAVELENGTHS_NM",
    "LeafSpectra",
    "LeafTraits",
    "Material",
    "band_qe",
    "band_weights",
    "get_material",
    "integrate_bands",
    "leaf_material",
    "load_bands",
    "prospect_d",
    "radiance_to_rgb8",
    "reflectance_to_rgb8",
    "rgb_weights",
]
