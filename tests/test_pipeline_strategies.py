"""View strategies as plug-ins: the registry, built-ins, budgets, and a strategy from a
package outside phenotwin run through ``twin acquire --views``."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from algorithms.nbv.steps import AdaptiveViewStep, FixedViewStep, VerticalViewStep
from algorithms.nbv.strategy import SensedCloud, StepProposal, ViewStrategy
from twin.cli import main
from twin.config import Scenario, from_dict
from twin.errors import ConfigError
from twin.strategies import (
    BUILTIN_STRATEGIES,
    ENTRY_POINT_GROUP,
    available_strategies,
    make_strategy,
    register,
    unregister,
)

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = textwrap.dedent('''
    """A view strategy shipped by another package: one view from above the plant."""
    import numpy as np

    from algorithms.nbv import fixed_viewpoints
    from algorithms.nbv.strategy import StepProposal, ViewStrategy


    class TopView:
        name = "top"

        def propose(self, sensed, rng):
            vps = fixed_viewpoints(sensed.points_m, sensed.sight_distance_m)
            return StepProposal([max(vps, key=lambda v: v.pose[2, 3])])


    def top_only(cfg):
        return ViewStrategy((TopView(),), max_views=1)
''')


def test_the_builtins_are_the_seed_steps_in_order() -> None:
    assert BUILTIN_STRATEGIES == ("fvp", "vvp", "avp")
    assert (
        tuple(s.name for s in (FixedViewStep(), VerticalViewStep(), AdaptiveViewStep()))
        == BUILTIN_STRATEGIES
    )
    assert available_strategies()[:3] == BUILTIN_STRATEGIES


def test_the_registry_lists_the_same_names_whichever_module_is_imported_first() -> None:
    """The registry and the modules that register into it import one another; the order of
    the names (which error messages list) must not depend on which of them comes first."""
    import subprocess

    def names_after_importing(first: str) -> list[str]:
        code = (
            f"import {first}; from twin.strategies import available_strategies; "
            "print(','.join(available_strategies()))"
        )
        run = subprocess.run(
            [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
        )
        return run.stdout.strip().split(",")

    names = names_after_importing("twin.strategies")
    assert names[:4] == ["fvp", "vvp", "avp", "seed_fvp"]
    assert names.index("scvp") < names.index("ppo_policy")
    for first in ("twin.strategies_bench", "twin.envs.policy_strategy"):
        assert names_after_importing(first) == names, first


def test_the_scenario_accepts_exactly_the_registered_names() -> None:
    class Nothing:
        name = "nothing"

        def propose(self, sensed: SensedCloud, rng: np.random.Generator) -> StepProposal:
            return StepProposal([])

    base = {"schema_version": 1, "acquisition": {"views": ["fvp", "nothing"]}}
    with pytest.raises(ValueError, match=r"'nothing'.*allowed: 'fvp', 'vvp', 'avp'"):
        from_dict(Scenario, base)
    register("nothing", ViewStrategy((Nothing(),)))
    try:
        assert from_dict(Scenario, base).acquisition.views == ("fvp", "nothing")
        with pytest.raises(ConfigError, match="already registered"):
            register("nothing", ViewStrategy((Nothing(),)))
        with pytest.raises(ConfigError, match="built in"):
            register("fvp", ViewStrategy((Nothing(),)))
    finally:
        unregister("nothing")
    with pytest.raises(ConfigError, match="unknown; allowed: fvp, vvp, avp"):
        make_strategy("nothing", Scenario().acquisition)


def test_a_strategy_rejects_repeated_steps_and_empty_budgets() -> None:
    with pytest.raises(ValueError, match="'fvp' repeats"):
        ViewStrategy((FixedViewStep(), FixedViewStep()))
    with pytest.raises(ValueError, match="max_views"):
        ViewStrategy((FixedViewStep(),), max_views=0)
    with pytest.raises(ValueError, match="not a ViewStep"):
        ViewStrategy((object(),))  # type: ignore[arg-type]


def test_a_strategy_from_another_package_runs_through_twin_acquire(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    site = tmp_path / "site"
    site.mkdir()
    (site / "phenotwin_plugin_example.py").write_text(PLUGIN)
    dist = site / "phenotwin_plugin_example-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: phenotwin-plugin-example\nVersion: 0.1\n"
    )
    (dist / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\ntop_only = phenotwin_plugin_example:top_only\n"
    )
    monkeypatch.syspath_prepend(str(site))
    assert "top_only" in available_strategies()
    assert "phenotwin_plugin_example" not in sys.modules  # listed by name, not imported
    out = tmp_path / "run"
    assert (
        main(
            [
                "acquire",
                str(ROOT / "scenarios" / "tomato.toml"),
                "--out",
                str(out),
                "--views",
                "top_only",
            ]
        )
        == 0
    )
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["views"] == "top_only"
    assert metrics["n_views_top"] == 1  # its budget: one view
    assert metrics["n_views"] == 2  # the starting view + the plug-in's view
    assert metrics["inference_top_s"] is not None
    assert metrics["n_views_fvp"] == 0
    rows = json.loads((out / "viewpoints.json").read_text())
    assert [r["step"] for r in rows if r["visited"]] == ["start", "top"]
