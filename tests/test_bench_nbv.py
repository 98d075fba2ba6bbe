"""``twin bench nbv`` on a tiny sweep (random views, tomato, budget 1, sweep fidelity):
resumable after a kill, deterministic apart from the timing columns, coverage never
decreasing; and the oracle's first view is at or above every strategy's first view on a
shared candidate set."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from twin.pipeline.bench_nbv import TIMING_COLUMNS, Cell, cell_path, sweep
from twin.pipeline.bench_nbv_summary import tidy_table

ROOT = Path(__file__).resolve().parents[1]
CELLS = [Cell("random", "tomato", 0, 1), Cell("random", "tomato", 1, 1)]


def _table(records: list[dict]) -> pd.DataFrame:
    return tidy_table(records).drop(columns=list(TIMING_COLUMNS))


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    return sweep(CELLS, tmp_path_factory.mktemp("full"), workers=1)


def test_a_killed_and_resumed_sweep_gives_the_same_table(
    uninterrupted: list[dict], tmp_path: Path
) -> None:
    assert all(r["status"] == "ok" for r in uninterrupted), uninterrupted
    code = (
        "import sys; from pathlib import Path; from twin.pipeline.bench_nbv import Cell, "
        "sweep; sweep([Cell('random', 'tomato', s, 1) for s in (0, 1)], Path(sys.argv[1]), "
        "workers=1)"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(tmp_path)], env=env, start_new_session=True
    )
    first = cell_path(tmp_path, CELLS[0])
    try:
        while not first.exists() and proc.poll() is None:
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # mid-way through the second cell
        proc.wait()
    assert first.exists() and not cell_path(tmp_path, CELLS[1]).exists()
    kept = first.stat().st_mtime_ns
    resumed = sweep(CELLS, tmp_path, workers=1)
    assert first.stat().st_mtime_ns == kept  # the finished cell was not run again
    pd.testing.assert_frame_equal(_table(resumed), _table(uninterrupted))


def test_coverage_never_decreases_and_the_rows_are_complete(uninterrupted: list[dict]) -> None:
    df = tidy_table(uninterrupted)
    assert sorted(df["seed"].unique()) == [0, 1]
    for _, run in df.groupby("seed"):
        run = run.sort_values("view")
        c = run["coverage_rgb"].to_numpy()
        assert len(c) == 2 and np.all(np.diff(c) >= 0) and c[0] > 0.2
        for seen, least in (("coverage_seen_rgb", 0.2), ("coverage_seen_rgb_2mm", 0.05)):
            assert np.all(np.diff(run[seen]) >= 0) and run[seen].iloc[0] > least  # views saw
        for ms in ("coverage_rgbms", "coverage_seen_rgbms", "coverage_seen_rgbms_2mm"):
            assert run[ms].isna().all()  # the sweep fidelity captures no MS
        assert np.all(np.diff(run["joint_path_rad"]) >= 0)
    assert df["collisions"].max() == 0


def test_coverage_does_not_fall_over_six_views_where_the_outlier_filter_cut_stems() -> None:
    """perilla, ig_unobserved_voxel_mc, seed 3, sweep fidelity: before the outlier filter's
    chain floor, the statistical filter cut the deliverable's stems once carving had cleaned the
    cloud, and its coverage fell 1.6 percentage points at view 6 (the default sweep of
    session 6); every prefix now covers at least what the one before it covered."""
    from twin.pipeline.bench_nbv import run_cell

    rec = run_cell(Cell("ig_unobserved_voxel_mc", "perilla", 3, 6), cache=False)
    c = np.array([r["coverage_rgb"] for r in rec["rows"]])
    assert len(c) == 7 and c[-1] > c[0]
    assert np.all(np.diff(c) >= 0), np.diff(c)
    seen = np.array([r["coverage_seen_rgb"] for r in rec["rows"]])
    assert np.all(np.diff(seen) >= 0) and np.all(np.diff(seen) > 0)  # every view saw more


def test_a_failed_cell_is_recorded_and_the_sweep_goes_on(tmp_path: Path) -> None:
    broken = Cell("no_such_strategy", "tomato", 0, 1)
    rec = sweep([broken], tmp_path, workers=1)[0]
    assert rec["status"] == "failed" and "no_such_strategy" in rec["error"]
    assert json.loads(cell_path(tmp_path, broken).read_text())["status"] == "failed"


def test_the_oracles_first_view_is_at_or_above_every_strategys_first_view() -> None:
    from algorithms.nbv.bench_steps import (
        FrontierStep,
        GreedyGainStep,
        OracleStep,
        RandomViewStep,
        RingViewStep,
        SetCoverStep,
        open_candidates,
    )
    from algorithms.nbv.strategy import CandidateViews, SensedCloud
    from twin.pipeline.acquire import Acquisition
    from twin.pipeline.acquire_job import GT_SPACING_M
    from twin.pipeline.bench_nbv import _reduce_rgbd, _scenario
    from twin.pipeline.planning import viewpoint_ik
    from twin.robot.planning_model import PlanningModel
    from twin.sim.backend import SimBackend

    scenario = _scenario(Cell("oracle", "tomato", 0, 1))
    backend = SimBackend(scenario)
    _reduce_rgbd(backend, 2)
    backend.connect()
    acq = Acquisition(backend, PlanningModel.from_scenario(scenario), scenario.acquisition, 0)
    acq.start_view()
    gt = backend.scene.plant.sample_surface(GT_SPACING_M, np.random.default_rng(0))
    gt_base = backend.scene.base_T_plant.apply(gt.points)
    oracle = OracleStep(gt_base)
    sensed = acq._sensed(oracle)
    rng = np.random.default_rng(0)
    firsts = {}
    for step in (
        RandomViewStep(n_views=1),
        GreedyGainStep("ig", "occlusion_aware"),
        FrontierStep(),
        SetCoverStep(max_views=1),
        RingViewStep(n_views=1),
    ):
        firsts[step.name] = step.propose(sensed, np.random.default_rng(0)).viewpoints[0]
    # the shared candidate set holds every strategy's first view (the ring's is added)
    extra = [firsts["ring"]]
    cand = sensed.candidates
    assert cand is not None
    shared = CandidateViews(
        cand.viewpoints + tuple(extra),
        cand.configurations + tuple(viewpoint_ik(acq.world, v.pose).configurations for v in extra),
    )
    sensed = SensedCloud(
        sensed.points_m,
        sensed.sight_distance_m,
        sensed.n_views,
        sensed.occupancy,
        sensed.joint_state_rad,
        shared,
        sensed.visited_base_T_cam,
    )
    pick = oracle.propose(sensed, rng).viewpoints[0]
    index = {v.position.tobytes(): i for i, v in enumerate(shared.viewpoints)}
    reachable = open_candidates(sensed, "test")
    gains = dict(zip(reachable.tolist(), oracle.gains(sensed, reachable), strict=True))
    best = gains[index[pick.position.tobytes()]]
    assert best == max(gains.values()) > 0
    n_compared = 0
    for name, vp in firsts.items():
        i = index[vp.position.tobytes()]
        if name != "ring":  # the others choose among the reachable candidates
            assert i in gains, name
        if i in gains:  # a view the arm can take
            assert best >= gains[i], name
            n_compared += 1
    assert n_compared >= 4
    backend.close()


def test_a_sweep_on_a_ray_cluster_gives_the_local_table(
    uninterrupted: list[dict], tmp_path: Path
) -> None:
    ray = pytest.importorskip("ray", reason="ray is an optional extra (pip install ray)")
    from twin.pipeline.bench_nbv_executors import RayExecutor, start_local_ray

    broken = Cell("no_such_strategy", "tomato", 0, 1)
    start_local_ray(2)  # ray.init(num_cpus=2): a one-node cluster, retried on a slow start
    try:
        assert ray.cluster_resources()["CPU"] == 2
        records = sweep([*CELLS, broken], tmp_path, executor=RayExecutor())
    finally:
        ray.shutdown()
    by_key = {Cell(**r["cell"]).key: r for r in records}
    assert by_key[broken.key]["status"] == "failed"  # recorded, and the sweep went on
    assert "no_such_strategy" in by_key[broken.key]["error"]
    assert json.loads(cell_path(tmp_path, broken).read_text())["status"] == "failed"
    ok = [by_key[c.key] for c in CELLS]
    assert all(r["status"] == "ok" for r in ok), ok
    pd.testing.assert_frame_equal(_table(ok), _table(uninterrupted))
    # a re-run on the local executor finds every cell done and runs none
    kept = {c.key: cell_path(tmp_path, c).stat().st_mtime_ns for c in CELLS}
    sweep(CELLS, tmp_path, workers=1)
    assert {c.key: cell_path(tmp_path, c).stat().st_mtime_ns for c in CELLS} == kept


def test_the_executor_options_are_checked() -> None:
    from twin.errors import ConfigError
    from twin.pipeline.bench_nbv_executors import (
        InProcessExecutor,
        LocalProcessExecutor,
        RayExecutor,
        make_executor,
    )

    assert isinstance(make_executor("local", 1), InProcessExecutor)
    assert isinstance(make_executor("local", 2), LocalProcessExecutor)
    ray_ex = make_executor("ray", 2, "auto")
    assert isinstance(ray_ex, RayExecutor) and ray_ex.address == "auto"
    with pytest.raises(ConfigError, match="--executor 'dask'; allowed: local, ray"):
        make_executor("dask", 2)
    with pytest.raises(ConfigError, match="--ray-address 'auto' needs --executor ray"):
        make_executor("local", 2, "auto")
    with pytest.raises(ConfigError, match="--workers 0; allowed: >= 1"):
        make_executor("local", 0)


def test_a_worker_that_dies_is_reported_as_a_failure() -> None:
    from concurrent.futures.process import BrokenProcessPool

    from twin.pipeline.bench_nbv_executors import LocalProcessExecutor

    results = list(LocalProcessExecutor(2).run(_exit_if_odd, [1, 2]))
    assert sorted(item for item, _ in results) == [1, 2]  # each item reported once
    got = dict(results)
    assert isinstance(got[1], BrokenProcessPool)  # reported as that cell's failure, not raised
    assert got[2] == 4 or isinstance(got[2], BrokenProcessPool)  # the pool broke under it


def _exit_if_odd(x: int) -> int:
    """A cell function whose worker process dies on odd input."""
    if x % 2:
        os._exit(1)
    time.sleep(0.5)
    return 2 * x


def test_the_per_view_scoring_shortcuts_give_the_acquisitions_numbers() -> None:
    """The running fusion equals fuse_captures of every prefix (bit for bit: the same sums in
    the same order), unfiltered and through the acquisition's cloud filter (the outlier
    filter removes a far point that the prefix's cloud holds), and coverage against one point
    per ground-truth voxel equals coverage against all the samples (eq. (5) counts voxels),
    at 5 mm and 2 mm."""
    from types import SimpleNamespace

    from algorithms.fusion.voxel import occupied_keys
    from twin.config.schema import AcquisitionConfig
    from twin.pipeline.acquire_job import _coverage, fuse_captures
    from twin.pipeline.bench_nbv import running_fusions, voxel_representatives

    rng = np.random.default_rng(5)
    caps = [
        SimpleNamespace(
            plant_points=rng.uniform(-0.05, 0.05, (n, 3)),
            ms_seen=rng.uniform(size=n) > 0.5,
            depth_view=None,
        )
        for n in (300, 0, 500, 200)
    ]
    caps[2].plant_points[0] = (0.5, 0.5, 0.5)  # far from everything: a statistical outlier
    cfg = AcquisitionConfig()
    for k, (fused, filtered) in enumerate(
        zip(running_fusions(caps, 0.003), running_fusions(caps, 0.003, cfg), strict=True)
    ):
        ref = fuse_captures(caps[: k + 1], 0.003)
        assert np.array_equal(fused.points_m, ref.points_m)
        assert np.array_equal(fused.attribute("ms_seen"), ref.attribute("ms_seen"))
        ref_filtered = fuse_captures(caps[: k + 1], 0.003, cfg=cfg)
        assert np.array_equal(filtered.points_m, ref_filtered.points_m)
        far = np.linalg.norm(filtered.points_m - 0.5, axis=1) < 0.01
        assert not far.any() and (k < 2 or len(filtered) < len(fused))
    gt = rng.uniform(-0.05, 0.05, (20_000, 3))
    cloud = rng.uniform(-0.05, 0.05, (3_000, 3))
    for v in (0.005, 0.002):
        rep = voxel_representatives(gt, v)
        assert len(rep) < len(gt)
        assert np.array_equal(occupied_keys(rep, v), occupied_keys(gt, v))
        assert _coverage(cloud, rep, v) == _coverage(cloud, gt, v)


def test_a_cached_plant_set_up_gives_the_uncached_cells_rows() -> None:
    """A cell on a cached set-up (scene, renderer with its visibility bake, planning model,
    ground truth), taken from the cache after another cell (the oracle, which reads the
    ground truth) ran on it, gives bit for bit the rows of the same cell built from scratch,
    apart from the timing columns: one code path (the same arithmetic on equal inputs), so
    any state a cell leaves in the shared set-up would show. The sweep hands cells out
    grouped by scenario."""
    from twin.pipeline import bench_nbv

    def rows(record: dict) -> str:
        return json.dumps(
            [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in record["rows"]]
        )

    bench_nbv._PLANT_SETUPS.clear()
    cell = Cell("random", "tomato", 0, 2)
    fresh = bench_nbv.run_cell(cell, cache=False)
    assert not bench_nbv._PLANT_SETUPS
    bench_nbv.run_cell(Cell("oracle", "tomato", 0, 2), cache=True)
    (setup,) = bench_nbv._PLANT_SETUPS.values()
    cached = bench_nbv.run_cell(cell, cache=True)
    assert bench_nbv._PLANT_SETUPS[bench_nbv.scenario_key(bench_nbv._scenario(cell))] is setup
    assert fresh["status"] == cached["status"] == "ok" and len(fresh["rows"]) == 3
    assert rows(cached) == rows(fresh)
    other = bench_nbv.scenario_key(bench_nbv._scenario(Cell("random", "tomato", 1, 2)))
    assert other != bench_nbv.scenario_key(bench_nbv._scenario(cell))
