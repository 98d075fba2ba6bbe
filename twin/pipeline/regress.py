"""``twin regress SUITE.toml --baseline FILE``: the NBV benchmark as a regression test for CI.

A suite (TOML, ``schema_version = 1``) names scenarios × strategies and per-metric
tolerances::

    schema_version = 1
    name = "quick"
    strategies = ["ring", "random"]

    [[scenario]]
    plant = "tomato"      # scenarios/<plant>.toml
    seed = 0
    budget = 2            # views after the starting view
    fidelity = "sweep"    # or "full" (twin.pipeline.bench_nbv)

    [tolerances.final_coverage_rgb]
    abs = 0.002           # |new - baseline| <= abs + rel * |baseline| passes
    rel = 0.0
    better = "higher"     # which way is an improvement; the other way beyond it regresses

Every cell runs as in ``twin bench nbv`` (:func:`twin.pipeline.bench_nbv.run_cell`, in this
process) and gives the metrics of :data:`METRICS` (``final_coverage_rgbms`` only where the
cell captured MS: not at the sweep fidelity). Each is compared with the baseline JSON
(``schema_version``, ``suite``, ``results``: cell key → metric → value): beyond its
tolerance in the bad direction it is a **regression** (exit 1), in the good direction an
**improvement** (reported; ``--update`` records it). A cell or metric missing from the
baseline is a regression too (run ``--update`` to add it). ``--update`` writes the baseline
from this run. Outputs in ``--out``: ``regress.xml`` (JUnit, one test case per cell and
metric), ``results.json`` and a flat ``metrics.json``.

Default tolerances (:data:`DEFAULT_TOLERANCES`) come from the spread measured between runs
of one commit: the issue reports coverage 0.9859 on one machine and 0.985 on another (same
seed), 0.0009; runs of the quick suite here with ``OPENBLAS_NUM_THREADS=1`` and ``=2`` gave
identical metrics (``tests/regress/spread.json``: every difference 0.0 on this machine). The
coverage and AUC defaults (0.002) are about twice the cross-machine spread; Chamfer 0.2 mm,
joint path 2 % relative; counts (views, unreachable, collisions) exact.
"""

from __future__ import annotations

import json
import math
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from twin.errors import ConfigError, TwinError

SCHEMA_VERSION = 1
EXIT_REGRESSION = 3
"""``twin regress``'s exit status when a metric regressed (or is missing from the baseline)."""


class RegressionFailed(TwinError):
    """A metric moved the bad way beyond its tolerance; the CLI exits with ``exit_code``."""

    exit_code = EXIT_REGRESSION


METRICS = (
    "final_coverage_rgb",
    "final_coverage_rgbms",
    "auc",
    "final_chamfer_m",
    "joint_path_rad",
    "n_views",
    "n_unreachable",
    "collisions",
)
BETTER = {
    "final_coverage_rgb": "higher",
    "final_coverage_rgbms": "higher",
    "auc": "higher",
    "final_chamfer_m": "lower",
    "joint_path_rad": "lower",
    "n_views": "higher",
    "n_unreachable": "lower",
    "collisions": "lower",
}
DEFAULT_TOLERANCES: dict[str, tuple[float, float]] = {
    "final_coverage_rgb": (0.002, 0.0),
    "final_coverage_rgbms": (0.002, 0.0),
    "auc": (0.002, 0.0),
    "final_chamfer_m": (0.0002, 0.0),
    "joint_path_rad": (0.0, 0.02),
    "n_views": (0.0, 0.0),
    "n_unreachable": (0.0, 0.0),
    "collisions": (0.0, 0.0),
}
"""(abs, rel) per metric (module docstring)."""
SUITE_KEYS = {"schema_version", "name", "strategies", "scenario", "tolerances"}
SCENARIO_KEYS = {"plant", "seed", "budget", "fidelity"}
TOLERANCE_KEYS = {"abs", "rel", "better"}
BASELINE_KEYS = {"schema_version", "suite", "results", "recorded_with"}


@dataclass(frozen=True)
class Tolerance:
    abs: float
    rel: float
    better: str

    def allowed(self, baseline: float) -> float:
        return self.abs + self.rel * abs(baseline)


@dataclass(frozen=True)
class Suite:
    name: str
    strategies: tuple[str, ...]
    scenarios: tuple[dict[str, Any], ...]
    tolerances: dict[str, Tolerance]


def _check_keys(table: dict[str, Any], allowed: set[str], where: str) -> None:
    bad = sorted(set(table) - allowed)
    if bad:
        raise ConfigError(f"{where}: unknown key {bad[0]!r}; allowed: {', '.join(sorted(allowed))}")


def _check_version(data: dict[str, Any], where: str) -> None:
    v = data.get("schema_version")
    if v != SCHEMA_VERSION:
        raise ConfigError(
            f"{where}: schema_version {v!r}; allowed: {SCHEMA_VERSION} (this "
            "twin reads only that version)"
        )


