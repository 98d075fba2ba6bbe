"""``twin acquire``: run the seed's adaptive acquisition and score it against ground truth.

Writes ``fused.ply`` (the fused plant cloud with RGB and 25-band DN), ``viewpoints.json``
(every viewpoint with its kind, pose, reachability and reason), ``paths.json`` (every executed
joint path), ``coverage.png`` (like the seed's Figure 8), ``acquire.rrd`` and a flat
``metrics.json`` with the seed's Table 1 timings and the coverage of eq. (5).

Coverage is the deliverable's, computed from ``fused.ply`` read back from disk, in two readings
of eq. (5) (:mod:`algorithms.metrics.coverage`):

* ``coverage_rgb`` / ``coverage_rgbms`` (and ``_2mm``): the seed's definition, §2.4.1: "Both
  the fused point clouds and the ground truth were down-sampled using the voxel-grid filter to
  ensure the same spatial occupancy of a single point." The ground truth samples go through the
  fusion's own filter (one centroid per ``fusion_voxel_m`` = 2 mm voxel, on the fused cloud's
  grid at the base origin :data:`FUSION_GRID_ORIGIN_M`), then both clouds' occupied
  ``coverage_voxel_m`` voxels are counted;
* ``coverage_rgb_dense_gt`` / ``coverage_rgbms_dense_gt`` (and ``_2mm``): the dense ground truth
  (0.5 mm samples) counted as it is. A 2 mm fused voxel straddling a 5 mm coverage voxel's face
  puts its centroid in one of them only, while the dense samples fill every 5 mm voxel the
  surface passes through, so even a perfect observation scores below 1 (a tilted leaf: 0.895).

Both are counted on the coverage grid anchored at the base frame's origin
(:data:`COVERAGE_GRID_ORIGIN_M`), with the mean/std/min/max over :data:`N_GRID_ORIGINS` random
grid origins beside them (``coverage_rgb_origins_*``, ``coverage_rgb_dense_gt_origins_*``). The
union of the raw captures' points is reported as ``coverage_*_captures_union`` (seed's reading;
``_dense_gt`` beside it).
"""

from __future__ import annotations

import itertools
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from algorithms.fusion.ply import read_ply_vertices
from algorithms.fusion.voxel import FusedCloud
from algorithms.metrics.coverage import coverage, voxel_filter
from twin.config import AcquisitionConfig, Scenario, load_scenario
from twin.errors import ConfigError
from twin.interfaces import RobotBackend
from twin.outputs import RunDir
from twin.pipeline.acquire import (
    STEPS,
    Acquisition,
    AcquisitionResult,
    Capture,
    filter_plant_cloud,
)
from twin.robot.planning_model import PlanningModel
from twin.scene import Scene
from twin.sim.backend import SimBackend
from twin.strategies import available_strategies, make_strategies
from twin.viz.acquire_figures import coverage_figure

GT_SPACING_M = 0.0005
"""Spacing of the ground-truth "laser scanner" samples [m]: dense enough that every voxel
the surface passes through holds samples, also at the 2 mm voxel."""


def _parse_views(views: str | None, default: tuple[str, ...]) -> tuple[str, ...]:
    """``--views``: comma-separated names of registered view strategies (twin.strategies)."""
    if views is None:
        return default
    chosen = tuple(v.strip() for v in views.split(",") if v.strip())
    allowed = available_strategies()
    bad = [v for v in chosen if v not in allowed]
    if bad or not chosen:
        raise ConfigError(
            f"--views {views!r}: allowed a comma-separated list of the view "
            f"strategies {', '.join(allowed)}"
        )
    return chosen


COVERAGE_GRID_ORIGIN_M = (0.0, 0.0, 0.0)
"""Origin of the coverage voxel grid: the arm's base frame origin [m], where ``fused.ply``
and the ground truth live. Grid-origin spread is reported over :data:`N_GRID_ORIGINS` random
origins in one voxel beside it."""
FUSION_GRID_ORIGIN_M = (0.0, 0.0, 0.0)
"""Origin of the fusion's voxel grid (:class:`~algorithms.fusion.voxel.FusedCloud`'s default,
the base frame origin) [m]: the seed's voxel-grid filter of the ground truth uses the same."""
N_GRID_ORIGINS = 16
FAR_FROM_PLANT_M = 0.02
"""A fused point farther than this from the plant's surface is not plant [m]."""


