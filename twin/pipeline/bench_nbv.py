"""``twin bench nbv``: every NBV strategy × plant × seed cell on the twin, resumable.

A *cell* runs the acquisition (:class:`~twin.pipeline.acquire.Acquisition`: the starting view,
then one strategy of :mod:`twin.strategies` cut at ``budget`` views) on the species' scenario
(``scenarios/<plant>.toml``) with the cell's seed, and scores every prefix of its captures
against the plant's ground truth (sim only) the way ``twin acquire`` scores the deliverable:
the voxel fusion of the captures (:func:`~twin.pipeline.acquire_job.fuse_captures`), coverage
eq. (5) on the base-frame grid at the scenario's voxel (5 mm) and at 2 mm, RGB and RGB+MS.
One row per view (view 0 is the starting view): coverage, the observed coverage
(``coverage_seen_*``: of the union of the views' own plant points so far, before fusion and the
cloud filters; never decreasing, :class:`~algorithms.metrics.coverage.CumulativeCoverage`),
Chamfer distance of the fused cloud to the ground-truth samples, cumulative eq. (1) joint
path of the executed legs, execution time on the sim clock, compute time split into
inference (the steps' ``propose``, including the candidate views' IK the first time a step
needs them) and planning (ordering and path planning), and the unreachable and failed
(path-planning) views so far (the last row also counts those of steps that added no view).

Cells run on an executor (:mod:`twin.pipeline.bench_nbv_executors`): ``local`` (``workers``
spawned processes; this process for one) or ``ray`` (a Ray cluster, ``--ray-address``); each
finished cell is written atomically as ``cells/<strategy>__<plant>__s<seed>.json`` under
``out``, so a killed sweep loses no finished cell and a re-run skips them (a cell that failed
is written with its error and also skipped; delete its file to retry). The oracle
(``oracle``) is greedy on the true coverage gain (ground truth handed to its constructor
here, on the sim side): an UPPER REFERENCE, flagged ``reference = true`` in every row.

Fidelity (:data:`FIDELITY`): ``full`` captures as ``twin acquire`` does (colour/depth
1280 × 720, MS 409 × 216). ``sweep`` takes depth-and-colour-only captures: the colour/depth
camera at half resolution (640 × 360, the same field of view, noise and pipeline) and no MS
frame at all (the RGB+MS coverage columns are NaN; everything else is what the sweep had with
the MS camera, bit for bit). The colour image stays: the pass-through filter reads its excess
green near the soil. Planning, the candidate views and the information-gain rays are the same
at both.

Outputs: ``table.parquet`` (the tidy table), ``summary.csv`` / ``summary.md`` and figures
(:mod:`twin.pipeline.bench_nbv_summary`), a flat ``metrics.json``.
"""

from __future__ import annotations

import json
import sys
import time
import traceback
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twin.errors import ConfigError
from twin.outputs import atomic_write

if TYPE_CHECKING:
    from twin.config.schema import AcquisitionConfig
    from twin.pipeline.bench_nbv_executors import CellExecutor


@dataclass(frozen=True)
class Fidelity:
    """What a cell captures: the colour/depth camera at 1/``rgbd_factor`` of the scenario's
    resolution (the same field of view), and the MS camera or not (``multispectral``; without
    it the RGB+MS coverage columns are NaN)."""

    rgbd_factor: int
    multispectral: bool


FIDELITY = {"full": Fidelity(1, True), "sweep": Fidelity(2, False)}
"""The ``--fidelity`` settings (module docstring)."""
FIDELITIES = tuple(FIDELITY)
SCENARIOS_DIR = Path(__file__).resolve().parents[2] / "scenarios"
SPECIES = ("perilla", "tomato", "rapeseed")
ORACLE = "oracle"
TIMING_COLUMNS = ("capture_s", "inference_s", "planning_s", "cell_wall_s", "cell_cpu_s")
"""Columns that depend on the machine's speed (excluded from determinism checks).
``exec_time_s`` is on the sim clock and deterministic. ``cell_cpu_s`` is the CPU time of the
cell's process (all its threads) [s]: on a shared machine a steadier measure of the work than
the wall time. Both are 0 for a cell scored on another cell's run (its record's
``derived_from``: :func:`run_cells`), whose own columns carry the time."""
CHAMFER_SAMPLES = 20_000
"""Ground-truth samples used for the Chamfer distance (a seeded subset) [count]."""


