"""The NBV benchmark's results: the tidy table, the summary over seeds and the figures.

Per strategy × plant, over the seeds (mean ± the 95 % confidence half-width of Student's t,
``t_{0.975, n-1} s / sqrt(n)``; blank for one seed):

- ``auc``: the area under the coverage-vs-views curve (RGB, 5 mm) over views 0 … budget,
  divided by the budget, so 1 is full coverage from the first view (a run that stopped
  early, when no reachable view was left, keeps its last coverage to the budget);
- ``final_coverage``: coverage after the last view; ``final_coverage_seen``: the observed
  coverage after it (``coverage_seen_rgb``: of all the views' own points, before fusion and
  the cloud filters; what the delivered cloud falls short of it is what they removed or
  moved);
- ``views_to_90`` / ``views_to_95``: the first view index at which coverage reaches 0.90 /
  0.95 (blank, and counted in ``reached_90``, where a seed never does);
- ``path_per_coverage_point``: the eq. (1) joint path of the whole run [rad] per coverage
  percentage point gained over the starting view;
- ``auc_rgbms`` / ``final_coverage_rgbms``: the same two on the RGB+MS coverage (the points
  the MS camera also saw: the 3DMPC's coverage), where the runs captured MS (full fidelity;
  NaN at the sweep fidelity). Strategies that aim the RGB-D camera alone rank very differently
  here (BENCHMARKS.md).

The oracle's rows are an UPPER REFERENCE (``reference`` true; marked in every output).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

    from twin.outputs import RunDir


def tidy_table(records: list[dict[str, Any]]) -> pd.DataFrame:
    """One row per strategy × plant × seed × view, sorted; failed cells give no rows."""
    import pandas as pd

    rows = [row for r in records if r["status"] == "ok" for row in r["rows"]]
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    return df.sort_values(["plant", "strategy", "seed", "view"]).reset_index(drop=True)


def curve(run: pd.DataFrame, budget: int, column: str = "coverage_rgb") -> np.ndarray:
    """One run's ``column`` at views 0 … budget, the last value held where it stopped."""
    values = run.sort_values("view")[column].to_numpy(dtype=float)
    out = np.empty(budget + 1)
    n = min(len(values), budget + 1)
    out[:n] = values[:n]
    out[n:] = values[n - 1] if n else 0.0
    return out


def auc(c: np.ndarray) -> float:
    """Trapezoidal area under a coverage curve over views 0 … budget, divided by budget."""
    budget = len(c) - 1
    return float(np.trapezoid(c) / budget) if budget else float(c[0])


def views_to(c: np.ndarray, level: float) -> float:
    hit = np.flatnonzero(c >= level)
    return float(hit[0]) if hit.size else math.nan


def mean_ci(values: np.ndarray) -> tuple[float, float]:
    """Mean and 95 % Student-t half-width of the finite ``values`` (NaN half-width for n < 2)."""
    from scipy.stats import t

    v = values[np.isfinite(values)]
    if v.size == 0:
        return math.nan, math.nan
    if v.size < 2:
        return float(v.mean()), math.nan
    return float(v.mean()), float(t.ppf(0.975, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))


SUMMARY_COLUMNS = (
    "auc",
    "final_coverage",
    "views_to_90",
    "views_to_95",
    "path_per_coverage_point",
    "auc_rgbms",
    "final_coverage_rgbms",
    "final_coverage_seen",
)
"""The per-seed quantities of :func:`summarise`, each with its ``_ci95`` column."""


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """The summary table of the module docstring, one row per plant × strategy."""
    import pandas as pd

    out = []
    for (plant, strategy), g in df.groupby(["plant", "strategy"], sort=True):
        budget = int(g["budget"].iloc[0])
        per_seed = []
        for _, run in g.groupby("seed"):
            c = curve(run, budget)
            path = float(run["joint_path_rad"].max())
            gained = 100 * (c[-1] - c[0])
            has_ms = "coverage_rgbms" in run and bool(np.isfinite(run["coverage_rgbms"]).all())
            ms = curve(run, budget, "coverage_rgbms") if has_ms else None
            has_seen = "coverage_seen_rgb" in run
            seen = curve(run, budget, "coverage_seen_rgb")[-1] if has_seen else math.nan
            per_seed.append(
                (
                    auc(c),
                    c[-1],
                    views_to(c, 0.90),
                    views_to(c, 0.95),
                    path / gained if gained > 0 else math.nan,
                    auc(ms) if ms is not None else math.nan,
                    ms[-1] if ms is not None else math.nan,
                    seen,
                )
            )
        a = np.array(per_seed)
        row: dict[str, Any] = {
            "plant": plant,
            "strategy": strategy,
            "reference": bool(g["reference"].any()),
            "seeds": len(per_seed),
            "budget": budget,
        }
        for j, name in enumerate(SUMMARY_COLUMNS):
            row[name], row[f"{name}_ci95"] = mean_ci(a[:, j])
        row["reached_90"] = int(np.isfinite(a[:, 2]).sum())
        row["reached_95"] = int(np.isfinite(a[:, 3]).sum())
        out.append(row)
    return pd.DataFrame(out)