def _coverage(
    points: np.ndarray,
    gt_points: np.ndarray,
    voxel_m: float,
    origin_m: tuple[float, ...] | np.ndarray = COVERAGE_GRID_ORIGIN_M,
    filter_voxel_m: float | None = None,
) -> float:
    """Eq. (5) on the grid at ``origin_m``; ``filter_voxel_m``: the seed's voxel-grid filter
    of both clouds first (on the fusion's grid), None: the points as given."""
    if len(points) == 0:
        return 0.0
    return float(
        coverage(
            points,
            gt_points,
            voxel_m=voxel_m,
            origin_m=origin_m,
            filter_voxel_m=filter_voxel_m,
            filter_origin_m=FUSION_GRID_ORIGIN_M,
        ).coverage
    )


def fuse_captures(
    captures: list[Capture],
    fusion_voxel_m: float,
    steps: set[str] | None = None,
    cfg: AcquisitionConfig | None = None,
) -> FusedCloud:
    """The voxel fusion of the captures of ``steps`` (all if None; the starting view always),
    as the acquisition fuses them: the same points in the same order, then (given the run's
    ``cfg``) the acquisition's cloud filter with those captures' own views
    (:func:`~twin.pipeline.acquire.filter_plant_cloud`), so the fusion of every capture is the
    acquisition's own fused cloud. ``cfg=None``: the unfiltered fusion."""
    chosen = [
        c
        for c in captures
        if (steps is None or c.step in steps or c.step == "start") and len(c.plant_points)
    ]
    fused = FusedCloud(fusion_voxel_m)
    for c in chosen:
        fused.add_frame(c.plant_points, attributes={"ms_seen": c.ms_seen.astype(float)})
    return fused if cfg is None else filter_plant_cloud(fused, chosen, cfg)


def ms_seen_mask(ms_seen: np.ndarray) -> np.ndarray:
    """Fused voxels the MS camera saw at least once (their mean ``ms_seen`` is > 0)."""
    return np.nan_to_num(np.asarray(ms_seen, dtype=np.float64)) > 0


def combination_coverage(
    result: AcquisitionResult, gt_points: np.ndarray, cfg: AcquisitionConfig
) -> dict[str, tuple[float, float]]:
    """Coverage (RGB, RGB+MS) of the fused cloud of every combination of the steps run (the
    seed's Figure 8).

    Each combination fuses the captures taken at those steps (plus the starting view, which
    every run has) as the acquisition does, filtered with those captures' views
    (:func:`fuse_captures`); later steps were planned from the earlier ones' data, as in the
    seed. Counted by the seed's definition at ``cfg.coverage_voxel_m`` (``gt_points``
    voxel-grid filtered at ``cfg.fusion_voxel_m``; give them filtered already, the filter is
    idempotent).
    """
    voxel_m, fusion_voxel_m = cfg.coverage_voxel_m, cfg.fusion_voxel_m
    run = list(result.steps)
    out: dict[str, tuple[float, float]] = {}
    for r in range(1, len(run) + 1):
        for combo in itertools.combinations(run, r):
            fused = fuse_captures(result.captures, fusion_voxel_m, set(combo), cfg)
            pts = fused.points_m
            seen = ms_seen_mask(fused.attribute("ms_seen")) if len(fused) else np.zeros(0, bool)
            out["+".join(combo)] = (
                _coverage(pts, gt_points, voxel_m, filter_voxel_m=fusion_voxel_m),
                _coverage(pts[seen], gt_points, voxel_m, filter_voxel_m=fusion_voxel_m),
            )
    return out