def load_suite(path: str | Path) -> Suite:
    """Read and check a suite file (module docstring); one clear error for a bad one."""
    from twin.pipeline.bench_nbv import FIDELITIES, SPECIES, bench_strategy_names, parse_names

    where = f"suite {path}"
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{where}: cannot be read: {exc}") from None
    _check_version(data, where)
    _check_keys(data, SUITE_KEYS, where)
    strategies = parse_names(
        ",".join(data.get("strategies", [])), bench_strategy_names(), "strategies"
    )
    scenarios = []
    for i, sc in enumerate(data.get("scenario", [])):
        _check_keys(sc, SCENARIO_KEYS, f"{where}: [[scenario]] {i + 1}")
        s = {
            "plant": sc.get("plant", "tomato"),
            "seed": int(sc.get("seed", 0)),
            "budget": int(sc.get("budget", 2)),
            "fidelity": sc.get("fidelity", "sweep"),
        }
        if s["plant"] not in SPECIES or s["fidelity"] not in FIDELITIES or s["budget"] < 1:
            raise ConfigError(
                f"{where}: [[scenario]] {i + 1} {s}; allowed: plant in "
                f"{SPECIES}, fidelity in {FIDELITIES}, budget >= 1"
            )
        scenarios.append(s)
    if not scenarios:
        raise ConfigError(f"{where}: no [[scenario]]; allowed: one or more")
    tol = {m: Tolerance(a, r, BETTER[m]) for m, (a, r) in DEFAULT_TOLERANCES.items()}
    for metric, t in data.get("tolerances", {}).items():
        if metric not in METRICS:
            raise ConfigError(
                f"{where}: [tolerances] unknown metric {metric!r}; allowed: {', '.join(METRICS)}"
            )
        _check_keys(t, TOLERANCE_KEYS, f"{where}: [tolerances.{metric}]")
        better = t.get("better", BETTER[metric])
        if better not in ("higher", "lower"):
            raise ConfigError(
                f"{where}: [tolerances.{metric}] better = {better!r}; allowed: 'higher', 'lower'"
            )
        tol[metric] = Tolerance(float(t.get("abs", 0.0)), float(t.get("rel", 0.0)), better)
    return Suite(str(data.get("name", Path(path).stem)), strategies, tuple(scenarios), tol)


def load_baseline(path: str | Path) -> dict[str, dict[str, float]]:
    where = f"baseline {path}"
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{where}: cannot be read: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(
            f"{where}: expected a JSON object with keys {', '.join(sorted(BASELINE_KEYS))}"
        )
    _check_version(data, where)
    _check_keys(data, BASELINE_KEYS, where)
    for key, metrics in data.get("results", {}).items():
        _check_keys(metrics, set(METRICS), f"{where}: results[{key!r}]")
    return dict(data.get("results", {}))


def cell_metrics(record: dict[str, Any]) -> dict[str, float]:
    """The regression metrics of one cell's record (:func:`run_cell`); without
    ``final_coverage_rgbms`` where the cell captured no MS (the sweep fidelity)."""
    import pandas as pd

    from twin.pipeline.bench_nbv_summary import auc, curve

    if record["status"] != "ok":
        raise ConfigError(f"cell {record['cell']} failed: {record['error']}")
    run = pd.DataFrame(record["rows"]).sort_values("view")
    last = run.iloc[-1]
    out = {
        "final_coverage_rgb": float(last.coverage_rgb),
        "final_coverage_rgbms": float(last.coverage_rgbms),
        "auc": auc(curve(run, int(last.budget))),
        "final_chamfer_m": float(last.chamfer_m),
        "joint_path_rad": float(last.joint_path_rad),
        "n_views": float(len(run) - 1),
        "n_unreachable": float(last.n_unreachable),
        "collisions": float(last.collisions),
    }
    if math.isnan(out["final_coverage_rgbms"]):  # the sweep fidelity captures no MS
        del out["final_coverage_rgbms"]
    return out


def compare(
    results: dict[str, dict[str, float]],
    baseline: dict[str, dict[str, float]],
    tolerances: dict[str, Tolerance],
) -> list[dict[str, Any]]:
    """Per cell and metric: baseline, new value, difference, allowed, and the verdict
    ``same`` / ``improved`` / ``regressed`` / ``missing`` (not in the baseline)."""
    out = []
    for key, metrics in results.items():
        for m, v in metrics.items():
            base = baseline.get(key, {}).get(m)
            tol = tolerances[m]
            if base is None:
                out.append(
                    {
                        "cell": key,
                        "metric": m,
                        "baseline": None,
                        "value": v,
                        "diff": None,
                        "allowed": None,
                        "verdict": "missing",
                    }
                )
                continue
            diff = v - base
            allowed = tol.allowed(base)
            if abs(diff) <= allowed or (math.isnan(v) and math.isnan(base)):
                verdict = "same"
            else:
                up_is_good = tol.better == "higher"
                verdict = "improved" if (diff > 0) == up_is_good else "regressed"
            out.append(
                {
                    "cell": key,
                    "metric": m,
                    "baseline": base,
                    "value": v,
                    "diff": diff,
                    "allowed": allowed,
                    "verdict": verdict,
                }
            )
    return out