@dataclass(frozen=True)
class Cell:
    """One strategy × plant × seed run with ``budget`` views at ``fidelity``."""

    strategy: str
    plant: str
    seed: int
    budget: int
    fidelity: str = "sweep"

    @property
    def key(self) -> str:
        return f"{self.strategy}__{self.plant}__s{self.seed}"


def _scenario(cell: Cell) -> Any:
    from twin.config import load_scenario

    scenario = load_scenario(str(SCENARIOS_DIR / f"{cell.plant}.toml"))
    return replace(scenario, seed=cell.seed)


def _reduce_rgbd(backend: Any, factor: int) -> None:
    """Render the sim's colour/depth camera at 1/``factor`` resolution (the same FOV)."""
    from twin.types import CameraIntrinsics

    k = backend.rgbd.model.intrinsics()
    w, h = k.width // factor, k.height // factor
    sx, sy = w / k.width, h / k.height
    backend.rgbd.model._intrinsics = CameraIntrinsics(
        w, h, k.fx * sx, k.fy * sy, (k.cx + 0.5) * sx - 0.5, (k.cy + 0.5) * sy - 0.5, k.distortion
    )


def _strategy(cell: Cell, cfg: Any, gt_base: Any) -> Any:
    from twin.strategies import make_strategy
    from twin.strategies_bench import BENCH_STRATEGIES, oracle_strategy

    if cell.strategy == ORACLE:
        return oracle_strategy(gt_base, cfg.coverage_voxel_m, cell.budget)
    if cell.strategy in BENCH_STRATEGIES:
        return BENCH_STRATEGIES[cell.strategy](cfg, cell.budget)
    return replace(make_strategy(cell.strategy, cfg), max_views=cell.budget)


def voxel_representatives(points_m: Any, voxel_m: float) -> Any:
    """One point per occupied voxel of the coverage grid (its centre): the same eq. (5)
    voxel set as ``points_m`` (:func:`algorithms.metrics.coverage.coverage` counts voxels),
    so the coverage of any cloud against it is the coverage against ``points_m``, with far
    fewer points to voxelise for each of a run's views."""
    from algorithms.fusion.voxel import occupied_keys, voxel_centers
    from twin.pipeline.acquire_job import COVERAGE_GRID_ORIGIN_M

    keys = occupied_keys(points_m, voxel_m, COVERAGE_GRID_ORIGIN_M)
    return voxel_centers(keys, voxel_m, COVERAGE_GRID_ORIGIN_M)


def running_fusions(
    captures: Sequence[Any],
    fusion_voxel_m: float,
    cfg: AcquisitionConfig | None = None,
    known: Mapping[int, Any] | None = None,
) -> Any:
    """After each capture, the voxel fusion of the captures so far: one cloud grown frame by
    frame, the same sums in the same order as
    :func:`~twin.pipeline.acquire_job.fuse_captures` of that prefix, and (given the run's
    ``cfg``) passed through the acquisition's cloud filter with that prefix's views
    (:func:`~twin.pipeline.acquire.filter_plant_cloud`), so that each prefix is scored on the
    cloud the acquisition would deliver after that many views (a test checks both).

    ``known``: the filtered clouds the acquisition computed itself, by prefix length
    (``Acquisition(on_plant_cloud=...)``). Where every capture of the prefix added plant
    points, the acquisition filtered the same points with the same views, so its cloud is the
    one this would compute, and it is taken as it is (a test); the other prefixes are fused
    and filtered here."""
    from twin.pipeline.acquire import filter_plant_cloud
    from twin.pipeline.acquire_job import fuse_captures

    fused = fuse_captures([], fusion_voxel_m)
    chosen: list[Any] = []
    added = 0
    for k, c in enumerate(captures):
        if len(c.plant_points):
            chosen.append(c)
        if cfg is not None and known is not None and len(chosen) == k + 1 and k + 1 in known:
            yield known[k + 1]
            continue
        for frame in chosen[added:]:
            fused.add_frame(frame.plant_points, attributes={"ms_seen": frame.ms_seen.astype(float)})
        added = len(chosen)
        yield fused if cfg is None else filter_plant_cloud(fused, chosen, cfg)