def union_coverage(
    captures: list[Capture], gt_points: np.ndarray, voxel_m: float, filter_voxel_m: float | None
) -> tuple[float, float]:
    """Coverage (RGB, RGB+MS) of the union of the raw captures' plant points (no fusion);
    ``filter_voxel_m`` as in :func:`_coverage`."""
    pts = [c.plant_points for c in captures if len(c.plant_points)]
    seen = [c.plant_points[c.ms_seen] for c in captures if c.ms_seen.any()]
    return (
        _coverage(np.concatenate(pts), gt_points, voxel_m, filter_voxel_m=filter_voxel_m)
        if pts
        else 0.0,
        _coverage(np.concatenate(seen), gt_points, voxel_m, filter_voxel_m=filter_voxel_m)
        if seen
        else 0.0,
    )


def deliverable_metrics(
    ply_path: Path, gt_points: np.ndarray, voxel_m: float, fusion_voxel_m: float, seed: int
) -> dict[str, float]:
    """Coverage eq. (5) of ``fused.ply`` as written (read back from disk) at ``voxel_m`` and
    2 mm on the grid at :data:`COVERAGE_GRID_ORIGIN_M`, its mean/std/min/max over
    :data:`N_GRID_ORIGINS` random grid origins (uniform in one voxel, drawn from ``seed``), by
    the seed's definition (ground truth ``gt_points`` and the cloud voxel-grid filtered at
    ``fusion_voxel_m`` on the fusion's grid: ``coverage_*``) and against the dense ground truth
    (``coverage_*_dense_gt``); and the share of its points farther than
    :data:`FAR_FROM_PLANT_M` from the ground truth samples (nearest sample)."""
    v = read_ply_vertices(ply_path)
    pts = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)
    seen = ms_seen_mask(v["ms_seen"]) if "ms_seen" in v else np.zeros(len(pts), bool)
    gt_filtered = voxel_filter(gt_points, fusion_voxel_m, FUSION_GRID_ORIGIN_M)
    origins = np.random.default_rng(seed).uniform(0.0, voxel_m, size=(N_GRID_ORIGINS, 3))
    out: dict[str, float] = {}
    for suffix, gt, flt in (("", gt_filtered, fusion_voxel_m), ("_dense_gt", gt_points, None)):
        for key, p in (("rgb", pts), ("rgbms", pts[seen])):
            out[f"coverage_{key}{suffix}"] = _coverage(p, gt, voxel_m, filter_voxel_m=flt)
            out[f"coverage_{key}_2mm{suffix}"] = _coverage(p, gt, 0.002, filter_voxel_m=flt)
            c = np.array([_coverage(p, gt, voxel_m, o, filter_voxel_m=flt) for o in origins])
            out[f"coverage_{key}{suffix}_origins_mean"] = float(c.mean())
            out[f"coverage_{key}{suffix}_origins_std"] = float(c.std())
            out[f"coverage_{key}{suffix}_origins_min"] = float(c.min())
            out[f"coverage_{key}{suffix}_origins_max"] = float(c.max())
    out["gt_points_filtered"] = len(gt_filtered)
    share, p99 = distance_to_plant(pts, gt_points)
    out["fused_share_far_from_plant"] = share
    out["fused_distance_to_plant_p99_m"] = p99
    return out


def distance_to_plant(points_m: np.ndarray, gt_points: np.ndarray) -> tuple[float, float]:
    """Of the (N, 3) cloud ``points_m`` [m]: the share of points farther than
    :data:`FAR_FROM_PLANT_M` from the nearest ground-truth surface sample (``gt_points``,
    same frame) and the 99th percentile of that distance [m] (0, 0 for an empty cloud)."""
    from scipy.spatial import cKDTree

    if not len(points_m):
        return 0.0, 0.0
    dist = cKDTree(gt_points).query(points_m)[0]
    return float(np.mean(dist > FAR_FROM_PLANT_M)), float(np.quantile(dist, 0.99))


