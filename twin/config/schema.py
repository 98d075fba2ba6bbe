"""The scenario schema: frozen dataclasses, one per TOML table.

Frames: the *world* frame has z up with its origin on the ground; the UGV stands at
``(ugv.x_m, ugv.y_m)`` with heading ``ugv.yaw_deg`` (world +x is yaw 0); the arm's *base* frame
sits on the UGV deck at ``ugv.arm_mount_m`` (UGV frame). Camera poses are reported as
``base_T_cam``. Plant, pot, reference and panel positions are world coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, TypeVar

from algorithms.ordering.dispatch import DEFAULT_ORDERING_METHOD, OrderingMethod
from twin.strategies import BUILTIN_STRATEGIES

Species = Literal["perilla", "tomato", "rapeseed"]
SkyModel = Literal["isotropic", "brightening", "cie_overcast"]
BandResponse = Literal["mosaic", "gaussian"]
Planner = Literal["rrtconnect", "rrt"]
LeafSurface = Literal["wax_lobe", "lambertian"]
HemisphereSurface = Literal["lambertian", "ptfe"]
OrderingMetric = Literal["wrapped", "unwrapped"]

SCHEMA_VERSION = 1
GROUND_HALF_M = 2.0
"""Half edge of the square ground the twin models [m] (``twin.scene.props.add_ground``); a
scenario file's objects must stand on it (``twin.config.plausibility``)."""
WORLD_HALF_M = 10.0
"""Bound of every world coordinate a key may hold [m]; the loader's per-key check."""
_T = TypeVar("_T")


def _f(default: _T, doc: str, **bounds: float) -> _T:
    """A dataclass field with a default, a one-line ``doc`` (units) and loader bounds."""
    return field(default=default, metadata={"doc": doc, **bounds})


@dataclass(frozen=True)
class PlantConfig:
    """Which plant to grow; ``None`` fields take the species preset (``twin.plants.presets``)."""

    species: Species = _f("tomato", "plant species")
    position_m: tuple[float, ...] = _f(
        (0.72, 0.0),
        "pot centre on the ground (x, y) [m], world",
        length=2,
        min=-WORLD_HALF_M,
        max=WORLD_HALF_M,
    )
    yaw_deg: float = _f(0.0, "rotation of the plant about its stem [deg]", min=-360.0, max=360.0)
    leaf_count: int | None = _f(
        None,
        "number of leaves (compound leaves for tomato; perilla: even, opposite pairs)",
        min=1,
        max=40,
    )
    leaf_length_m: float | None = _f(
        None,
        "lamina length of the largest leaf (tomato: its terminal leaflet) [m]",
        gt=0.0,
        max=0.5,
    )
    height_m: float | None = _f(
        None, "plant height: top of the highest organ above the soil [m]", gt=0.0, max=1.0
    )
    curl: float | None = _f(
        None, "leaf curl/midrib fold strength, 0 flat .. 1 strong", min=0.0, max=1.0
    )
    leaf_angle_deg: float | None = _f(
        None,
        "petiole insertion angle from vertical of the "
        "oldest leaves [deg]; younger leaves stand more erect",
        min=0.0,
        max=120.0,
    )
    cab_young_ug_cm2: float | None = _f(
        None, "chlorophyll a+b of the youngest leaf [µg/cm²]", min=1.0, max=120.0
    )
    cab_old_ug_cm2: float | None = _f(
        None, "chlorophyll a+b of the oldest leaf [µg/cm²]", min=1.0, max=120.0
    )
    mesh_resolution: int = _f(
        12, "lamina mesh density; rows along a blade scale with it", min=4, max=64
    )
    leaf_surface: LeafSurface = _f(
        "wax_lobe",
        "leaf reflection: 'wax_lobe' (PROSPECT-D "
        "diffuse + the cuticle's specular lobe, default) or "
        "'lambertian' (ablation)",
    )
    leaf_specular_albedo: float = _f(
        0.03,
        "albedo k_s of the leaf wax lobe [-] (Fresnel at "
        "normal incidence, cuticle n ~1.42; twin.spectra."
        "materials.LEAF_WAX_SPECULAR_ALBEDO)",
        min=0.0,
        max=0.1,
    )
    leaf_specular_exponent: float = _f(
        20.0,
        "Blinn-Phong exponent of the leaf wax lobe [-] (2/sigma^2 - 2, slope RMS sigma ~0.3)",
        min=1.0,
        max=1000.0,
    )


