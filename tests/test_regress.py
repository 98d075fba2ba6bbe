"""``twin regress``: suite and baseline checks, the comparison under tolerances, JUnit XML, a
baseline recorded with OPENBLAS_NUM_THREADS=1 passing with =2, and a deliberately worsened
strategy failing the project's quick suite."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from twin.errors import ConfigError
from twin.pipeline.regress import (
    DEFAULT_TOLERANCES,
    EXIT_REGRESSION,
    Tolerance,
    compare,
    junit_xml,
    load_baseline,
    load_suite,
)

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "tests" / "regress" / "quick.toml"
BASELINE = ROOT / "tests" / "regress" / "quick_baseline.json"


def test_the_quick_suite_and_its_baseline_load() -> None:
    suite = load_suite(QUICK)
    assert suite.strategies == ("ring", "random")
    assert suite.tolerances["final_coverage_rgb"] == Tolerance(0.002, 0.0, "higher")
    assert suite.tolerances["auc"].abs == DEFAULT_TOLERANCES["auc"][0]
    base = load_baseline(BASELINE)
    assert set(base) == {"tomato/s0/b2/sweep/ring", "tomato/s0/b2/sweep/random"}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            'schema_version = 1\nstrategy = ["ring"]\n[[scenario]]\n',
            "unknown key 'strategy'; allowed: name, scenario, schema_version, strategies",
        ),
        (
            'schema_version = 2\nstrategies = ["ring"]\n[[scenario]]\n',
            "schema_version 2; allowed: 1",
        ),
        (
            'schema_version = 1\nstrategies = ["ring"]\n[[scenario]]\nplants = "tomato"\n',
            "unknown key 'plants'",
        ),
        (
            'schema_version = 1\nstrategies = ["spiral"]\n[[scenario]]\n',
            "'spiral' is unknown; allowed: fvp",
        ),
        (
            'schema_version = 1\nstrategies = ["ring"]\n[[scenario]]\n[tolerances.coverage]\n'
            "abs = 0.1\n",
            "unknown metric 'coverage'",
        ),
    ],
)
def test_a_bad_suite_is_one_clear_error(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "suite.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        load_suite(path)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"schema_version": 1, "suite": "q", "results": {}, "extra": 1}, "unknown key 'extra'"),
        ({"schema_version": 0, "suite": "q", "results": {}}, "schema_version 0; allowed: 1"),
        (
            {"schema_version": 1, "suite": "q", "results": {"c": {"coverage": 1.0}}},
            "unknown key 'coverage'",
        ),
    ],
)
def test_a_bad_baseline_is_one_clear_error(tmp_path: Path, data: dict, message: str) -> None:
    path = tmp_path / "b.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match=message):
        load_baseline(path)


def test_the_comparison_under_absolute_and_relative_tolerances() -> None:
    tol = {
        "final_coverage_rgb": Tolerance(0.002, 0.0, "higher"),
        "joint_path_rad": Tolerance(0.0, 0.02, "lower"),
    }
    base = {"c": {"final_coverage_rgb": 0.9859, "joint_path_rad": 10.0}}
    verdicts = {
        (0.985, 10.19): ("same", "same"),  # the cross-machine spread passes
        (0.983, 10.0): ("regressed", "same"),
        (0.99, 9.5): ("improved", "improved"),
        (0.9859, 10.21): ("same", "regressed"),  # 2.1 % more path
    }
    for (cov, path), expected in verdicts.items():
        rows = compare({"c": {"final_coverage_rgb": cov, "joint_path_rad": path}}, base, tol)
        assert tuple(r["verdict"] for r in rows) == expected, (cov, path)
    rows = compare({"d": {"final_coverage_rgb": 0.5}}, base, tol)
    assert rows[0]["verdict"] == "missing"
    xml = ET.fromstring(
        junit_xml(
            compare({"c": {"final_coverage_rgb": 0.983, "joint_path_rad": 10.0}}, base, tol), "q"
        )
    )
    assert xml.get("tests") == "2" and xml.get("failures") == "1"
    failing = [tc.get("name") for tc in xml.iter("testcase") if tc.find("failure") is not None]
    assert failing == ["final_coverage_rgb"]


def test_a_baseline_recorded_single_threaded_passes_with_two_blas_threads(tmp_path: Path) -> None:
    base = json.loads(BASELINE.read_text())
    assert base["recorded_with"]["OPENBLAS_NUM_THREADS"] == "1"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl", "OPENBLAS_NUM_THREADS": "2"}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "twin.cli",
            "--quiet",
            "regress",
            str(QUICK),
            "--baseline",
            str(BASELINE),
            "--out",
            str(tmp_path / "r"),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    xml = ET.parse(tmp_path / "r" / "regress.xml").getroot()
    # 2 cells × 7 metrics (no RGB+MS coverage at the sweep fidelity, which captures no MS)
    assert xml.get("failures") == "0" and int(xml.get("tests")) == 14


def test_a_deliberately_worsened_strategy_fails_the_suite(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from algorithms.nbv.bench_steps import RingViewStep
    from algorithms.nbv.strategy import SensedCloud, StepProposal, ViewStrategy
    from twin import strategies_bench
    from twin.cli import main

    class AskewRing:
        """The ring, centred 0.3 m beside the plant: it mostly looks past it."""

        name = "ring"

        def propose(self, sensed: SensedCloud, rng: np.random.Generator) -> StepProposal:
            shifted = SensedCloud(
                sensed.points_m + np.array([0.0, 0.3, 0.0]), sensed.sight_distance_m, sensed.n_views
            )
            return RingViewStep(n_views=2).propose(shifted, rng)

    monkeypatch.setitem(
        strategies_bench.BENCH_STRATEGIES,
        "ring",
        lambda cfg, budget: ViewStrategy((AskewRing(),), max_views=budget),
    )
    suite = tmp_path / "ring.toml"
    suite.write_text(
        QUICK.read_text().replace('strategies = ["ring", "random"]', 'strategies = ["ring"]')
    )
    code = main(
        [
            "--quiet",
            "regress",
            str(suite),
            "--baseline",
            str(BASELINE),
            "--out",
            str(tmp_path / "r"),
        ]
    )
    assert code == EXIT_REGRESSION
    rows = json.loads((tmp_path / "r" / "results.json").read_text())["comparison"]
    regressed = {r["metric"] for r in rows if r["verdict"] == "regressed"}
    assert "final_coverage_rgb" in regressed