@dataclass(frozen=True)
class PlantSetup:
    """What every cell of one scenario (plant, seed, fidelity) shares, built once per worker
    process (:func:`plant_setup`): the compiled scene, the renderer on it (tessellation,
    Embree scenes, sky/ground visibility bake), the planning model and the ground truth
    (surface samples in the base frame, their Chamfer subset as a k-d tree and one point per
    occupied voxel at the coverage voxel and at 2 mm). Read-only in use: a cell builds its own
    backend (MjData, clock, arm, cameras with the scenario's noise seed) on the shared scene
    and renderer; a test checks that a cached set-up gives the uncached cell's rows."""

    scene: Any
    renderer: Any
    model: Any
    gt_base: Any
    gt_tree: Any
    gt_5mm: Any
    gt_2mm: Any


PLANT_SETUP_CACHE_SIZE = 2
"""Set-ups a worker keeps (least recently used dropped): the sweep hands out cells grouped by
plant and seed (:func:`sweep`), so with two workers a worker rarely sees more than two
scenarios interleaved [count]."""
_PLANT_SETUPS: OrderedDict[str, PlantSetup] = OrderedDict()


def scenario_key(scenario: Any) -> str:
    """The cache key of a scenario: a digest of its whole content (every field's repr)."""
    import hashlib

    return hashlib.sha256(repr(scenario).encode()).hexdigest()


def build_plant_setup(scenario: Any) -> PlantSetup:
    """A :class:`PlantSetup` built from scratch for ``scenario``."""
    import numpy as np
    from scipy.spatial import cKDTree

    from twin.pipeline.acquire_job import GT_SPACING_M
    from twin.robot.planning_model import PlanningModel
    from twin.scene import build_scene
    from twin.sensors.renderer import scenario_renderer

    scene = build_scene(scenario)
    renderer = scenario_renderer(scene, scene.make_data(), scenario)
    model = PlanningModel.from_scenario(scenario)
    gt = scene.plant.sample_surface(GT_SPACING_M, np.random.default_rng(scenario.seed))
    gt_base = scene.base_T_plant.apply(gt.points)
    gt_base.setflags(write=False)
    sub = np.random.default_rng(scenario.seed).choice(
        len(gt_base), min(CHAMFER_SAMPLES, len(gt_base)), replace=False
    )
    voxel = scenario.acquisition.coverage_voxel_m
    return PlantSetup(
        scene,
        renderer,
        model,
        gt_base,
        cKDTree(gt_base[np.sort(sub)]),
        voxel_representatives(gt_base, voxel),
        voxel_representatives(gt_base, 0.002),
    )


def plant_setup(scenario: Any, cache: bool = True) -> PlantSetup:
    """The :class:`PlantSetup` of ``scenario``: from this process's cache (keyed by
    :func:`scenario_key`, :data:`PLANT_SETUP_CACHE_SIZE` entries) or built and cached;
    ``cache=False`` builds a fresh one and leaves the cache alone."""
    if not cache:
        return build_plant_setup(scenario)
    key = scenario_key(scenario)
    if key in _PLANT_SETUPS:
        _PLANT_SETUPS.move_to_end(key)
        return _PLANT_SETUPS[key]
    setup = build_plant_setup(scenario)
    _PLANT_SETUPS[key] = setup
    while len(_PLANT_SETUPS) > PLANT_SETUP_CACHE_SIZE:
        _PLANT_SETUPS.popitem(last=False)
    return setup


def run_cell(cell: Cell, cache: bool = True) -> dict[str, object]:
    """Run one cell; returns ``{"cell": ..., "status": "ok", "rows": [...]}``. ``cache``: take
    the scenario's set-up from this process's cache (:func:`plant_setup`)."""
    return run_cells(cell, (), cache)[0]