def run_acquire(
    scenario_path: str,
    out: str | Path,
    views: str | None = None,
    quiet: bool = False,
    backend: str = "sim",
    robot_host: str = "127.0.0.1",
    robot_ports: tuple[int, int, int] = (30002, 30003, 30004),
    camera_port: int = 30010,
    record: str | Path | None = None,
) -> dict[str, object]:
    """Run the acquisition of ``scenario_path`` on a robot and write its outputs to ``out``.

    ``backend``: ``"sim"`` (the twin in this process) or ``"ur"`` (the UR controller at
    ``robot_host``'s ``robot_ports`` (script, real-time, RTDE), with the cameras of the twin
    served beside ``twin serve-ur`` on ``camera_port``: :func:`twin.hardware.wire_camera.
    twin_hardware_backend`). The acquisition sees only the Protocols and the scenario's
    :class:`PlanningModel`. Scoring needs the plant's ground truth, which no robot reports: the
    job builds it from the same scenario file (the plant is generated from the scenario's seed,
    so it is the plant the served twin renders). ``record``: a new folder that receives a
    recording of everything that passed through the Protocols (:class:`twin.hardware.replay.
    Recorder`), on any backend.

    Progress (stage and how far) goes to stderr through tqdm, unless ``quiet`` or stderr is
    not a terminal.
    """
    t_start = time.perf_counter()
    scenario = load_scenario(scenario_path)
    names = _parse_views(views, tuple(scenario.acquisition.views))
    strategies = make_strategies(names, scenario.acquisition)
    steps = [n for strat in strategies for n in strat.names]
    run = RunDir(out, command="acquire", scenario=scenario, scenario_file=scenario_path)
    robot, scene, model = _open_backend(scenario, backend, robot_host, robot_ports, camera_port)
    driven: RobotBackend = robot
    recorder = None
    if record is not None:
        from twin.hardware.replay import Recorder

        recorder = Recorder(robot, record, source=f"twin acquire --backend {backend}")
        driven = recorder
    bar = progress_bar(len(steps) + 2, f"acquire {scenario.name}", quiet)

    def progress(msg: str) -> None:
        bar.set_postfix_str(msg)
        if msg != "starting view":
            bar.update(1)

    try:
        driven.connect()
        acq = Acquisition(driven, model, scenario.acquisition, scenario.seed, progress=progress)
        result = acq.run(strategies)
        progress("scoring and writing")
        metrics = _score_and_write(run, scenario, scene, robot, result, names, t_start)
        bar.update(1)
    finally:
        bar.close()
        if recorder is not None:
            recorder.flush()
        robot.close()
    return metrics


BACKENDS = ("sim", "ur")


def _open_backend(
    scenario: Scenario, backend: str, host: str, ports: tuple[int, int, int], camera_port: int
) -> tuple[RobotBackend, Scene, PlanningModel]:
    """The robot to drive, the scenario's compiled scene (the plant for the ground truth)
    and the robot's planning model of it (the layout only). The sim is its own scene."""
    if backend == "sim":
        sim = SimBackend(scenario)
        return sim, sim.scene, PlanningModel.from_scene(sim.scene)
    if backend == "ur":
        from twin.hardware.wire_camera import twin_hardware_backend
        from twin.scene import build_scene

        scene = build_scene(scenario)
        model = PlanningModel.from_scene(scene)
        robot = twin_hardware_backend(
            host,
            tcp_T_rgbd=model.tcp_T_rgbd,
            tcp_T_ms=model.tcp_T_ms,
            script_port=ports[0],
            realtime_port=ports[1],
            camera_port=camera_port,
            max_joint_speed_rad_s=scenario.arm.max_joint_speed_rad_s,
        )
        return robot, scene, model
    raise ConfigError(f"--backend {backend!r}: allowed {', '.join(BACKENDS)}")


def progress_bar(total: int, desc: str, quiet: bool) -> tqdm:
    """The stage bar on stderr: off when ``quiet`` or when stderr is not a terminal."""
    return tqdm(
        total=total, desc=desc, unit="stage", disable=True if quiet else None, file=sys.stderr
    )