def _fmt(mean: float, ci: float, digits: int = 3) -> str:
    if not math.isfinite(mean):
        return "–"
    return f"{mean:.{digits}f}" + (f" ± {ci:.{digits}f}" if math.isfinite(ci) else "")


def markdown(summary: pd.DataFrame) -> str:
    """The summary as a Markdown table per plant, best AUC first; the oracle marked."""
    lines = [
        "# NBV benchmark summary",
        "",
        "Mean ± 95 % CI (Student t) over seeds. AUC: coverage (RGB, 5 mm) vs views, "
        "normalised by the budget. **oracle** is an upper reference (ground truth), not "
        "a method.",
        "",
    ]
    ms = "auc_rgbms" in summary and bool(np.isfinite(summary["auc_rgbms"]).any())
    seen = "final_coverage_seen" in summary and bool(
        np.isfinite(summary["final_coverage_seen"]).any()
    )
    if seen:
        lines += [
            "Observed: the coverage of all the views' own points, before fusion and the cloud "
            "filters (never decreasing).",
            "",
        ]
    if ms:
        lines += [
            "RGB+MS: the coverage of the points the MS camera also saw (the 3DMPC's).",
            "",
        ]
    for plant, g in summary.groupby("plant"):
        lines += [
            f"## {plant}",
            "",
            "| strategy | AUC | final coverage | "
            + ("final observed | " if seen else "")
            + "views to 90 % | views to 95 % | path per coverage point [rad/pp] | "
            + ("AUC RGB+MS | final coverage RGB+MS | " if ms else "")
            + "seeds |",
            "| --- | --- | --- | "
            + ("--- | " if seen else "")
            + "--- | --- | --- | "
            + ("--- | --- | " if ms else "")
            + "--- |",
        ]
        for _, r in g.sort_values("auc", ascending=False).iterrows():
            name = f"{r.strategy} (upper reference)" if r.reference else r.strategy
            lines.append(
                f"| {name} | {_fmt(r.auc, r.auc_ci95)} | "
                f"{_fmt(r.final_coverage, r.final_coverage_ci95)} | "
                + (f"{_fmt(r.final_coverage_seen, r.final_coverage_seen_ci95)} | " if seen else "")
                + f"{_fmt(r.views_to_90, r.views_to_90_ci95, 1)} ({r.reached_90}/{r.seeds}) | "
                f"{_fmt(r.views_to_95, r.views_to_95_ci95, 1)} ({r.reached_95}/{r.seeds}) | "
                f"{_fmt(r.path_per_coverage_point, r.path_per_coverage_point_ci95, 2)} | "
                + (
                    f"{_fmt(r.auc_rgbms, r.auc_rgbms_ci95)} | "
                    f"{_fmt(r.final_coverage_rgbms, r.final_coverage_rgbms_ci95)} | "
                    if ms
                    else ""
                )
                + f"{r.seeds} |"
            )
        lines.append("")
    return "\n".join(lines)


def write_results(run: RunDir, records: list[dict[str, Any]]) -> dict[str, object]:
    """``table.parquet``, ``summary.csv``, ``summary.md``, ``failed_cells.json``, the
    figures; returns the flat metrics (AUC mean per strategy and plant)."""
    from twin.viz.nbv_figures import plot_auc_bars, plot_coverage_curves, plot_coverage_vs_path

    df = tidy_table(records)
    failed = [{"cell": r["cell"], "error": r["error"]} for r in records if r["status"] != "ok"]
    run.write_json("failed_cells.json", failed)
    metrics: dict[str, object] = {}
    if df.empty:
        return metrics
    run.write_with("table.parquet", lambda p: df.to_parquet(p, index=False))
    summary = summarise(df)
    run.write_with("summary.csv", lambda p: summary.to_csv(p, index=False))
    run.write_with("summary.md", lambda p: p.write_text(markdown(summary)))
    run.write_with("coverage_vs_views.png", lambda p: plot_coverage_curves(df, p))
    run.write_with("auc.png", lambda p: plot_auc_bars(summary, p))
    run.write_with("coverage_vs_path.png", lambda p: plot_coverage_vs_path(df, p))
    for _, r in summary.iterrows():
        metrics[f"auc_{r.strategy}_{r.plant}"] = r.auc
        metrics[f"final_coverage_{r.strategy}_{r.plant}"] = r.final_coverage
        if math.isfinite(r.auc_rgbms):
            metrics[f"auc_rgbms_{r.strategy}_{r.plant}"] = r.auc_rgbms
    return metrics