def run_cells(
    cell: Cell, followers: Sequence[Cell] = (), cache: bool = True
) -> list[dict[str, object]]:
    """Run ``cell`` and return its record, then one record per cell of ``followers``: cells of
    the same plant, seed, budget and fidelity whose strategy's steps are the first steps of
    ``cell``'s (:func:`plan_runs`, :func:`twin.strategies_bench.prefix_leader`), scored on
    the first views of this run instead of being run again. A step proposes from what was
    sensed before it, with the budget left by the steps before it, so a follower's own run
    makes the same views (a test compares the two); its record says ``derived_from`` and its
    ``cell_wall_s`` / ``cell_cpu_s`` are 0 (it cost nothing beyond the leader's run, whose
    record carries the time)."""
    import numpy as np
    from scipy.spatial import cKDTree

    from algorithms.metrics.coverage import CumulativeCoverage
    from twin.pipeline.acquire import Acquisition
    from twin.pipeline.acquire_job import COVERAGE_GRID_ORIGIN_M, _coverage, ms_seen_mask
    from twin.sim.backend import SimBackend

    t0, cpu0 = time.perf_counter(), time.process_time()
    scenario = _scenario(cell)
    cfg = scenario.acquisition
    strategy = None if cell.strategy == ORACLE else _strategy(cell, cfg, None)
    setup = plant_setup(scenario, cache)
    backend = SimBackend(scenario, scene=setup.scene, renderer=setup.renderer)
    fidelity = FIDELITY[cell.fidelity]
    if fidelity.rgbd_factor != 1:
        _reduce_rgbd(backend, fidelity.rgbd_factor)
    model = setup.model
    gt_base = setup.gt_base
    if strategy is None:
        strategy = _strategy(cell, cfg, gt_base)
    clouds: dict[int, Any] = {}
    backend.connect()
    try:
        acq = Acquisition(
            backend,
            model,
            cfg,
            scenario.seed,
            multispectral=fidelity.multispectral,
            on_plant_cloud=clouds.__setitem__,
        )
        result = acq.run([strategy])
    finally:
        backend.close()
    gt_tree, gt_5mm, gt_2mm = setup.gt_tree, setup.gt_5mm, setup.gt_2mm
    nan = float("nan")
    scores: list[dict[str, object]] = []

    def views_seen() -> list[Any]:  # what the views saw, at the coverage voxel and at 2 mm
        return [
            CumulativeCoverage(gt_5mm, cfg.coverage_voxel_m, COVERAGE_GRID_ORIGIN_M),
            CumulativeCoverage(gt_2mm, 0.002, COVERAGE_GRID_ORIGIN_M),
        ]

    seen_rgb, seen_rgbms = views_seen(), views_seen()
    fusions = running_fusions(result.captures, cfg.fusion_voxel_m, cfg, clouds)
    for cap, fused in zip(result.captures, fusions, strict=True):
        observed = [c.add(cap.plant_points) for c in seen_rgb]
        observed_ms = [c.add(cap.plant_points[cap.ms_seen]) for c in seen_rgbms]
        pts = fused.points_m
        seen = ms_seen_mask(fused.attribute("ms_seen")) if len(fused) else np.zeros(0, bool)
        d_fwd = cKDTree(pts).query(gt_tree.data)[0].mean() if len(pts) else float("nan")
        d_bwd = gt_tree.query(pts)[0].mean() if len(pts) else float("nan")
        scores.append(
            {
                "coverage_rgb": _coverage(pts, gt_5mm, cfg.coverage_voxel_m),
                "coverage_rgbms": _coverage(pts[seen], gt_5mm, cfg.coverage_voxel_m)
                if fidelity.multispectral
                else nan,
                "coverage_rgb_2mm": _coverage(pts, gt_2mm, 0.002),
                "coverage_rgbms_2mm": _coverage(pts[seen], gt_2mm, 0.002)
                if fidelity.multispectral
                else nan,
                "chamfer_m": float(0.5 * (d_fwd + d_bwd)),
                "coverage_seen_rgb": observed[0],
                "coverage_seen_rgbms": observed_ms[0] if fidelity.multispectral else nan,
                "coverage_seen_rgb_2mm": observed[1],
                "coverage_seen_rgbms_2mm": observed_ms[1] if fidelity.multispectral else nan,
            }
        )
    reports = list(result.steps.values())
    rows_of = {cell: cell_rows(cell, result, reports, scores)}
    for other in followers:
        names = [s.name for s in _strategy(other, cfg, gt_base).steps]
        if [r.step for r in reports[: len(names)]] != names[: len(reports)]:
            raise RuntimeError(f"{other.strategy}'s steps are not the first of {cell.strategy}'s")
        rows_of[other] = cell_rows(other, result, reports[: len(names)], scores)
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    records: list[dict[str, object]] = []
    for c, rows in rows_of.items():
        own = c == cell
        for row in rows:
            row["cell_wall_s"] = wall if own else 0.0
            row["cell_cpu_s"] = cpu if own else 0.0
        record: dict[str, object] = {"cell": asdict(c), "status": "ok", "rows": rows}
        if not own:
            record["derived_from"] = cell.strategy
        records.append(record)
    return records