def _score_and_write(
    run: RunDir,
    scenario: Scenario,
    scene: Scene,
    backend: RobotBackend,
    result: AcquisitionResult,
    names: tuple[str, ...],
    t_start: float,
) -> dict[str, object]:
    """Score the run against the plant's ground truth (from the scenario's ``scene``) and
    write every output."""
    cfg = scenario.acquisition
    gt = scene.plant.sample_surface(GT_SPACING_M, np.random.default_rng(scenario.seed))
    gt_base = scene.base_T_plant.apply(gt.points)
    gt_filtered = voxel_filter(gt_base, cfg.fusion_voxel_m, FUSION_GRID_ORIGIN_M)
    main = combination_coverage(result, gt_filtered, cfg)
    run.write_with(
        "coverage.png",
        lambda p: coverage_figure(
            p, main, f"{scenario.name}: coverage at {cfg.coverage_voxel_m * 1000:g} mm voxels"
        ),
    )
    run.write_with("fused.ply", result.fused.write_ply)
    deliverable = deliverable_metrics(
        run.file("fused.ply"), gt_base, cfg.coverage_voxel_m, cfg.fusion_voxel_m, scenario.seed
    )
    union_rgb, union_rgbms = union_coverage(
        result.captures, gt_filtered, cfg.coverage_voxel_m, cfg.fusion_voxel_m
    )
    union_dense = union_coverage(result.captures, gt_base, cfg.coverage_voxel_m, None)
    _write_viewpoints(run, result)
    run.write_with("acquire.rrd", lambda p: _write_recording(p, scene, result, gt_base))
    sim = backend if isinstance(backend, SimBackend) else None

    legs = [leg for r in result.steps.values() if r.tour for leg in r.tour.legs]
    if result.start.tour:
        legs = result.start.tour.legs + legs
    metrics: dict[str, object] = {
        "scenario": scenario.name,
        "views": ",".join(names),
        **deliverable,
        "coverage_grid_origin": f"base frame origin {tuple(COVERAGE_GRID_ORIGIN_M)} m",
        "coverage_definition": "seed 2.4.1: fused cloud and ground truth both voxel-grid "
        f"filtered at {cfg.fusion_voxel_m * 1000:g} mm (fusion grid at "
        f"{tuple(FUSION_GRID_ORIGIN_M)} m), then counted; _dense_gt: the "
        f"{GT_SPACING_M * 1000:g} mm ground truth samples unfiltered",
        "coverage_rgb_captures_union": union_rgb,
        "coverage_rgbms_captures_union": union_rgbms,
        "coverage_rgb_captures_union_dense_gt": union_dense[0],
        "coverage_rgbms_captures_union_dense_gt": union_dense[1],
        "coverage_voxel_m": cfg.coverage_voxel_m,
        "n_views": len(result.captures),
        "n_unreachable": sum(len(r.unreachable) for r in result.steps.values()),
        "n_path_failures": sum(len(r.tour.skipped) for r in result.steps.values() if r.tour),
        "joint_path_rad": float(sum(leg.joint_path_rad for leg in legs)),
        "exec_time_s": float(sum(leg.execution_time_s for leg in legs)),
        "backend": "sim" if sim is not None else type(backend).__name__,
        "sim_time_s": sim.clock.now_s() if sim is not None else None,
        "backend_clock_s": float(backend.clock.now_s()),
        "planning_s": float(sum(r.planning_s for r in result.steps.values())),
        "path_planning_max_s": float(max((leg.planning_time_s for leg in legs), default=0.0)),
        "collisions": int(sum(leg.collided for leg in legs)),
        "collision_samples_total": sim.arm.collisions_total if sim is not None else None,
        "fused_voxels": len(result.fused),
        "gt_points": len(gt_base),
        "icp_accepted": sum(c.icp_accepted for c in result.captures),
        "wall_time_s": time.perf_counter() - t_start,
    }
    for step in (*STEPS, *(s for s in result.steps if s not in STEPS)):
        r = result.steps.get(step)
        metrics[f"inference_{step}_s"] = r.inference_s if r else None
        metrics[f"planning_{step}_s"] = r.planning_s if r else None
        metrics[f"exec_time_{step}_s"] = r.execution_s if r else None
        metrics[f"n_views_{step}"] = len(r.tour.legs) if r and r.tour else 0
        metrics[f"n_unreachable_{step}"] = len(r.unreachable) if r else 0
    for key, (rgb, rgbms) in main.items():
        metrics[f"coverage_rgb_{key.replace('+', '_')}"] = rgb
        metrics[f"coverage_rgbms_{key.replace('+', '_')}"] = rgbms
    run.add_metrics(metrics)
    return dict(run.metrics)