@dataclass(frozen=True)
class UGVConfig:
    """The vehicle's planar pose and the arm's mount on its deck."""

    x_m: float = _f(0.0, "UGV centre x [m], world", min=-WORLD_HALF_M, max=WORLD_HALF_M)
    y_m: float = _f(0.0, "UGV centre y [m], world", min=-WORLD_HALF_M, max=WORLD_HALF_M)
    yaw_deg: float = _f(0.0, "UGV heading [deg], 0 = world +x", min=-360.0, max=360.0)
    size_m: tuple[float, ...] = _f(
        (0.80, 0.60, 0.40), "chassis box length, width, height [m]", length=3, min=0.2, max=2.0
    )
    arm_mount_m: tuple[float, ...] = _f(
        (0.25, 0.0, 0.40), "arm base position in the UGV frame [m]", length=3, min=-1.0, max=1.5
    )


@dataclass(frozen=True)
class ArmConfig:
    """UR5 settings."""

    max_joint_speed_rad_s: float = _f(
        1.55, "joint-speed limit of every move [rad/s] (seed)", gt=0.0, max=3.15
    )
    home_rad: tuple[float, ...] = _f(
        (0.0, -1.9, 1.9, -1.57, -1.57, 0.0),
        "the 'home' keyframe [rad]",
        length=6,
        min=-6.2832,
        max=6.2832,
    )
    collision_margin_m: float = _f(
        0.005, "extra clearance added to collision capsules [m]", min=0.0, max=0.02
    )


@dataclass(frozen=True)
class LayoutConfig:
    """Pot, reference hemisphere and flat panel (world frame)."""

    pot_radius_m: float = _f(0.07, "pot top radius [m]", min=0.02, max=0.3)
    pot_height_m: float = _f(
        0.12, "pot height; the soil surface is at its rim [m]", min=0.02, max=0.6
    )
    hemisphere_position_m: tuple[float, ...] = _f(
        (0.62, -0.30, 0.25),
        "centre of the hemisphere's flat base [m]",
        length=3,
        min=-WORLD_HALF_M,
        max=WORLD_HALF_M,
    )
    hemisphere_diameter_m: float = _f(
        0.10, "Teflon hemisphere diameter [m] (seed: 100 mm)", min=0.02, max=0.5
    )
    panel_position_m: tuple[float, ...] = _f(
        (0.62, 0.30, 0.25),
        "centre of the flat reference panel's top [m]",
        length=3,
        min=-WORLD_HALF_M,
        max=WORLD_HALF_M,
    )
    panel_size_m: float = _f(0.10, "flat reference panel edge [m]", min=0.02, max=0.5)
    hemisphere_surface: HemisphereSurface = _f(
        "lambertian",
        "Teflon hemisphere reflection: 'lambertian' (default) or 'ptfe' (PTFE's "
        "measured view-angle dependence, BRF 1.06 at nadir to 0.88 grazing)",
    )


