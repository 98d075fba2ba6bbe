"""``twin bench render`` measures frame times against bare casts in one run."""

from __future__ import annotations

import numpy as np
import pytest

from twin.config import Scenario
from twin.config.schema import PlantConfig
from twin.sensors.bench import MS_GOAL_RATIO, RGBD_GOAL_S, bench_render


def test_bench_render_reports_consistent_ratios() -> None:
    sc = Scenario(plant=PlantConfig(species="perilla", leaf_count=4, mesh_resolution=6))
    out = bench_render(sc, repeats=1)
    for key in ("renderer_build_s", "ms_cast_s", "ms_render_s", "ms_frame_s", "rgbd_cast_s",
                "rgbd_frame_s"):
        assert np.isfinite(out[key]) and out[key] > 0, key
    # a single round: the medians are those runs, so the ratios are theirs
    assert out["ms_render_over_cast"] == pytest.approx(out["ms_render_s"] / out["ms_cast_s"],
                                                       rel=0.5)
    assert out["rgbd_frame_over_cast"] == pytest.approx(out["rgbd_frame_s"]
                                                        / out["rgbd_cast_s"])
    # shading, shadows and sky cost more than the bare cast; the capture more than the render
    assert out["ms_render_over_cast"] > 1.0 and out["ms_frame_s"] > out["ms_render_s"]
    assert (out["ms_goal_ratio"], out["rgbd_goal_s"]) == (MS_GOAL_RATIO, RGBD_GOAL_S)
    stages = [k for k in out if k.startswith("ms_stage_")]
    assert "ms_stage_embree_primary_static_s" in stages
    assert sum(out[k] for k in stages) <= out["ms_render_s"] * 3  # one render's breakdown
