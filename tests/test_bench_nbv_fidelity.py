"""The NBV benchmark's sweep fidelity: depth-and-colour-only captures (no MS frame), the
same RGB-D captures and decisions as with the MS camera, and the per-prefix clouds the
acquisition filtered itself equal to the ones the scoring would filter again."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from twin.pipeline import bench_nbv
from twin.pipeline.bench_nbv import FIDELITY, Cell


def _acquire(cell: Cell, multispectral: bool) -> tuple[Any, Any, dict[int, Any]]:
    """The cell's acquisition as run_cell runs it, with or without the MS camera."""
    from twin.pipeline.acquire import Acquisition
    from twin.sim.backend import SimBackend

    scenario = bench_nbv._scenario(cell)
    setup = bench_nbv.plant_setup(scenario)
    backend = SimBackend(scenario, scene=setup.scene, renderer=setup.renderer)
    bench_nbv._reduce_rgbd(backend, FIDELITY[cell.fidelity].rgbd_factor)
    clouds: dict[int, Any] = {}
    acq = Acquisition(
        backend,
        setup.model,
        scenario.acquisition,
        scenario.seed,
        multispectral=multispectral,
        on_plant_cloud=clouds.__setitem__,
    )
    result = acq.run([bench_nbv._strategy(cell, scenario.acquisition, None)])
    return backend, result, clouds


@pytest.fixture(scope="module")
def runs() -> dict[bool, tuple[Any, Any, dict[int, Any]]]:
    cell = Cell("random", "tomato", 0, 2)
    return {ms: _acquire(cell, ms) for ms in (False, True)}


def test_the_fidelities() -> None:
    assert FIDELITY["full"] == bench_nbv.Fidelity(1, True)
    assert not FIDELITY["sweep"].multispectral and FIDELITY["sweep"].rgbd_factor > 1
    assert bench_nbv.FIDELITIES == ("full", "sweep")


def test_without_the_ms_camera_no_ms_frame_is_taken_and_the_rgbd_run_is_the_same(
    runs: dict[bool, tuple[Any, Any, dict[int, Any]]],
) -> None:
    backend, depth_only, _ = runs[False]
    backend_ms, with_ms, _ = runs[True]
    assert backend._ms is None and backend_ms._ms is not None  # never built, never rendered
    assert len(depth_only.captures) == len(with_ms.captures) == 3
    for a, b in zip(depth_only.captures, with_ms.captures, strict=True):
        np.testing.assert_array_equal(a.base_T_cam, b.base_T_cam)
        np.testing.assert_array_equal(a.plant_points, b.plant_points)
        assert not a.ms_seen.any() and b.ms_seen.any()
    assert "ms_dn" not in depth_only.fused.attribute_names
    assert "ms_dn" in with_ms.fused.attribute_names
    np.testing.assert_array_equal(depth_only.fused.points_m, with_ms.fused.points_m)


def test_the_acquisitions_filtered_clouds_are_the_scorings(
    runs: dict[bool, tuple[Any, Any, dict[int, Any]]],
) -> None:
    """Every prefix's cloud the acquisition filtered (its ICP target, its result) has the
    points and ms_seen of the one running_fusions fuses and filters itself (bit for bit)."""
    for _, result, clouds in runs.values():
        cfg = bench_nbv._scenario(Cell("random", "tomato", 0, 2)).acquisition
        assert sorted(clouds) == [0, 1, 2, 3]  # the empty target of the first view too
        own = list(bench_nbv.running_fusions(result.captures, cfg.fusion_voxel_m, cfg))
        taken = list(bench_nbv.running_fusions(result.captures, cfg.fusion_voxel_m, cfg, clouds))
        for k, (a, b) in enumerate(zip(own, taken, strict=True)):
            assert b is clouds[k + 1]
            np.testing.assert_array_equal(a.points_m, b.points_m)
            np.testing.assert_array_equal(a.attribute("ms_seen"), b.attribute("ms_seen"))


def test_a_prefix_with_a_capture_without_plant_points_is_filtered_by_the_scoring() -> None:
    """The acquisition's cloud of a prefix with an empty capture (its depth view carves too)
    is not the scoring's (fuse_captures leaves that capture out): it is not taken."""
    from types import SimpleNamespace

    from twin.config.schema import AcquisitionConfig
    from twin.pipeline.acquire_job import fuse_captures

    rng = np.random.default_rng(1)
    caps: list[Any] = [
        SimpleNamespace(
            plant_points=rng.uniform(-0.05, 0.05, (n, 3)),
            ms_seen=rng.uniform(size=n) > 0.5,
            depth_view=None,
        )
        for n in (300, 0, 500)
    ]
    cfg = AcquisitionConfig()
    known = {1: "the acquisition's", 2: "not this", 3: "nor this"}
    out = list(bench_nbv.running_fusions(caps, 0.003, cfg, known))
    assert out[0] == "the acquisition's"
    for k in (1, 2):
        ref = fuse_captures(caps[: k + 1], 0.003, cfg=cfg)
        np.testing.assert_array_equal(out[k].points_m, ref.points_m)


def test_a_sweep_cells_rows_say_no_ms_was_captured() -> None:
    record: dict[str, Any] = bench_nbv.run_cell(Cell("random", "tomato", 0, 1, "sweep"))
    assert record["status"] == "ok"
    for row in record["rows"]:
        assert np.isnan(row["coverage_rgbms"]) and np.isnan(row["coverage_rgbms_2mm"])
        assert 0 < row["coverage_rgb"] <= 1 and row["fidelity"] == "sweep"