@dataclass(frozen=True)
class LightConfig:
    """Sun, sky and ground (``twin.light``)."""

    latitude_deg: float = _f(30.27, "site latitude [deg] (Hangzhou)", min=-90.0, max=90.0)
    longitude_deg: float = _f(120.12, "site longitude [deg]", min=-180.0, max=180.0)
    altitude_m: float = _f(10.0, "site altitude [m]", min=-500.0, max=9000.0)
    time: str = _f("2023-05-25T11:00:00+08:00", "ISO-8601 time with UTC offset")
    world_x_azimuth_deg: float = _f(
        180.0, "compass azimuth of world +x [deg] (0 north, 90 east)", min=-360.0, max=360.0
    )
    sky: SkyModel = _f("isotropic", "sky radiance distribution")
    ground_albedo: float = _f(
        0.2,
        "broadband ground albedo used by spectrl2 and the ground-reflected term",
        min=0.0,
        max=1.0,
    )
    aerosol_turbidity_500nm: float = _f(0.1, "aerosol optical depth at 500 nm", min=0.0, max=2.0)
    precipitable_water_cm: float = _f(1.42, "precipitable water [cm]", min=0.0, max=10.0)
    ozone_cm: float = _f(0.31, "ozone column [atm-cm]", min=0.0, max=1.0)
    drift_amplitude: float = _f(
        0.0, "relative irradiance drift amplitude (passing clouds)", min=0.0, max=0.9
    )
    drift_period_s: float = _f(120.0, "period of the irradiance drift [s]", min=1.0, max=86400.0)
    glazing_transmittance: float = _f(
        1.0,
        "greenhouse cover: share of the sun and sky light it lets through [-] (1: open field)",
        min=0.0,
        max=1.0,
    )
    glazing_diffuse_fraction: float = _f(
        0.0,
        "greenhouse cover: share of the transmitted "
        "direct beam it scatters into diffuse light [-] (the "
        "glass's haze)",
        min=0.0,
        max=1.0,
    )
    indirect_samples: int = _f(
        0,
        "one bounce of indirect light: rays per pixel and side (0: "
        "off; the render then costs several times more)",
        min=0,
        max=256,
    )


@dataclass(frozen=True)
class RGBDConfig:
    """Azure Kinect model (colour 1280×720 + NFOV unbinned depth)."""

    depth_min_m: float = _f(
        0.45,
        "depth working range start [m]: the spec (and the seed) say "
        "0.50 m; the rig's recorded frame holds valid depth from 0.451 m",
        min=0.05,
        max=10.0,
    )
    depth_max_m: float = _f(3.86, "depth working range end [m] (seed)", min=0.1, max=10.0)
    depth_noise_mm_at_1m: float = _f(
        1.5, "depth noise σ at 1 m [mm], grows with distance²", min=0.0, max=100.0
    )
    grazing_limit_deg: float = _f(
        80.0, "depth is invalid beyond this incidence angle [deg]", gt=0.0, max=90.0
    )
    calibration_file: str = _f(
        "",
        "Azure Kinect calibration JSON (the SDK's format) giving "
        "both cameras' intrinsics and the depth-to-colour extrinsic; "
        "empty = the seed unit's (assets/kinect/nominal_calibration.json)",
    )
    tof_mixed_pixels: bool = _f(
        True,
        "time-of-flight edges: mix the returns inside a depth "
        "pixel at discontinuities, as the real sensor does (false: "
        "delete the far-side pixel instead); the acquisition removes "
        "them with its flying-pixel filter",
    )
    tof_modulation_mhz: float = _f(
        200.0, "modulation frequency of the phasor mixture [MHz]", gt=0.0
    )
    tof_min_coherence: float = _f(
        0.5,
        "mixed pixels whose phasor coherence |Σa·e^(jφ)|/Σa "
        "falls below this are invalidated (the Kinect's confidence "
        "filter) [-]",
        min=0.0,
        max=1.0,
    )
    tof_footprint_px: float = _f(
        0.0,
        "width of a depth pixel in colour pixels for the sub-pixel rays; 0 = fx_colour / fx_depth",
        min=0.0,
    )


