"""``report.html`` of ``twin run``: one self-contained page (every figure embedded as a base64
PNG, no external script, style sheet or font), readable offline, with the run's numbers beside
the seed's (Xie et al., §3.2-3.4).
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

__all__ = ["SEED_NUMBERS", "seed_reference", "write_report"]

SEED_NUMBERS: dict[str, dict[str, float]] = {
    # seed §3.3: mean RMSE of the ROI spectra, HR vs FR, per species; ED range means
    "refl_rmse_hr": {"perilla": 0.08, "tomato": 0.07, "rapeseed": 0.10, "mean": 0.083},
    "refl_rmse_fr": {"perilla": 0.22, "tomato": 0.19, "rapeseed": 0.20, "mean": 0.203},
    "ed_range_hr": {"mean": 0.044},
    "ed_range_fr": {"mean": 0.029},
    # seed §3.4: PLSR R² of SPAD, FR → HR
    "spad_r2_hr": {"perilla": 0.88, "tomato": 0.91, "rapeseed": 0.89},
    "spad_r2_fr": {"perilla": 0.82, "tomato": 0.84, "rapeseed": 0.81},
    # seed §3.3 (Figure S1e): NeREF on its test set
    "neref_r2": {"mean": 0.982},
    "neref_rmse": {"mean": 0.051},
    # seed §3.2 (Figure 8): FVP+VVP+AVP coverage
    "coverage_rgb": {"mean": 0.99},
    "coverage_rgbms": {"mean": 0.82},
}
"""The seed's published numbers the report sets beside the run's (species or ``mean``)."""

ROWS: tuple[tuple[str, str], ...] = (
    ("refl_rmse_hr", "reflectance RMSE eq. (6), HR"),
    ("refl_rmse_fr", "reflectance RMSE eq. (6), FR"),
    ("ed_range_hr", "ED range eq. (7), HR"),
    ("ed_range_fr", "ED range eq. (7), FR"),
    ("spad_r2_hr", "SPAD PLSR R², HR"),
    ("spad_r2_fr", "SPAD PLSR R², FR"),
    ("spad_rmse_hr", "SPAD PLSR RMSE, HR"),
    ("spad_rmse_fr", "SPAD PLSR RMSE, FR"),
    ("spad_r2_truth", "SPAD PLSR R², true reflectance (the twin's reference; no rig has it)"),
    ("spad_rmse_truth", "SPAD PLSR RMSE, true reflectance (reference)"),
    ("neref_r2", "NeREF R² (test split)"),
    ("neref_rmse", "NeREF RMSE (test split, normalised DN)"),
    ("coverage_rgb", "coverage eq. (5), RGB"),
    ("coverage_rgbms", "coverage eq. (5), RGB+MS"),
)


def seed_reference(key: str, species: str) -> float | None:
    """The seed's number for ``key`` on ``species`` (its mean where it gives none per
    species), or None."""
    d = SEED_NUMBERS.get(key, {})
    return d.get(species, d.get("mean"))


def _fmt(v: object) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        f = float(v)
        if not math.isfinite(f):
            return "n/a"
        return f"{f:.3f}" if abs(f) < 1000 else f"{f:.0f}"
    return html.escape(str(v))


def _img(path: Path, caption: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (
        f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


STYLE = """
body{font-family:sans-serif;max-width:1100px;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}
td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}
td:first-child,th:first-child{text-align:left}
figure{margin:1em 0}img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:0.9em;color:#555}.note{font-size:0.9em;color:#444}
"""


def write_report(
    path: Path,
    *,
    title: str,
    species: str,
    metrics: Mapping[str, object],
    stages: Sequence[Mapping[str, object]],
    figures: Sequence[tuple[Path, str]],
    notes: Sequence[str] = (),
) -> Path:
    """Write the page to ``path`` (atomically); ``stages``: rows with ``name``, ``reused``,
    ``build_time_s``, ``key``; ``figures``: (PNG, caption) pairs, embedded in order."""
    from twin.outputs import atomic_write

    rows = []
    for key, label in ROWS:
        ref = seed_reference(key, species)
        rows.append(
            f"<tr><td>{html.escape(label)}</td><td>{_fmt(metrics.get(key))}</td>"
            f"<td>{_fmt(ref)}</td><td>{html.escape(key)}</td></tr>"
        )
    stage_rows = [
        f"<tr><td>{html.escape(str(s['name']))}</td>"
        f"<td>{'reused' if s['reused'] else 'built'}</td>"
        f"<td>{_fmt(s['build_time_s'])}</td><td>{html.escape(str(s['key'])[:16])}</td></tr>"
        for s in stages
    ]
    excl = [
        f"<tr><td>{html.escape(k)}</td><td>{_fmt(v)}</td></tr>"
        for k, v in sorted(metrics.items())
        if k.startswith("mpc_")
    ]
    body = [
        f"<h1>{html.escape(title)}</h1>",
        "<p class=note>phenotwin <code>twin run</code>: adaptive acquisition, reference "
        "acquisition, NeREF, FR and HR radiometric calibration, whole-plant 3DMPC, ROI "
        "evaluation against the twin's ground truth and a leave-plants-out PLSR SPAD study. "
        "Seed numbers from Xie et al. §3.2-3.4 (per species where the seed gives them).</p>",
        "<h2>Results beside the seed</h2>",
        "<table><tr><th>quantity</th><th>this run</th><th>seed</th><th>metrics key</th></tr>",
        *rows,
        "</table>",
        *(f"<p class=note>{html.escape(n)}</p>" for n in notes),
        "<h2>Figures</h2>",
        *(_img(p, c) for p, c in figures),
        "<h2>Excluded and calibrated points (all study plants, all views)</h2>",
        "<table><tr><th>count</th><th>points</th></tr>",
        *excl,
        "</table>",
        "<h2>Stages</h2>",
        "<table><tr><th>stage</th><th>this run</th><th>build time [s]</th><th>key</th></tr>",
        *stage_rows,
        "</table>",
        f"<p class=note>wall time of this run: {_fmt(metrics.get('wall_time_s'))} s</p>",
    ]
    text = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>\n"
        + "\n".join(body)
        + "\n</body></html>\n"
    )
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))