def cell_rows(
    cell: Cell, result: Any, reports: Sequence[Any], scores: Sequence[Mapping[str, object]]
) -> list[dict[str, object]]:
    """The table rows of ``cell`` from an acquisition ``result`` whose step reports
    ``reports`` (in order, a prefix of the run's) are the cell's: one row per view of the
    starting view and those steps, with ``scores`` (per capture: coverage, Chamfer) and the
    cumulative path, times and unreachable/failed counts (the last row also counts the steps
    that added no view)."""
    legs = list(result.start.tour.legs) if result.start.tour else []
    per_view_step = ["start"] * len(legs)
    for r in reports:
        if r.tour:
            legs += r.tour.legs
            per_view_step += [r.step] * len(r.tour.legs)
    by_step = {r.step: r for r in reports}
    step_views = {r.step: max(len(r.tour.legs), 1) if r.tour else 1 for r in reports}
    rows: list[dict[str, object]] = []
    path = exec_t = capture = infer = plan = 0.0
    unreachable = failed = 0
    counted: set[str] = set()
    for k, leg in enumerate(legs):
        step = per_view_step[k]
        path += leg.joint_path_rad
        exec_t += leg.execution_time_s
        plan += leg.planning_time_s
        r = by_step.get(step, result.start)
        if step not in counted:
            counted.add(step)
            unreachable += len(r.unreachable)
            failed += len(r.tour.skipped) if r.tour else 0
            plan += r.ordering_s
        infer += r.inference_s / step_views.get(step, 1) if step != "start" else 0.0
        capture += result.captures[k].time_s
        rows.append(
            {
                "strategy": cell.strategy,
                "plant": cell.plant,
                "seed": cell.seed,
                "view": k,
                "step": step,
                "reference": cell.strategy == ORACLE,
                "fidelity": cell.fidelity,
                "budget": cell.budget,
                **scores[k],
                "joint_path_rad": float(path),
                "exec_time_s": float(exec_t),
                "capture_s": float(capture),
                "inference_s": float(infer),
                "planning_s": float(plan),
                "n_unreachable": unreachable,
                "n_failed": failed,
                "collisions": int(sum(lg.collided for lg in legs[: k + 1])),
            }
        )
    late = [r for r in reports if r.step not in counted]  # steps that added no view
    if rows and late:
        rows[-1]["n_unreachable"] = unreachable + sum(len(r.unreachable) for r in late)
        rows[-1]["n_failed"] = failed + sum(len(r.tour.skipped) for r in late if r.tour)
    return rows


def failed_record(cell: Cell, exc: BaseException) -> dict[str, object]:
    """The record of a cell that raised ``exc`` (or whose worker died): written like a
    finished cell, so the sweep goes on and a re-run skips it."""
    return {
        "cell": asdict(cell),
        "status": "failed",
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": "".join(traceback.format_exception(exc)),
        "rows": [],
    }


@dataclass(frozen=True)
class CellRun:
    """One acquisition of a sweep: ``cell``, and the ``followers`` scored on its first views
    (:func:`run_cells`)."""

    cell: Cell
    followers: tuple[Cell, ...] = ()


def plan_runs(cells: Sequence[Cell]) -> list[CellRun]:
    """The acquisitions that make ``cells``: a cell whose seed pipeline is the start of
    another's in ``cells`` (same plant, seed, budget and fidelity;
    :func:`twin.strategies_bench.prefix_leader`) is scored on that one's run, every other
    cell runs on its own; in the order of ``cells``' leaders."""
    from twin.strategies_bench import prefix_leader

    def scenario(c: Cell) -> tuple[str, int, int, str]:
        return (c.plant, c.seed, c.budget, c.fidelity)

    present: dict[tuple[str, int, int, str], set[str]] = {}
    for c in cells:
        present.setdefault(scenario(c), set()).add(c.strategy)
    followers: dict[Cell, list[Cell]] = {}
    leaders: list[Cell] = []
    for c in cells:
        leader = prefix_leader(c.strategy, present[scenario(c)])
        if leader is None:
            leaders.append(c)
        else:
            followers.setdefault(replace(c, strategy=leader), []).append(c)
    return [CellRun(c, tuple(followers.get(c, ()))) for c in leaders]


