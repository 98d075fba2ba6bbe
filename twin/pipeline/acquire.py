"""The seed's adaptive data acquisition (section 2.1, Figure 3), run on any RobotBackend.

Step 0: a long-distance starting view of the plant. Step 1: FVPs on the faces of the AABB of
what was seen (:func:`algorithms.nbv.fixed_viewpoints`). Step 2: VVPs on the fronts of the
leaves' PCA OBBs after region growing, then AVPs by Algorithm 1. Step 3 for every batch:
HPSO ordering over the IK configurations (eq. (1)), RRT paths in a world made of the known
static geometry and the occupancy of everything observed so far, execution at the
joint-speed limit, and a capture (RGB-D + MS) at every viewpoint, fused into one cloud
(eq. (2) + ICP + voxel fusion). The steps are plug-ins (:mod:`algorithms.nbv.strategy`,
registered by name in :mod:`twin.strategies`); every capture is cropped by the pass-through
filter and self-filtered (arm, sensor head, UGV) before it is fused, so the fused cloud and
the steps that read it hold the plant only. Against the time-of-flight camera's mixed pixels,
each depth image loses its flying pixels before back-projection, and the fused cloud is
filtered (:func:`filter_plant_cloud`: free space seen by the other views, then statistical
outliers) before ICP, the steps or ``fused.ply`` read it.

Only sensed data drives the decisions. The acquisition talks to the robot only through the
Protocols of :mod:`twin.interfaces` (joint state from ``Arm.joint_state()``, camera poses from
the frames' ``base_T_cam``, time from ``Clock``); what the robot knows without sensing (its
kinematics, collision model, the known static geometry, where its pot is: the seed crops the
plant with a pass-through filter around it) comes from its
:class:`~twin.robot.planning_model.PlanningModel`. The plant's ground truth is used only by
the sim's job to score (coverage eq. (5)) after the fact.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from algorithms.fusion.backproject import backproject_depth, cam_points_to_base
from algorithms.fusion.camera_projection import visible_pixels
from algorithms.fusion.depth_filter import remove_flying_pixels
from algorithms.fusion.free_space import DepthView, depth_view, free_space_mask
from algorithms.fusion.outliers import chain_mean_neighbour_distance, statistical_inlier_mask
from algorithms.fusion.registration import register_icp
from algorithms.fusion.voxel import FusedCloud
from algorithms.motion import OccupancyMap
from algorithms.nbv import Viewpoint, starting_view
from algorithms.nbv.steps import MIN_CLOUD_POINTS
from algorithms.nbv.strategy import CandidateViews, SensedCloud, ViewStep, ViewStrategy
from twin.errors import PlanningError
from twin.pipeline.planning import (
    PlanningWorld,
    ViewpointIK,
    make_planner,
    seed_planner_rng,
    viewpoint_ik,
)
from twin.pipeline.tour import TourResult, execute_tour, order_viewpoints
from twin.strategies import BUILTIN_STRATEGIES

if TYPE_CHECKING:
    from twin.config import AcquisitionConfig
    from twin.interfaces import RobotBackend
    from twin.robot.planning_model import PlanningModel
    from twin.types import CameraIntrinsics, RGBDFrame, SpectralFrame

STEPS = BUILTIN_STRATEGIES
"""The seed's steps (the registry's built-ins, :mod:`twin.strategies`)."""
ROI_RADIUS_M = 0.22
"""Horizontal radius of the pass-through filter around the pot axis [m]."""
ROI_HEIGHT_M = 0.60
SOIL_CLEARANCE_M = 0.0005
"""Points less than this above the soil surface are soil, not plant [m]."""
SOIL_BAND_M = 0.012
"""Up to this height above the soil, plant points must also be green [m]."""
EXG_THRESHOLD = 0.12
"""Excess-green index 2g - r - b (chromaticities) above which a pixel is vegetation."""
ICP_MAX_CORRECTION_DEG = 2.0
ICP_MAX_SHIFT_M = 0.01
"""ICP may correct the hand-eye pose (eq. (2)) by at most this much; a larger "correction"
is a wrong match (a flat leaf sliding on itself) and is refused rather than fused."""
OCCUPANCY_STRIDE = 4
"""Every n-th depth pixel (in both directions) goes into the occupancy map."""
MS_DEPTH_TOLERANCE_M = 0.01
SELF_FILTER_MARGIN_M = 0.03
KNOWN_GEOMETRY_MARGIN_M = 0.03
START_ELEVATIONS_DEG = (55.0, 70.0, 40.0, 85.0)
START_AZIMUTH_OFFSETS_DEG = (0.0, 35.0, -35.0, 70.0, -70.0)
N_CANDIDATE_VIEWS = 64
"""Candidate views on the view sphere about the plant for steps that choose among them."""
CANDIDATE_TARGET_HEIGHT_M = 0.12
"""Height above the pot axis base of the view sphere's centre (the starting view's target) [m]."""


def excess_green(rgb: NDArray) -> NDArray[np.float64]:
    """Excess-green index ExG = 2g - r - b of (N, 3) colours in chromatic coordinates."""
    c = np.asarray(rgb, dtype=np.float64)
    total = np.maximum(c.sum(axis=1), 1e-9)
    r, g, b = (c / total[:, None]).T
    return 2 * g - r - b


@dataclass
class Capture:
    """One capture: where it was taken and what plant points it added (base frame)."""

    step: str
    viewpoint: Viewpoint
    base_T_cam: NDArray[np.float64]
    plant_points: NDArray[np.float64]
    ms_seen: NDArray[np.bool_]
    icp_accepted: bool
    icp_correction_m: float
    time_s: float
    depth_view: DepthView | None = None
    """The capture's raw depth as the free-space test reads it (:func:`filter_plant_cloud`),
    at the ICP-refined pose; None when carving is off."""


@dataclass
class StepReport:
    """One step's viewpoints (every one it tried, in order), which were unreachable and why,
    and its tour. The tour's ``Leg.viewpoint`` and ``skipped`` indices count the reachable
    viewpoints only; :meth:`viewpoint_index` turns them into indices of ``viewpoints``."""

    step: str
    viewpoints: list[Viewpoint] = field(default_factory=list)
    unreachable: list[tuple[Viewpoint, str]] = field(default_factory=list)
    inference_s: float = 0.0
    ordering_s: float = 0.0
    tour: TourResult | None = None
    skipped_parts: list[str] = field(default_factory=list)
    reachable_indices: list[int] = field(default_factory=list)
    """``viewpoints`` index of each reachable viewpoint, in the order the tour indexes them."""

    def viewpoint_index(self, tour_index: int) -> int:
        """The ``viewpoints`` index of the tour's viewpoint ``tour_index``."""
        return self.reachable_indices[tour_index]

    @property
    def visited_indices(self) -> set[int]:
        """``viewpoints`` indices of the viewpoints a leg reached."""
        if self.tour is None:
            return set()
        return {self.viewpoint_index(leg.viewpoint) for leg in self.tour.legs}

    @property
    def planning_s(self) -> float:
        return self.ordering_s + (self.tour.planning_time_s if self.tour else 0.0)

    @property
    def execution_s(self) -> float:
        return self.tour.execution_time_s if self.tour else 0.0