def junit_xml(rows: list[dict[str, Any]], suite: str) -> bytes:
    """JUnit XML: one test case per cell and metric; a regression or missing value fails."""
    bad = [r for r in rows if r["verdict"] in ("regressed", "missing")]
    ts = ET.Element(
        "testsuite",
        name=f"twin regress {suite}",
        tests=str(len(rows)),
        failures=str(len(bad)),
        errors="0",
    )
    for r in rows:
        tc = ET.SubElement(ts, "testcase", classname=f"{suite}.{r['cell']}", name=r["metric"])
        if r["verdict"] in ("regressed", "missing"):
            f = ET.SubElement(tc, "failure", message=f"{r['metric']} {r['verdict']}")
            f.text = (
                f"baseline {r['baseline']}, now {r['value']}, diff {r['diff']}, "
                f"allowed ±{r['allowed']}"
            )
    return ET.tostring(ts, encoding="utf-8", xml_declaration=True)


def table(rows: list[dict[str, Any]]) -> str:
    """What moved (every verdict but ``same``), one line each."""
    moved = [r for r in rows if r["verdict"] != "same"]
    if not moved:
        return f"all {len(rows)} metrics within tolerance"

    def f(x: float | None) -> str:
        return "-" if x is None else f"{x:.6g}"

    lines = [
        f"{'cell':40s} {'metric':22s} {'baseline':>12s} {'now':>12s} {'diff':>12s} "
        f"{'allowed':>10s} verdict"
    ]
    for r in moved:
        lines.append(
            f"{r['cell']:40s} {r['metric']:22s} {f(r['baseline']):>12s} "
            f"{f(r['value']):>12s} {f(r['diff']):>12s} {f(r['allowed']):>10s} "
            f"{r['verdict']}"
        )
    return "\n".join(lines)


def run_suite(suite: Suite) -> dict[str, dict[str, float]]:
    """Every scenario × strategy cell, in this process; metrics by cell key."""
    from twin.pipeline.bench_nbv import Cell, _safe_run

    results = {}
    for sc in suite.scenarios:
        for strategy in suite.strategies:
            cell = Cell(strategy, sc["plant"], sc["seed"], sc["budget"], sc["fidelity"])
            key = f"{cell.plant}/s{cell.seed}/b{cell.budget}/{cell.fidelity}/{strategy}"
            results[key] = cell_metrics(_safe_run(cell))
    return results


def run_regress(
    suite_path: str, out: str | Path, baseline: str, update: bool = False, quiet: bool = False
) -> dict[str, object]:
    """``twin regress`` (module docstring); raises :class:`RegressionFailed` on a
    regression, after writing every output."""
    from twin.outputs import RunDir, atomic_write

    suite = load_suite(suite_path)
    base_path = Path(baseline)
    base = {} if update and not base_path.exists() else load_baseline(base_path)
    run = RunDir(out, command="regress")
    results = run_suite(suite)
    rows = compare(results, base, suite.tolerances)
    run.write_json("results.json", {"suite": suite.name, "results": results, "comparison": rows})
    run.write_with("regress.xml", lambda p: p.write_bytes(junit_xml(rows, suite.name)))
    print(table(rows))
    n_bad = sum(r["verdict"] in ("regressed", "missing") for r in rows)
    if update:
        import os

        from twin import manifest

        record = {
            "schema_version": SCHEMA_VERSION,
            "suite": suite.name,
            "recorded_with": {
                "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", ""),
                "code_version": manifest.code_version()[0],
            },
            "results": results,
        }
        atomic_write(base_path, lambda p: p.write_text(json.dumps(record, indent=1) + "\n"))
        print(f"baseline {base_path} updated ({len(results)} cells)")
        n_bad = 0
    run.add_metrics(
        {
            "suite": suite.name,
            "n_cells": len(results),
            "n_metrics": len(rows),
            "n_regressed": sum(r["verdict"] == "regressed" for r in rows),
            "n_missing": sum(r["verdict"] == "missing" for r in rows),
            "n_improved": sum(r["verdict"] == "improved" for r in rows),
            "baseline_updated": update,
        }
    )
    if n_bad:
        raise RegressionFailed(
            f"{n_bad} metric(s) regressed or missing against {base_path} "
            f"(see {run.path}/regress.xml)"
        )
    return dict(run.metrics)