@dataclass(frozen=True)
class MSConfig:
    """XIMEA MQ022MG-CM 25-band snapshot camera model."""

    hfov_deg: float = _f(16.0, "horizontal field of view [deg] (seed)", min=1.0, max=90.0)
    width: int = _f(409, "image width [px] (seed)", min=8, max=2048)
    height: int = _f(216, "image height [px] (seed)", min=8, max=2048)
    bit_depth: int = _f(10, "ADC bit depth (the real rig saved 8-bit)", min=8, max=16)
    exposure_ms: float = _f(0.0, "exposure [ms]; 0 chooses it automatically", min=0.0, max=1000.0)
    read_noise_e: float = _f(12.0, "read noise σ [e-]", min=0.0, max=1000.0)
    dark_current_e_s: float = _f(40.0, "dark current [e-/s]", min=0.0, max=1e6)
    full_well_e: float = _f(10000.0, "full-well capacity [e-]", min=100.0, max=1e7)
    cam_T_ms_translation_m: tuple[float, ...] = _f(
        (0.06, 0.0, 0.0),
        "MS camera origin in the RGB camera frame [m]",
        length=3,
        min=-0.3,
        max=0.3,
    )
    band_response: BandResponse = _f(
        "mosaic",
        "band response model: mosaic (primary peak, "
        "Fabry-Pérot next order, out-of-band floor, mosaic "
        "crosstalk and sensor QE of "
        "assets/spectra/ms_response.toml) or gaussian (primary "
        "peak only)",
    )
    spectral_correction: bool = _f(
        False,
        "apply the vendor-style 25×25 spectral correction "
        "matrix to the dark-subtracted DN (mosaic response only)",
    )


@dataclass(frozen=True)
class SensorsConfig:
    rgbd: RGBDConfig = field(default_factory=RGBDConfig)
    ms: MSConfig = field(default_factory=MSConfig)
    noise: bool = _f(True, "add sensor noise (false: noiseless expected values)")
    hand_eye_error_mm: tuple[float, ...] = _f(
        (0.0, 0.0, 0.0),
        "sim only: the sensor head's "
        "true pose is off the hand-eye calibration by "
        "this translation in the colour camera frame "
        "[mm]; frames still report the nominal pose",
        length=3,
        min=-50.0,
        max=50.0,
    )
    hand_eye_error_deg: tuple[float, ...] = _f(
        (0.0, 0.0, 0.0),
        "sim only: ... and by this rotation vector in the colour camera frame [deg]",
        length=3,
        min=-10.0,
        max=10.0,
    )
    ms_extrinsic_error_mm: tuple[float, ...] = _f(
        (0.0, 0.0, 0.0),
        "sim only: the MS camera's "
        "true pose is off its extrinsic "
        "(cam_T_ms) by this translation in the MS "
        "frame [mm]",
        length=3,
        min=-50.0,
        max=50.0,
    )
    ms_extrinsic_error_deg: tuple[float, ...] = _f(
        (0.0, 0.0, 0.0),
        "sim only: ... and by this rotation vector in the MS frame [deg]",
        length=3,
        min=-10.0,
        max=10.0,
    )
    joint_encoder_offset_rad: tuple[float, ...] = _f(
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        "sim only: what each joint's encoder reads above the "
        "true angle, base to wrist 3 [rad]; the robot servos and "
        "reports the readings, so the arm stands at the "
        "commanded angles minus these and its reported flange "
        "pose is off by them",
        length=6,
        min=-0.05,
        max=0.05,
    )
    capture_delay_ms: float = _f(
        0.0,
        "sim only: a frame carries the pose the robot reported "
        "this long before the exposure, which happens where the "
        "arm arrived [ms]",
        min=0.0,
        max=1000.0,
    )
    capture_delay_deceleration_rad_s2: float = _f(
        1.4,
        "sim only: how the arm ends its move in the capture-delay "
        "model: braking at this rate [rad/s²] (URScript movej's "
        "default acceleration, 1.4), or 0: at full speed up to the "
        "end, as the sim times its moves",
        min=0.0,
        max=100.0,
    )


