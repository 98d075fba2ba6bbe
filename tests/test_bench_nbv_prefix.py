"""The sweep scores a seed pipeline that another cell's pipeline begins with on that cell's
run (``twin.pipeline.bench_nbv.plan_runs`` / ``run_cells``): which cells are grouped, that a
derived cell's rows are the rows of its own run, and that followers of a failed run still run."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from twin.pipeline import bench_nbv
from twin.pipeline.bench_nbv import TIMING_COLUMNS, Cell, CellRun, plan_runs, sweep
from twin.strategies_bench import prefix_leader


def test_a_seed_pipeline_follows_the_longest_pipeline_that_begins_with_it() -> None:
    all_three = {"seed_fvp", "seed_fvp_vvp", "seed_fvp_vvp_avp"}
    assert prefix_leader("seed_fvp", all_three) == "seed_fvp_vvp_avp"
    assert prefix_leader("seed_fvp_vvp", all_three) == "seed_fvp_vvp_avp"
    assert prefix_leader("seed_fvp_vvp_avp", all_three) is None
    assert prefix_leader("seed_fvp", {"seed_fvp", "seed_fvp_vvp"}) == "seed_fvp_vvp"
    assert prefix_leader("seed_fvp", {"seed_fvp", "random"}) is None
    assert prefix_leader("random", all_three | {"random"}) is None


def test_cells_are_grouped_only_within_one_plant_seed_budget_and_fidelity() -> None:
    full = Cell("seed_fvp_vvp_avp", "tomato", 0, 20)
    fvp = Cell("seed_fvp", "tomato", 0, 20)
    vvp = Cell("seed_fvp_vvp", "tomato", 0, 20)
    alone = [
        Cell("seed_fvp", "tomato", 1, 20),  # its leader is not in the sweep for seed 1
        Cell("seed_fvp", "tomato", 0, 10),  # another budget
        Cell("seed_fvp", "tomato", 0, 20, "full"),  # another fidelity
        Cell("seed_fvp", "perilla", 0, 20),  # another plant
        Cell("random", "tomato", 0, 20),
    ]
    runs = plan_runs([fvp, *alone, vvp, full])
    assert runs == [CellRun(c) for c in alone] + [CellRun(full, (fvp, vvp))]


def _rows(record: dict[str, Any]) -> pd.DataFrame:
    return pd.DataFrame(record["rows"]).drop(columns=list(TIMING_COLUMNS))


def test_a_derived_cell_has_the_rows_of_its_own_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the path shortcutting's 0.02 s wall-clock budget, raised to the planner's time limit so
    # that it always finishes: the paths, and so the path columns, do not depend on the load
    monkeypatch.setattr("twin.pipeline.planning.SIMPLIFY_TIME_S", 1e3)
    # budget 6: FVP's views, then VVP cut at the budget (AVP gets none)
    leader = Cell("seed_fvp_vvp_avp", "tomato", 0, 6)
    followers = [Cell("seed_fvp", "tomato", 0, 6), Cell("seed_fvp_vvp", "tomato", 0, 6)]
    records = {r["cell"]["strategy"]: r for r in sweep([*followers, leader], tmp_path, workers=1)}
    assert "derived_from" not in records[leader.strategy]
    assert records[leader.strategy]["rows"][0]["cell_cpu_s"] > 0
    fvp_views = 0
    for cell in followers:
        derived = records[cell.strategy]
        assert derived["derived_from"] == leader.strategy
        assert all(row["cell_cpu_s"] == 0.0 for row in derived["rows"])
        own = bench_nbv.run_cell(cell)
        assert "derived_from" not in own
        pd.testing.assert_frame_equal(_rows(derived), _rows(own))
        if cell.strategy == "seed_fvp":
            fvp_views = len(own["rows"])
    assert 1 < fvp_views < len(records["seed_fvp_vvp"]["rows"])  # a real prefix


def test_the_followers_of_a_failed_run_run_on_their_own(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[tuple[str, tuple[str, ...]]] = []

    def fake_run_cells(cell: Cell, followers: tuple[Cell, ...] = ()) -> list[dict[str, Any]]:
        calls.append((cell.strategy, tuple(f.strategy for f in followers)))
        if cell.strategy == "seed_fvp_vvp_avp":
            raise RuntimeError("AVP broke")
        return [{"cell": asdict(cell), "status": "ok", "rows": []}]

    monkeypatch.setattr(bench_nbv, "run_cells", fake_run_cells)
    cells = [Cell(s, "tomato", 0, 20) for s in ("seed_fvp", "seed_fvp_vvp", "seed_fvp_vvp_avp")]
    records = {r["cell"]["strategy"]: r for r in sweep(cells, tmp_path, workers=1)}
    assert calls == [
        ("seed_fvp_vvp_avp", ("seed_fvp", "seed_fvp_vvp")),
        ("seed_fvp", ()),
        ("seed_fvp_vvp", ()),
    ]
    assert records["seed_fvp_vvp_avp"]["status"] == "failed"
    assert "AVP broke" in records["seed_fvp_vvp_avp"]["error"]
    assert records["seed_fvp"]["status"] == records["seed_fvp_vvp"]["status"] == "ok"