def _safe_run(cell: Cell) -> dict[str, object]:
    """:func:`run_cell`, with a failure returned as a record (the sweep goes on)."""
    return _safe_runs(CellRun(cell))[0]


def _safe_runs(run: CellRun) -> list[dict[str, object]]:
    """:func:`run_cells` of ``run``; a failure is returned as the leader's failed record
    alone (its followers then run on their own: :func:`sweep`)."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        return run_cells(run.cell, run.followers)
    except Exception as exc:  # recorded per cell, by design
        return [failed_record(run.cell, exc)]


def cell_path(out: Path, cell: Cell) -> Path:
    return out / "cells" / f"{cell.key}.json"


def _write_cell(out: Path, record: dict[str, object]) -> None:
    cell = Cell(**record["cell"])  # type: ignore[arg-type]
    atomic_write(cell_path(out, cell), lambda p: p.write_text(json.dumps(record, indent=1)))


def parse_names(text: str, allowed: Sequence[str], what: str) -> tuple[str, ...]:
    """A comma-separated list, every name among ``allowed`` (an unknown one lists them)."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in allowed]
    if bad or not names:
        raise ConfigError(
            f"--{what} {text!r}: {bad[0] if bad else 'empty'!r} is unknown; "
            f"allowed: {', '.join(allowed)}"
        )
    return names


def bench_strategy_names() -> tuple[str, ...]:
    from twin.strategies import available_strategies

    return (*available_strategies(), ORACLE)


def sweep(
    cells: Sequence[Cell],
    out: Path,
    workers: int = 2,
    quiet: bool = True,
    executor: CellExecutor | None = None,
) -> list[dict[str, object]]:
    """Run every cell not finished under ``out`` on ``executor`` (default: ``workers`` local
    processes, or this process for 1; :mod:`twin.pipeline.bench_nbv_executors`), write each
    as it finishes (a cell that raised, or whose worker died, as a failed record); returns
    every cell's record, finished before or now. Cells of a seed pipeline that another cell's
    pipeline begins with are scored on that run (:func:`plan_runs`); where that run fails,
    they run on their own."""
    from tqdm import tqdm

    from twin.pipeline.bench_nbv_executors import make_executor

    ex = executor if executor is not None else make_executor("local", workers)
    todo = [c for c in cells if not cell_path(out, c).exists()]
    # handed out grouped by scenario, so that a worker's consecutive cells share a set-up
    todo.sort(key=lambda c: (c.plant, c.seed, c.fidelity))
    runs = plan_runs(todo)
    bar = tqdm(
        total=len(cells),
        initial=len(cells) - len(todo),
        desc="bench nbv",
        unit="cell",
        disable=True if quiet else None,
        file=sys.stderr,
    )
    try:
        while runs:
            orphans: list[CellRun] = []
            for run, result in ex.run(_safe_runs, runs):
                records = (
                    [failed_record(run.cell, result)]
                    if isinstance(result, BaseException)
                    else result
                )
                for record in records:
                    _write_cell(out, record)
                    bar.update(1)
                # followers of a failed leader: each on its own, after this pass
                orphans += [CellRun(f) for f in run.followers if not cell_path(out, f).exists()]
            runs = orphans
    finally:
        bar.close()
    return [json.loads(cell_path(out, c).read_text()) for c in cells]


def cells_cpu_s(records: Sequence[dict[str, Any]]) -> float:
    """The CPU time of the finished cells' processes, summed [s] (``cell_cpu_s``; 0 for a
    cell recorded before that column existed and for one scored on another's run)."""
    total = 0.0
    for r in records:
        rows = r.get("rows") or []
        if r["status"] == "ok" and rows:
            total += float(rows[0].get("cell_cpu_s", 0.0))
    return total


@dataclass(frozen=True)
class SweepPreset:
    """What a sweep runs where the command line does not say: strategies and plants as
    comma-separated names (``all``: every one), seeds 0 … ``seeds``-1, ``budget`` views."""

    strategies: str
    plants: str
    seeds: int
    budget: int