@dataclass(frozen=True)
class AcquisitionConfig:
    """The seed's adaptive acquisition (``twin acquire``)."""

    views: tuple[str, ...] = _f(
        BUILTIN_STRATEGIES,
        "view strategies to run, in order: the seed's fvp, vvp, avp or "
        "any registered in twin.strategies",
    )
    sight_distance_m: float = _f(0.5, "camera-to-target distance [m] (seed)", min=0.1, max=2.0)
    start_distance_m: float = _f(
        0.75, "distance of the long-distance starting view [m]", min=0.1, max=3.0
    )
    coverage_voxel_m: float = _f(0.005, "voxel edge for coverage eq. (5) [m]", min=0.001, max=0.1)
    planner: Planner = _f("rrtconnect", "OMPL planner")
    planner_time_s: float = _f(1.0, "planning time limit per path [s]", gt=0.0, max=600.0)
    hpso_iterations: int = _f(300, "HPSO iterations", min=1, max=100000)
    hpso_particles: int = _f(48, "HPSO swarm size", min=2, max=10000)
    ordering: OrderingMethod = _f(
        DEFAULT_ORDERING_METHOD,
        "viewpoint-ordering method on eq. (1): 'gtsp_ils' (default, "
        "iterated local search), 'hpso' (the seed's), 'lkh', "
        "'ortools', '2opt', 'nearest', 'unsorted'",
    )
    ordering_metric: OrderingMetric = _f(
        "unwrapped",
        "joint distance of eq. (1): 'unwrapped' "
        "is what the arm travels; 'wrapped' takes J mod 2π "
        "literally as the seed writes it, which misjudges "
        "moves across 0 and ±π on a ±2π arm",
    )
    fusion_voxel_m: float = _f(0.002, "voxel edge of the fused cloud [m]", min=0.0005, max=0.1)
    flying_pixel_jump_rel: float = _f(
        0.02,
        "flying-pixel filter on every depth image: a pixel with a "
        "neighbour within flying_pixel_window_px nearer by more than "
        "this share of its depth gives no point [-] (0.02: the largest "
        "step of one surface at the 80° grazing limit over 2 px, "
        "2·tan 80°/fx ≈ 0.019 at fx 605 px)",
        gt=0.0,
        max=1.0,
    )
    flying_pixel_window_px: int = _f(
        2, "radius of the flying-pixel filter's window [px] (2: 5 × 5)", min=1, max=10
    )
    free_space_carving: bool = _f(
        True,
        "multi-view free-space test of the fused cloud: a fused voxel "
        "that another view saw through (measured depth behind it in its "
        "whole carving window) is removed before the NBV steps see the "
        "cloud and before fused.ply is written",
    )
    carving_tolerance_m: float = _f(
        0.01,
        "a view sees through a point when its depth there exceeds the "
        "point's by more than this [m] (≫ the depth noise, 0.4 mm at "
        "0.5 m, and the ICP residual; below the 20 mm outlier distance)",
        min=0.0,
        max=0.5,
    )
    carving_window_px: int = _f(
        3,
        "the view must see through the point in every pixel within this "
        "radius of its projection [px] (3: 7 × 7, 6 mm at 0.5 m; absorbs "
        "registration error and leaf-edge rounding)",
        min=0,
        max=10,
    )
    carving_min_views: int = _f(
        1, "views that must see through a fused voxel before it is removed", min=1, max=100
    )
    outlier_neighbours: int = _f(
        20,
        "statistical outlier removal of the fused cloud after carving: "
        "the k nearest voxels whose mean distance is compared (0: off)",
        min=0,
        max=1000,
    )
    outlier_std_ratio: float = _f(
        2.0,
        "a fused voxel whose mean k-neighbour distance exceeds the "
        "cloud's mean by this many standard deviations, and that inside a "
        "one-voxel-wide chain of fused voxels, is removed [-]",
        gt=0.0,
        max=100.0,
    )
    icp_max_correspondence_m: float = _f(
        0.01, "ICP max correspondence distance [m]", gt=0.0, max=1.0
    )
    icp_min_fitness: float = _f(
        0.3, "ICP refinement is refused below this fitness", min=0.0, max=1.0
    )
    icp_min_rmse_reduction: float = _f(
        0.25,
        "ICP refinement is refused unless it cuts the inlier RMSE by "
        "this share of its value at the hand-eye pose [-] (0: any "
        "reduction; at the true pose the tomato's frames slid 3-4 mm "
        "for a 0-17 % cut)",
        min=0.0,
        max=0.99,
    )
    occupancy_inflation_m: float = _f(0.01, "occupancy-map inflation radius [m]", min=0.0, max=0.5)
    occupancy_voxel_m: float = _f(0.02, "occupancy-map voxel edge [m]", min=0.005, max=0.5)