def filter_plant_cloud(
    cloud: FusedCloud, captures: Sequence[Capture], cfg: AcquisitionConfig
) -> FusedCloud:
    """The voxels of the fused ``cloud`` that survive the cloud-level filters against
    time-of-flight mixed pixels (:func:`filter_fused_cloud`) with the ``captures``' depth
    views. The one filter between the fusion and everything that reads the fused cloud: ICP's
    target, the NBV steps, ``fused.ply`` and the per-step coverage of the job."""
    views = [c.depth_view for c in captures if c.depth_view is not None]
    return filter_fused_cloud(cloud, views, cfg)


def filter_fused_cloud(
    cloud: FusedCloud, views: Sequence[DepthView], cfg: AcquisitionConfig
) -> FusedCloud:
    """The voxels of ``cloud`` that survive the two cloud-level filters against
    time-of-flight mixed pixels, in order:

    1. free space (``cfg.free_space_carving``): fewer than ``cfg.carving_min_views`` of the
       depth ``views`` (:func:`capture_depth_view` of each frame) saw through the voxel
       (:func:`algorithms.fusion.free_space.free_space_mask`, tolerance
       ``cfg.carving_tolerance_m``);
    2. statistics (``cfg.outlier_neighbours`` > 0): the voxel's mean distance to its
       ``outlier_neighbours`` nearest is within ``cfg.outlier_std_ratio`` standard deviations
       of the cloud's, or no larger than inside a one-voxel-wide chain at the fusion's pitch
       ``cfg.fusion_voxel_m`` (:func:`algorithms.fusion.outliers.statistical_inlier_mask` with
       ``floor_m`` = :func:`~algorithms.fusion.outliers.chain_mean_neighbour_distance`: without
       it the threshold fell below the density of stems and leaf edges once carving had removed
       the mixed pixels, and a later view could take true surface away).

    Serves the acquisition (:func:`filter_plant_cloud`) and the whole-plant 3DMPC of
    ``twin run`` (:mod:`twin.pipeline.run_calibration`), so both deliver the same cloud."""
    keep = np.ones(len(cloud), dtype=bool)
    if cfg.free_space_carving and views and len(cloud):
        keep = free_space_mask(
            cloud.points_m, views, cfg.carving_tolerance_m, cfg.carving_min_views
        )
    if cfg.outlier_neighbours > 0 and keep.any():
        idx = np.flatnonzero(keep)
        keep[idx] = statistical_inlier_mask(
            cloud.points_m[idx],
            cfg.outlier_neighbours,
            cfg.outlier_std_ratio,
            floor_m=chain_mean_neighbour_distance(cfg.outlier_neighbours, cfg.fusion_voxel_m),
        )
    return cloud if keep.all() else cloud.select(keep)


