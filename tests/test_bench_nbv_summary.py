"""The NBV benchmark's summary arithmetic on hand-made runs: curves, AUC, views to a level,
Student-t intervals, and the Markdown that marks the oracle as an upper reference."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from twin.errors import ConfigError
from twin.pipeline.bench_nbv import bench_strategy_names, parse_names
from twin.pipeline.bench_nbv_summary import auc, curve, markdown, mean_ci, summarise, views_to


def _run(
    strategy: str,
    seed: int,
    coverage: list[float],
    path: list[float],
    rgbms: list[float] | None = None,
    seen: list[float] | None = None,
) -> pd.DataFrame:
    extra = {} if seen is None else {"coverage_seen_rgb": seen}
    return pd.DataFrame(
        {
            **extra,
            "strategy": strategy,
            "plant": "tomato",
            "seed": seed,
            "view": range(len(coverage)),
            "coverage_rgb": coverage,
            "coverage_rgbms": rgbms if rgbms is not None else [math.nan] * len(coverage),
            "joint_path_rad": path,
            "budget": 3,
            "reference": strategy == "oracle",
        }
    )


def test_a_run_that_stopped_early_keeps_its_last_coverage_to_the_budget() -> None:
    c = curve(_run("random", 0, [0.2, 0.5], [0, 1]), 3)
    assert c.tolist() == [0.2, 0.5, 0.5, 0.5]
    # trapezoids: (0.2+0.5)/2 + 0.5 + 0.5 = 1.35, over 3 views
    assert auc(c) == pytest.approx(1.35 / 3)
    assert views_to(c, 0.5) == 1.0
    assert math.isnan(views_to(c, 0.9))


def test_the_interval_is_students_t_over_the_seeds() -> None:
    m, h = mean_ci(np.array([1.0, 2.0, 3.0]))
    assert m == 2.0
    assert h == pytest.approx(4.302652729911275 * 1.0 / math.sqrt(3))  # t_{0.975,2}, s = 1
    m1, h1 = mean_ci(np.array([0.7, np.nan]))
    assert m1 == 0.7 and math.isnan(h1)


def test_summary_per_strategy_and_the_oracle_is_marked() -> None:
    df = pd.concat(
        [
            _run("random", 0, [0.2, 0.5, 0.8, 0.9], [0, 1, 2, 3]),
            _run("random", 1, [0.2, 0.6, 0.7, 0.8], [0, 2, 3, 4]),
            _run("oracle", 0, [0.2, 0.9, 0.95, 0.97], [0, 1, 1.5, 2]),
        ]
    )
    s = summarise(df).set_index("strategy")
    assert s.loc["random", "final_coverage"] == pytest.approx(0.85)
    assert s.loc["random", "views_to_90"] == 3.0 and s.loc["random", "reached_90"] == 1
    # path per coverage point: seed 0: 3 rad / 70 pp, seed 1: 4 rad / 60 pp
    assert s.loc["random", "path_per_coverage_point"] == pytest.approx((3 / 70 + 4 / 60) / 2)
    assert s.loc["oracle", "views_to_95"] == 2.0
    assert s.loc["oracle", "reference"] and not s.loc["random", "reference"]
    md = markdown(s.reset_index())
    assert "| oracle (upper reference) |" in md
    assert md.index("oracle (upper reference)") < md.index("| random |")  # best AUC first
    assert math.isnan(s.loc["random", "auc_rgbms"]) and "RGB+MS" not in md  # sweep: no MS


def test_the_rgbms_auc_where_the_runs_captured_ms() -> None:
    """Full fidelity: the RGB+MS curve gets its own AUC and final value, in the Markdown too;
    a run that stopped early keeps its last RGB+MS coverage to the budget, as for RGB."""
    df = pd.concat(
        [
            _run("ring", 0, [0.3, 0.6, 0.8, 0.9], [0, 1, 2, 3], rgbms=[0.1, 0.2, 0.3, 0.4]),
            _run("ring", 1, [0.3, 0.7], [0, 1], rgbms=[0.1, 0.5]),
        ]
    )
    s = summarise(df).set_index("strategy")
    seed0 = ((0.1 + 0.2) / 2 + (0.2 + 0.3) / 2 + (0.3 + 0.4) / 2) / 3
    seed1 = ((0.1 + 0.5) / 2 + 0.5 + 0.5) / 3
    assert s.loc["ring", "auc_rgbms"] == pytest.approx((seed0 + seed1) / 2)
    assert s.loc["ring", "final_coverage_rgbms"] == pytest.approx(0.45)
    md = markdown(s.reset_index())
    assert "AUC RGB+MS" in md and f"| {(seed0 + seed1) / 2:.3f} ± " in md


def test_the_final_observed_coverage_where_the_table_has_it() -> None:
    """The observed coverage of the last view (held to the budget where a run stopped early)
    gets its own column, in the Markdown too; a table without it has neither."""
    df = pd.concat(
        [
            _run("ring", 0, [0.3, 0.6, 0.8, 0.7], [0, 1, 2, 3], seen=[0.3, 0.7, 0.85, 0.9]),
            _run("ring", 1, [0.3, 0.5], [0, 1], seen=[0.35, 0.6]),
        ]
    )
    s = summarise(df).set_index("strategy")
    assert s.loc["ring", "final_coverage_seen"] == pytest.approx((0.9 + 0.6) / 2)
    assert s.loc["ring", "final_coverage"] == pytest.approx((0.7 + 0.5) / 2)
    md = markdown(s.reset_index())
    assert "final observed" in md and "| ring | " in md
    header = next(line for line in md.splitlines() if line.startswith("| strategy"))
    row = next(line for line in md.splitlines() if line.startswith("| ring |"))
    assert header.count("|") == row.count("|")
    assert row.split(" | ")[3].startswith(f"{(0.9 + 0.6) / 2:.3f}")
    plain = summarise(_run("ring", 0, [0.3, 0.6], [0, 1]))
    assert math.isnan(plain["final_coverage_seen"].iloc[0])
    assert "final observed" not in markdown(plain)


def test_an_unknown_strategy_lists_the_registered_ones() -> None:
    with pytest.raises(
        ConfigError,
        match=r"'spiral' is unknown; allowed: fvp, vvp, avp, "
        "seed_fvp.*ig_occlusion_aware.*oracle",
    ):
        parse_names("random,spiral", bench_strategy_names(), "strategies")
    assert parse_names("random, oracle", bench_strategy_names(), "strategies") == (
        "random",
        "oracle",
    )


def test_the_quick_and_the_default_sweeps() -> None:
    from twin.pipeline.bench_nbv import SPECIES, resolve_sweep
    from twin.strategies_bench import BENCH_STRATEGIES, GAIN_FAMILY_NAMES

    names, species, seeds, budget = resolve_sweep(None, None, None, None, quick=True)
    assert len(names) >= 8 and len(set(names)) == len(names) and "oracle" in names
    assert species == ("tomato",) and seeds == 2 and budget == 3
    names, species, seeds, budget = resolve_sweep(None, None, None, None)
    # every strategy: 3 seed pipelines, random, ring, 7 gain families x 2, frontier, scvp, oracle
    assert set(names) == {*BENCH_STRATEGIES, "oracle"} and len(names) == 5 + 2 * 7 + 3
    assert len(GAIN_FAMILY_NAMES) == 7
    assert species == SPECIES and len(SPECIES) == 3 and seeds == 5 and budget == 20
    # given options win over the preset; an unknown name lists the allowed ones
    assert resolve_sweep("ring", "perilla", 1, 4, quick=True) == (("ring",), ("perilla",), 1, 4)
    with pytest.raises(ConfigError, match="'spiral' is unknown; allowed: fvp"):
        resolve_sweep("ring,spiral", None, None, None)


def test_the_results_and_figures_are_written(tmp_path: Path) -> None:
    import matplotlib.image as mpimg

    from twin.outputs import RunDir
    from twin.pipeline.bench_nbv_summary import write_results

    runs = [
        _run("random", 0, [0.2, 0.5, 0.8, 0.9], [0, 1, 2, 3]),
        _run("random", 1, [0.2, 0.6, 0.7, 0.8], [0, 2, 3, 4]),
        _run("ig_area_factor", 0, [0.2, 0.4, 0.6, 0.7], [0, 1, 2, 3]),
        _run("ig_area_factor_mc", 0, [0.2, 0.45, 0.6, 0.75], [0, 1, 1.5, 2]),
        _run("oracle", 0, [0.2, 0.9, 0.95, 0.97], [0, 1, 1.5, 2]),
    ]
    records = [{"status": "ok", "rows": r.to_dict("records")} for r in runs]
    records.append({"status": "failed", "cell": {"strategy": "x"}, "error": "E", "rows": []})
    run = RunDir(tmp_path / "out", command="bench nbv")
    metrics = write_results(run, records)
    assert metrics["auc_random_tomato"] == pytest.approx(
        (auc(np.array([0.2, 0.5, 0.8, 0.9])) + auc(np.array([0.2, 0.6, 0.7, 0.8]))) / 2
    )
    for name in ("coverage_vs_views.png", "auc.png", "coverage_vs_path.png"):
        image = mpimg.imread(run.path / name)
        assert image.shape[0] > 300 and image.shape[1] > 500, name
    assert "oracle (upper reference)" in (run.path / "summary.md").read_text()
    assert len(pd.read_parquet(run.path / "table.parquet")) == 5 * 4