@dataclass(frozen=True)
class StudyConfig:
    """The plants of ``twin run``'s chlorophyll study (seed §2.4, §3.3-3.4): the scenario's
    own plant (seed ``seed``) and ``plants - 1`` more of the same species, grown from the seeds
    ``seed + 1, seed + 2, ...`` (or ``seeds`` when given), each acquired in the same cell
    under the same light, so the reference acquisition and its NeREF serve them all."""

    plants: int = _f(10, "plants in the study, the scenario's own included", min=1, max=100)
    seeds: tuple[int, ...] = _f(
        (),
        "seeds of the other study plants (empty: seed+1, seed+2, ...)",
        min=0,
        max=2**32 - 1,
    )
    views: tuple[str, ...] = _f(
        ("fvp", "vvp"),
        "view strategies of the other study plants' acquisitions (the scenario's own plant "
        "takes acquisition.views)",
    )
    rois_per_plant: int = _f(6, "ROIs sampled per plant (seed §2.4.2: six)", min=1, max=40)
    roi_radius_m: float = _f(0.008, "ROI disc radius, a leaf clip's spot [m]", gt=0.0, max=0.05)
    min_rois: int = _f(
        60, "usable ROIs a species needs before its PLSR is reported", min=2, max=10000
    )
    plsr_max_components: int = _f(
        10, "largest PLSR component count tried by cross-validation", min=1, max=25
    )
    neref_model: Literal["sh", "baseline"] = _f("sh", "NeREF model trained by twin run")
    neref_max_time_s: float = _f(
        240.0, "NeREF training wall-clock budget in twin run [s]", gt=0.0, max=86400.0
    )
    reference_azimuth_step_deg: float = _f(
        15.0, "azimuth step of the reference grid in twin run [deg] (seed: 15)", gt=0.0, max=90.0
    )
    reference_pixel_stride: int = _f(
        2, "every k-th hemisphere pixel kept in the NeREF dataset", min=1, max=64
    )


@dataclass(frozen=True)
class Scenario:
    """A whole scenario file."""

    schema_version: int = _f(SCHEMA_VERSION, "scenario schema version", required=True)
    name: str = _f("unnamed", "scenario name")
    seed: int = _f(0, "master random seed", min=0, max=2**32 - 1)
    plant: PlantConfig = field(default_factory=PlantConfig)
    ugv: UGVConfig = field(default_factory=UGVConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    layout: LayoutConfig = field(default_factory=LayoutConfig)
    light: LightConfig = field(default_factory=LightConfig)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    acquisition: AcquisitionConfig = field(default_factory=AcquisitionConfig)
    study: StudyConfig = field(default_factory=StudyConfig)

    def __post_init__(self) -> None:
        if self.schema_version != SCHEMA_VERSION:
            raise ValueError(
                f"schema_version = {self.schema_version} is not supported; "
                f"allowed: {SCHEMA_VERSION}"
            )
        from twin.strategies import available_strategies

        allowed = available_strategies()
        bad = [v for v in (*self.acquisition.views, *self.study.views) if v not in allowed]
        if bad:
            raise ValueError(
                f"acquisition.views or study.views has {bad[0]!r}; allowed: "
                f"{', '.join(repr(a) for a in allowed)} (twin.strategies)"
            )