def capture_depth_view(
    depth_mm: NDArray, intrinsics: CameraIntrinsics, base_T_cam: NDArray, cfg: AcquisitionConfig
) -> DepthView | None:
    """The free-space test's view of one capture's raw depth image (uint16 mm) at its pose
    ``base_T_cam`` (4, 4) [m] (``cfg.carving_window_px``), or None with carving off."""
    if not cfg.free_space_carving:
        return None
    return depth_view(depth_mm, intrinsics, base_T_cam, window_px=cfg.carving_window_px)


@dataclass
class AcquisitionResult:
    captures: list[Capture]
    steps: dict[str, StepReport]
    fused: FusedCloud
    """The fused plant cloud after :func:`filter_plant_cloud` (what ``fused.ply`` holds)."""
    start: StepReport


class Acquisition:
    """State of one acquisition run: the robot, what is known, what was captured.

    ``backend`` is any :class:`twin.interfaces.RobotBackend` (only its Protocol attributes are
    used), ``model`` the robot's :class:`PlanningModel`, ``cfg`` the scenario's acquisition
    settings and ``seed`` the run's seed (HPSO, Algorithm 1 and OMPL draw from it).
    ``candidate_views``: the views that steps with ``needs_robot_state`` choose among
    (default: :data:`N_CANDIDATE_VIEWS` on the view sphere at the sight distance about the
    pot axis); their IK reachability is computed once, when a step first asks.
    ``multispectral``: capture the MS camera at every view (the default; the seed's RGB-D +
    MS). ``False`` makes depth-and-colour-only captures (the NBV benchmark's sweep fidelity,
    :mod:`twin.pipeline.bench_nbv`): no MS frame is taken, the fused cloud has no ``ms_dn``
    and every point's ``ms_seen`` is 0; everything else is the same.
    ``on_plant_cloud(n, cloud)``: called with every filtered plant cloud :meth:`plant_cloud`
    computes, ``cloud`` holding the first ``n`` captures (read-only; the benchmark scores
    the prefixes of a run on them instead of filtering the same cloud again).
    """

    def __init__(
        self,
        backend: RobotBackend,
        model: PlanningModel,
        cfg: AcquisitionConfig,
        seed: int,
        progress: Callable[[str], None] | None = None,
        candidate_views: Sequence[Viewpoint] | None = None,
        multispectral: bool = True,
        on_plant_cloud: Callable[[int, FusedCloud], None] | None = None,
    ) -> None:
        self.backend = backend
        self.multispectral = bool(multispectral)
        self.model = model
        self.cfg = cfg
        self.rng = np.random.default_rng(seed)
        seed_planner_rng(seed)
        self.occupancy = OccupancyMap(
            self.cfg.occupancy_voxel_m, inflation_radius_m=self.cfg.occupancy_inflation_m
        )
        self.world = PlanningWorld(model, self.occupancy)
        self.planner = make_planner(self.world, self.cfg)
        self.fused = FusedCloud(self.cfg.fusion_voxel_m)
        self.captures: list[Capture] = []
        self._progress = progress or (lambda _msg: None)
        self.pot_axis_base = model.pot_axis_base
        self._candidate_views = None if candidate_views is None else list(candidate_views)
        self._candidates: CandidateViews | None = None
        self._plant_cloud: tuple[int, FusedCloud] | None = None
        self._on_plant_cloud = on_plant_cloud

    # ------------------------------------------------------------------ sensing
    def plant_cloud(self) -> FusedCloud:
        """The fused plant cloud of every capture so far, filtered against mixed pixels
        (:func:`filter_plant_cloud`): what ICP registers to, what the steps see and what the
        run writes. ``self.fused`` is the unfiltered accumulator behind it."""
        n = len(self.captures)
        if self._plant_cloud is None or self._plant_cloud[0] != n:
            self._plant_cloud = (n, filter_plant_cloud(self.fused, self.captures, self.cfg))
            if self._on_plant_cloud is not None:
                self._on_plant_cloud(n, self._plant_cloud[1])
        return self._plant_cloud[1]

    def _plant_mask(self, base_points: NDArray, rgb: NDArray | None = None) -> NDArray[np.bool_]:
        """The pass-through filter: a cylinder above the soil around the pot axis.

        Within :data:`SOIL_BAND_M` of the soil surface, where leaf tips of a rosette lie on
        the ground, a point is kept only if it is green (excess-green index of its colour
        above :data:`EXG_THRESHOLD`), the usual colour segmentation of plant from soil.
        """
        d = base_points - self.pot_axis_base
        radial = np.hypot(d[:, 0], d[:, 1])
        inside = (radial < ROI_RADIUS_M) & (d[:, 2] > SOIL_CLEARANCE_M) & (d[:, 2] < ROI_HEIGHT_M)
        if rgb is None:
            return inside & (d[:, 2] > SOIL_BAND_M)
        return inside & ((d[:, 2] > SOIL_BAND_M) | (excess_green(rgb) > EXG_THRESHOLD))

    def _on_the_arm(self, base_points: NDArray, q: NDArray) -> NDArray[np.bool_]:
        """Self-filter: points the cameras saw on the arm itself at configuration ``q`` [rad]
        (the arm and its sensor head, from the planning model's spheres)."""
        from scipy.spatial import cKDTree

        mine = np.zeros(len(base_points), dtype=bool)
        if len(base_points) == 0:
            return mine
        centres, radii = self.model.arm_spheres(q)
        tree = cKDTree(base_points)
        for c, r in zip(centres, radii, strict=True):
            mine[tree.query_ball_point(c, r + SELF_FILTER_MARGIN_M)] = True
        return mine

    def _on_the_robot(
        self, base_points: NDArray, candidates: NDArray[np.bool_], q: NDArray
    ) -> NDArray[np.bool_]:
        """Which of the ``candidates`` points lie on the robot itself at ``q`` [rad]: the
        arm, its sensor head (:meth:`_on_the_arm`) or the UGV (:meth:`_on_known_static`).
        Applied to every capture before fusion, so the fused cloud and the NBV steps see the
        plant only."""
        out = np.zeros(len(base_points), dtype=bool)
        idx = np.flatnonzero(candidates)
        if idx.size:
            pts = base_points[idx]
            out[idx] = self._on_the_arm(pts, q) | self._on_known_static(pts)
        return out

    def _on_known_static(self, base_points: NDArray) -> NDArray[np.bool_]:
        """Points on geometry the planner already knows from the model (the ground and the
        UGV's own body): MuJoCo checks those exactly, voxels would only blur them."""
        return self.model.on_known_static(base_points, KNOWN_GEOMETRY_MARGIN_M)

    def _ms_visibility(
        self, cam_points: NDArray, plant: NDArray[np.bool_], ms: SpectralFrame, rgbd_T_ms: NDArray
    ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """Which points the MS camera sees (N,), and the dark-subtracted DN (P, 25) of the P
        ``plant`` points in their order (NaN where unseen).

        Points (RGB-D camera frame) are projected into the MS camera at ``rgbd_T_ms`` (4, 4)
        [m] beside the RGB-D camera (the two frames' poses, both by eq. (2)); a
        z-buffer of all the frame's points at MS resolution rejects points hidden from the MS
        camera's slightly different viewpoint. Only plant points count as seen.
        """
        intr = ms.intrinsics
        hits = visible_pixels(
            cam_points,
            np.linalg.inv(rgbd_T_ms),
            intr,
            intr.width,
            intr.height,
            depth_tolerance_m=MS_DEPTH_TOLERANCE_M,
            distortion=intr.distortion,
        )
        seen = hits.seen & plant
        on_plant = np.flatnonzero(plant)
        dn = np.full((on_plant.size, ms.dn.shape[0]), np.nan)
        rows = np.flatnonzero(seen[on_plant])
        uu, vv = hits.pixels[on_plant[rows]].T
        dn[rows] = (ms.dn[:, vv, uu].astype(np.float64) - ms.dark_dn[:, vv, uu]).T
        return seen, dn

    def filtered_depth(self, depth_mm: NDArray) -> NDArray:
        """``depth_mm`` without its flying pixels (``cfg.flying_pixel_jump_rel`` over a
        ``cfg.flying_pixel_window_px`` window), as every capture is filtered first."""
        return remove_flying_pixels(
            depth_mm, self.cfg.flying_pixel_jump_rel, self.cfg.flying_pixel_window_px
        )

    def plant_points(self, base_points: NDArray, rgb: NDArray | None, q: NDArray) -> NDArray:
        """Which of a frame's points (N, 3) [m, base frame] are plant: the pass-through filter
        (and excess green near the soil, given ``rgb``) minus what the self-filter puts on the
        robot at joint state ``q`` [rad]."""
        plant = self._plant_mask(base_points, rgb)
        plant &= ~self._on_the_robot(base_points, plant, q)
        return plant

    def capture(self, step: str, viewpoint: Viewpoint) -> Capture:
        """Capture RGB-D + MS (RGB-D only without ``multispectral``) here, fuse the plant
        points, update the occupancy map.

        The depth image loses its flying pixels first (``cfg.flying_pixel_jump_rel`` over a
        ``cfg.flying_pixel_window_px`` window: a pixel with a neighbour that much nearer is a
        time-of-flight mixed pixel or the far surface's rim); every later use (the pass-through
        and self filters, ICP, the MS visibility, the fusion and the occupancy map) sees the
        filtered points only. Measured on the tomato's first FVP frame (0.8 m, mixed pixels
        on): plant points > 20 mm from the plant 15.1 % unfiltered, 2.6 % / 1.6 % at 3 % with
        a 3 × 3 / 5 × 5 window, 0.07 % at 2 % and 5 × 5. What a single image cannot tell
        (mixed pixels of a structure with no pure pixel, a band wider than the window) the
        free-space test across views removes (:meth:`plant_cloud`); the capture keeps its raw
        depth for it, at the ICP-refined pose."""
        t0 = time.perf_counter()
        q = self.backend.arm.joint_state().positions
        rgbd: RGBDFrame = self.backend.rgbd.capture()
        ms: SpectralFrame | None = self.backend.ms.capture() if self.multispectral else None
        depth_mm = self.filtered_depth(rgbd.depth_mm)
        bp = backproject_depth(
            depth_mm, rgbd.intrinsics, attributes={"rgb": rgbd.rgb.astype(np.float64)}
        )
        base_T_cam = rgbd.base_T_cam.matrix  # eq. (2), applied by the backend
        base_points = cam_points_to_base(bp.points_m, base_T_cam, np.eye(4))
        plant = self.plant_points(base_points, bp.attributes["rgb"], q)
        icp_ok, shift = False, 0.0
        target = self.plant_cloud()
        if plant.sum() >= 50 and len(target) >= 200:
            icp = register_icp(
                bp.points_m[plant],
                target.points_m,
                init_T=base_T_cam,
                max_correspondence_m=self.cfg.icp_max_correspondence_m,
                min_fitness=self.cfg.icp_min_fitness,
                voxel_m=0.004,
                max_correction_deg=ICP_MAX_CORRECTION_DEG,
                max_point_shift_m=ICP_MAX_SHIFT_M,
                min_rmse_reduction=self.cfg.icp_min_rmse_reduction or None,
            )
            if icp.accepted:
                icp_ok, shift = True, float(icp.max_point_shift_m)
                base_T_cam = np.asarray(icp.transformation)
                base_points = bp.points_m @ base_T_cam[:3, :3].T + base_T_cam[:3, 3]
        if ms is not None:
            rgbd_T_ms = np.linalg.inv(rgbd.base_T_cam.matrix) @ ms.base_T_cam.matrix
            seen, dn = self._ms_visibility(bp.points_m, plant, ms, rgbd_T_ms)
        else:  # a depth-and-colour-only capture: nothing is seen by the MS camera
            seen, dn = np.zeros(len(plant), dtype=bool), None
        keep = np.flatnonzero(plant)
        if keep.size:
            attributes = {"rgb": bp.attributes["rgb"][keep]}
            if dn is not None:
                attributes["ms_dn"] = dn
            attributes["ms_seen"] = seen[keep].astype(np.float64)
            self.fused.add_frame(base_points[keep], attributes=attributes)
        self.update_occupancy(bp.pixels, base_points, q, base_T_cam[:3, 3])
        cap = Capture(
            step,
            viewpoint,
            base_T_cam,
            base_points[keep],
            seen[keep],
            icp_ok,
            shift,
            time.perf_counter() - t0,
            capture_depth_view(rgbd.depth_mm, rgbd.intrinsics, base_T_cam, self.cfg),
        )
        self.captures.append(cap)
        return cap

    def update_occupancy(
        self, pixels: NDArray, base_points: NDArray, q: NDArray, camera_origin: NDArray
    ) -> None:
        """Integrate one depth frame into the occupancy map the planner reads: every
        :data:`OCCUPANCY_STRIDE`-th pixel's point (``pixels`` (N, 2) u, v and ``base_points``
        (N, 3) [m], base frame, as back-projected), less what the self-filter puts on the arm
        at ``q`` [rad] and on the known static geometry, ray-cast from ``camera_origin`` (3,)
        [m]. The one occupancy update of every capture, and of any other depth frame a job
        takes on the same robot (the reference tour's)."""
        sub = pixels[:, 0] % OCCUPANCY_STRIDE == 0
        sub &= pixels[:, 1] % OCCUPANCY_STRIDE == 0
        scan = base_points[sub]
        scan = scan[~self._on_the_arm(scan, q) & ~self._on_known_static(scan)]
        self.occupancy.integrate(scan, camera_origin)

    # ------------------------------------------------------------------ planning
    def _reachable(
        self, report: StepReport, viewpoints: list[Viewpoint]
    ) -> tuple[list[Viewpoint], list[ViewpointIK]]:
        ok_vp, ok_ik = [], []
        offset = len(report.viewpoints)
        report.viewpoints.extend(viewpoints)
        for i, vp in enumerate(viewpoints):
            ik = viewpoint_ik(self.world, vp.pose)
            if ik.reachable:
                ok_vp.append(vp)
                ok_ik.append(ik)
                report.reachable_indices.append(offset + i)
            else:
                report.unreachable.append((vp, ik.reason))
        return ok_vp, ok_ik

    def visit(self, report: StepReport, viewpoints: list[Viewpoint]) -> None:
        """Order the reachable viewpoints by HPSO, plan, drive and capture at each."""
        reachable, iks = self._reachable(report, viewpoints)
        if not reachable:
            return
        t0 = time.perf_counter()
        ordering = order_viewpoints(
            [ik.configurations for ik in iks],
            self.backend.arm.joint_state().positions,
            self.cfg,
            self.rng,
        )
        report.ordering_s = time.perf_counter() - t0

        def arrived(i: int) -> None:
            self.capture(report.step, reachable[i])

        report.tour = execute_tour(
            self.backend.arm,
            self.planner,
            ordering,
            self.cfg,
            on_arrival=arrived,
            candidates=[ik.configurations for ik in iks],
        )

    # ------------------------------------------------------------------ the seed's steps
    def start_view(self) -> StepReport:
        """The long-distance starting view (Step 1 of Figure 3) from the robot's side.

        Directions are tried from the robot toward the plant's far side and up, the first
        one the arm can reach without known collisions wins; every one tried is reported.
        """
        report = StepReport("start")
        target = self.pot_axis_base + np.array([0.0, 0.0, 0.12])
        toward = np.arctan2(-self.pot_axis_base[1], -self.pot_axis_base[0])
        candidates = []
        for elev_deg in START_ELEVATIONS_DEG:
            for daz_deg in START_AZIMUTH_OFFSETS_DEG:
                az, el = toward + np.radians(daz_deg), np.radians(elev_deg)
                direction = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
                candidates.append(starting_view(target, direction, self.cfg.start_distance_m))
        for vp in candidates:
            ik = viewpoint_ik(self.world, vp.pose)
            if ik.reachable:
                self.visit(report, [vp])
                break
            report.viewpoints.append(vp)
            report.unreachable.append((vp, ik.reason))
        if not self.captures:
            reason = report.unreachable[-1][1] if report.unreachable else "the path failed"
            raise PlanningError(
                f"no starting view of the plant at {self.cfg.start_distance_m} m "
                f"is reachable ({len(candidates)} directions tried; last: "
                f"{reason}); move the UGV closer or shorten "
                "acquisition.start_distance_m"
            )
        return report

    def candidates(self) -> CandidateViews:
        """The candidate views and their collision-free IK configurations (computed once)."""
        if self._candidates is None:
            from algorithms.nbv.bench_steps import view_sphere_candidates

            views = (
                self._candidate_views
                if self._candidate_views is not None
                else view_sphere_candidates(
                    self.pot_axis_base + np.array([0.0, 0.0, CANDIDATE_TARGET_HEIGHT_M]),
                    self.cfg.sight_distance_m,
                    N_CANDIDATE_VIEWS,
                )
            )
            iks = [viewpoint_ik(self.world, vp.pose) for vp in views]
            self._candidates = CandidateViews(
                tuple(
                    Viewpoint(ik.base_T_cam, vp.kind, vp.target, vp.part_id, vp.score, vp.label)
                    for vp, ik in zip(views, iks, strict=True)
                ),
                tuple(ik.configurations for ik in iks),
            )
        return self._candidates

    def _sensed(self, step: ViewStep | None = None) -> SensedCloud:
        cloud = self.plant_cloud()
        if len(cloud) < MIN_CLOUD_POINTS:
            raise PlanningError(
                f"only {len(cloud)} plant voxels observed so far; the "
                "plant is not in view (check the pot position and the views)"
            )
        if not getattr(step, "needs_robot_state", False):
            return SensedCloud(cloud.points_m, self.cfg.sight_distance_m, len(self.captures))
        return SensedCloud(
            cloud.points_m,
            self.cfg.sight_distance_m,
            len(self.captures),
            occupancy=self.occupancy,
            joint_state_rad=self.backend.arm.joint_state().positions,
            candidates=self.candidates(),
            visited_base_T_cam=tuple(c.base_T_cam for c in self.captures),
        )

    def run_step(self, step: ViewStep, budget_left: int | None = None) -> StepReport:
        """One NBV step: propose from the fused cloud so far, then order, plan, drive and
        capture (at most ``budget_left`` views)."""
        report = StepReport(step.name)
        t0 = time.perf_counter()
        proposal = step.propose(self._sensed(step), self.rng)
        report.inference_s = time.perf_counter() - t0
        report.skipped_parts = list(proposal.notes)
        viewpoints = list(proposal.viewpoints)
        if budget_left is not None:
            viewpoints = viewpoints[: max(budget_left, 0)]
        self.visit(report, viewpoints)
        return report

    def run(
        self, strategies: Sequence[ViewStrategy | str] = BUILTIN_STRATEGIES
    ) -> AcquisitionResult:
        """The starting view, then every step of ``strategies`` (or registered names,
        :mod:`twin.strategies`) in order, each strategy within its view budget."""
        from twin.strategies import make_strategy

        resolved = [make_strategy(s, self.cfg) if isinstance(s, str) else s for s in strategies]
        names = [n for strat in resolved for n in strat.names]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup or "start" in names:
            raise PlanningError(
                f"step {(dup or ['start'])[0]!r} would run twice; each step "
                "name may appear once (and 'start' is the starting view's)"
            )
        self._progress("starting view")
        start = self.start_view()
        reports: dict[str, StepReport] = {}
        for strat in resolved:
            used = 0
            for step in strat.steps:
                self._progress(step.name)
                left = None if strat.max_views is None else strat.max_views - used
                report = reports[step.name] = self.run_step(step, left)
                used += len(report.tour.legs) if report.tour else 0
        return AcquisitionResult(self.captures, reports, self.plant_cloud(), start)