DEFAULT_SWEEP = SweepPreset("all", "all", 5, 20)
"""The default sweep (issue 14): every benchmark strategy, 3 species × 5 seeds, 20 views."""
QUICK_SWEEP = SweepPreset(
    "seed_fvp_vvp_avp,random,ring,ig_occlusion_aware,ig_rear_side_voxel_mc,frontier,scvp,oracle",
    "tomato",
    2,
    3,
)
"""``--quick``: 8 strategies (the seed's pipeline, both baselines, two information-gain
families, the frontier, the one-shot cover and the oracle), tomato, 2 seeds, 3 views."""


def all_bench_strategies() -> tuple[str, ...]:
    """``--strategies all``: every strategy of :data:`~twin.strategies_bench.BENCH_STRATEGIES`
    and the oracle (other registered strategies run when named)."""
    from twin.strategies_bench import BENCH_STRATEGIES

    return (*BENCH_STRATEGIES, ORACLE)


def resolve_sweep(
    strategies: str | None,
    plants: str | None,
    seeds: int | None,
    budget: int | None,
    quick: bool = False,
) -> tuple[tuple[str, ...], tuple[str, ...], int, int]:
    """Strategy names, species, seed count and budget of a sweep: what is ``None`` comes
    from :data:`QUICK_SWEEP` with ``quick``, else :data:`DEFAULT_SWEEP`; ``all`` expands."""
    preset = QUICK_SWEEP if quick else DEFAULT_SWEEP
    strategies = preset.strategies if strategies is None else strategies
    plants = preset.plants if plants is None else plants
    names = (
        all_bench_strategies()
        if strategies == "all"
        else parse_names(strategies, bench_strategy_names(), "strategies")
    )
    species = SPECIES if plants == "all" else parse_names(plants, SPECIES, "plants")
    return (
        names,
        species,
        preset.seeds if seeds is None else seeds,
        preset.budget if budget is None else budget,
    )


def run_bench_nbv(
    out: str | Path,
    strategies: str | None = None,
    plants: str | None = None,
    seeds: int | None = None,
    budget: int | None = None,
    fidelity: str = "sweep",
    workers: int = 2,
    quiet: bool = False,
    quick: bool = False,
    executor: str = "local",
    ray_address: str | None = None,
) -> dict[str, object]:
    """The sweep of the module docstring, then its table, summary and figures in ``out``;
    what is ``None`` comes from :data:`QUICK_SWEEP` with ``quick``, else :data:`DEFAULT_SWEEP`;
    ``executor``/``ray_address``: :func:`~twin.pipeline.bench_nbv_executors.make_executor`."""
    from twin.outputs import RunDir
    from twin.pipeline.bench_nbv_executors import make_executor
    from twin.pipeline.bench_nbv_summary import write_results

    names, species, seeds, budget = resolve_sweep(strategies, plants, seeds, budget, quick)
    if fidelity not in FIDELITIES:
        raise ConfigError(f"--fidelity {fidelity!r}; allowed: {', '.join(FIDELITIES)}")
    if seeds < 1 or budget < 1:
        raise ConfigError(f"--seeds {seeds}, --budget {budget}; allowed: both >= 1")
    ex = make_executor(executor, workers, ray_address)
    run = RunDir(out, command="bench nbv")
    cells = [
        Cell(s, p, seed, budget, fidelity) for p in species for s in names for seed in range(seeds)
    ]
    t0 = time.perf_counter()
    records = sweep(cells, run.path, workers, quiet, executor=ex)
    metrics = write_results(run, records)
    metrics.update(
        {
            "n_cells": len(cells),
            "n_failed_cells": sum(r["status"] != "ok" for r in records),
            "fidelity": fidelity,
            "budget": budget,
            "seeds": seeds,
            "executor": executor,
            "workers": workers,
            "sweep_wall_s": time.perf_counter() - t0,
            # the CPU time of the cells' processes, summed: sweep wall time on W dedicated
            # cores is about this / W (the machine is shared; the wall time above is not)
            "cells_cpu_s": cells_cpu_s(records),
        }
    )
    run.add_metrics(metrics)
    return dict(run.metrics)