def _write_viewpoints(run: RunDir, result: AcquisitionResult) -> None:
    """``viewpoints.json``: every viewpoint each step tried, by ``(step, index)``;
    ``paths.json``: every executed (or skipped) leg, its ``viewpoint`` the same index."""
    rows, paths = [], []
    reports = [result.start, *result.steps.values()]
    for r in reports:
        visited = r.visited_indices
        unreachable = {id(vp): why for vp, why in r.unreachable}
        for i, vp in enumerate(r.viewpoints):
            rows.append(
                {
                    "step": r.step,
                    "index": i,
                    "kind": vp.kind,
                    "label": vp.label,
                    "part_id": vp.part_id,
                    "base_T_cam": vp.pose,
                    "reachable": id(vp) not in unreachable,
                    "reason": unreachable.get(id(vp), ""),
                    "visited": i in visited,
                }
            )
        if r.tour:
            for leg in r.tour.legs:
                paths.append(
                    {
                        "step": r.step,
                        "viewpoint": r.viewpoint_index(leg.viewpoint),
                        "planner": leg.planner,
                        "planning_time_s": leg.planning_time_s,
                        "execution_time_s": leg.execution_time_s,
                        "joint_path_rad": leg.joint_path_rad,
                        "collided": leg.collided,
                        "waypoints_rad": leg.waypoints,
                    }
                )
            for tour_index, why in r.tour.skipped:
                paths.append(
                    {"step": r.step, "viewpoint": r.viewpoint_index(tour_index), "skipped": why}
                )
    run.write_json("viewpoints.json", rows)
    run.write_json("paths.json", paths)


def _write_recording(
    path: Path, scene: Scene, result: AcquisitionResult, gt_base: np.ndarray
) -> None:
    from algorithms.kinematics.ur_dh import fk_batch
    from algorithms.motion import densify
    from twin.types import Pose
    from twin.viz.recording import Recording

    rec = Recording(path, app_id="phenotwin_acquire")
    world_T_base = scene.world_T_base
    rec.frame("world/base", world_T_base, 0.1, static=True)
    rec.points("world/base/gt_scan", gt_base, colors=(120, 120, 120), radius_m=0.0005, static=True)
    t = 0.0
    reports = [result.start, *result.steps.values()]
    colours = {
        "start": (200, 200, 200),
        "fvp": (220, 60, 60),
        "vvp": (60, 60, 220),
        "avp": (230, 180, 40),
    }
    for r in reports:
        for vp in r.viewpoints:
            name = (vp.label or str(id(vp))).replace(" ", "_").replace("=", "")
            rec.frame(f"world/base/viewpoints/{r.step}/{name}", Pose(vp.pose), 0.03, static=True)
        if r.tour:
            for k, leg in enumerate(r.tour.legs):
                t += leg.execution_time_s
                rec.set_time(t)
                tcp = fk_batch(densify(leg.waypoints, 0.02))[:, :3, 3]
                rec.line_strips(f"world/base/paths/{r.step}/{k}", [tcp])
    for i, cap in enumerate(result.captures):
        rec.set_time(float(i))
        rec.points(
            f"world/base/captures/{i}",
            cap.plant_points,
            colors=colours.get(cap.step, (160, 60, 200)),
            radius_m=0.0008,
        )
    rec.points(
        "world/base/fused",
        result.fused.points_m,
        colors=np.clip(result.fused.attribute("rgb"), 0, 255).astype(np.uint8),
        radius_m=0.001,
        static=True,
    )
    rec.close()
