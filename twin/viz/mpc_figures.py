"""Figures of the calibrated 3DMPC evaluation, after the seed's Figures 9-12 and S2:

* :func:`plot_roi_errors` (Figure 9): RMSE eq. (6) and ED range eq. (7) per ROI, FR vs HR;
* :func:`plot_band_map` (Figure 10): one band's reflectance on the plant (default the band
  nearest 740.7 nm), FR beside HR, side view of the base frame;
* :func:`plot_plsr` (Figure 11): PLSR predicted vs observed SPAD per species, FR and HR;
* :func:`plot_pearson` (Figure S2): per-band |r| between reflectance and SPAD;
* :func:`plot_spad_map` (Figure 12): the SPAD predicted at every 3DMPC point beside its RGB.

Each writes one PNG atomically and returns its path.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from twin.outputs import atomic_write

__all__ = [
    "nearest_band",
    "plot_band_map",
    "plot_pearson",
    "plot_plsr",
    "plot_roi_errors",
    "plot_spad_map",
]

SEED_WAVELENGTH_NM = 740.7
"""The band the seed's Figure 10 shows [nm]."""


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str | Path) -> Path:
    plt = _plt()
    out = atomic_write(Path(path), lambda p: fig.savefig(p, format="png", bbox_inches="tight"))
    plt.close(fig)
    return out


def nearest_band(centres_nm: Sequence[float], wavelength_nm: float = SEED_WAVELENGTH_NM) -> int:
    """Index of the band whose centre is nearest ``wavelength_nm``."""
    c = np.asarray(centres_nm, dtype=np.float64)
    if c.size == 0:
        raise ValueError("no band centres given")
    return int(np.argmin(np.abs(c - wavelength_nm)))


def _side_view(
    ax: Any, pts: NDArray, values: NDArray, *, vmin: float, vmax: float, cmap: str, title: str
) -> Any:
    ok = np.isfinite(values)
    order = np.argsort(pts[ok, 1])[::-1]  # far points first (viewed from −y)
    sc = ax.scatter(
        pts[ok, 0][order],
        pts[ok, 2][order],
        c=values[ok][order],
        s=1.5,
        cmap=cmap,
        vmin=vmin,
        vmax=vmax,
        linewidths=0,
    )
    _label_side_view(ax)
    ax.set_title(title, fontsize=10)
    return sc


def _label_side_view(ax: Any) -> None:
    """Equal axes, x below, z on the leftmost panel only (the panels share z)."""
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    spec = ax.get_subplotspec()
    if spec is None or spec.is_first_col():
        ax.set_ylabel("z [m]")


def plot_band_map(
    path: str | Path,
    points_m: ArrayLike,
    refl_fr: ArrayLike | None,
    refl_hr: ArrayLike | None,
    band: int,
    band_label: str,
    *,
    vmin: float = 0.0,
    vmax: float = 0.8,
) -> Path:
    """Figure 10-like: reflectance of ``band`` on the plant points (V, 3), FR | HR."""
    plt = _plt()
    pts = np.asarray(points_m, dtype=np.float64)
    fig, axes = plt.subplots(1, 2, figsize=(10, 5), dpi=110, sharey=True)
    sc = None
    for ax, refl, name in ((axes[0], refl_fr, "FR"), (axes[1], refl_hr, "HR")):
        if refl is None:
            ax.text(0.5, 0.5, f"no {name} calibration", ha="center", transform=ax.transAxes)
            ax.set_axis_off()
            continue
        vals = np.asarray(refl, dtype=np.float64)[:, band]
        fin = vals[np.isfinite(vals)]
        spread = (
            f"\n5-95 %: {np.percentile(fin, 5):.2f}-{np.percentile(fin, 95):.2f}"
            if fin.size
            else ""
        )
        sc = _side_view(
            ax,
            pts,
            vals,
            vmin=vmin,
            vmax=vmax,
            cmap="viridis",
            title=f"{name} reflectance at {band_label}{spread}",
        )
    if sc is not None:
        fig.colorbar(sc, ax=axes, shrink=0.8, label="reflectance [-]")
    return _save(fig, path)


def plot_roi_errors(
    path: str | Path,
    roi_labels: Sequence[str],
    rmse: Mapping[str, ArrayLike],
    ed: Mapping[str, ArrayLike],
) -> Path:
    """Figure 9-like: bars per ROI of RMSE (eq. 6) and ED range (eq. 7), FR beside HR."""
    plt = _plt()
    x = np.arange(len(roi_labels))
    fig, axes = plt.subplots(2, 1, figsize=(max(6.0, 0.35 * len(x) + 2), 6), dpi=110, sharex=True)
    for ax, data, name in ((axes[0], rmse, "RMSE eq. (6)"), (axes[1], ed, "ED range eq. (7)")):
        for k, (m, colour) in enumerate((("fr", "tab:orange"), ("hr", "tab:blue"))):
            vals = np.asarray(data.get(m, np.full(len(x), np.nan)), dtype=np.float64)
            mean = np.nanmean(vals) if np.isfinite(vals).any() else float("nan")
            ax.bar(
                x + (k - 0.5) * 0.4, vals, 0.4, color=colour, label=f"{m.upper()} (mean {mean:.3f})"
            )
        ax.set_ylabel(name)
        ax.legend(fontsize=8)
    axes[1].set_xticks(x, roi_labels, rotation=90, fontsize=7)
    axes[1].set_xlabel("ROI")
    return _save(fig, path)


def plot_plsr(path: str | Path, results: dict[str, dict[str, Any]]) -> Path:
    """Figure 11-like: ``results[species][method]`` is a PLSRResult; one panel per pair (FR,
    HR, and the true reflectance as the twin's reference where present)."""
    plt = _plt()
    species = list(results)
    methods = [m for m in ("fr", "hr", "truth") if any(m in r for r in results.values())]
    if not species or not methods:
        fig, ax = plt.subplots(figsize=(6, 3), dpi=110)
        ax.text(0.5, 0.5, "no PLSR result (too few ROIs)", ha="center", va="center")
        ax.set_axis_off()
        return _save(fig, path)
    fig, axes = plt.subplots(
        len(species),
        len(methods),
        figsize=(4 * len(methods), 3.8 * len(species)),
        dpi=110,
        squeeze=False,
    )
    for i, sp in enumerate(species):
        for j, m in enumerate(methods):
            ax = axes[i, j]
            res = results[sp].get(m)
            if res is None:
                ax.set_axis_off()
                continue
            name = "true reflectance (reference)" if m == "truth" else m.upper()
            lo = float(min(res.observed.min(), res.predicted.min()))
            hi = float(max(res.observed.max(), res.predicted.max()))
            ax.scatter(res.observed, res.predicted, s=8)
            ax.plot([lo, hi], [lo, hi], "k--", lw=1)
            ax.set_title(f"{sp} {name}:\nR² {res.r2:.2f}, RMSE {res.rmse:.2f}", fontsize=10)
            ax.set_xlabel("observed SPAD")
            if j == 0:
                ax.set_ylabel("predicted SPAD")
    fig.tight_layout()
    return _save(fig, path)


def plot_pearson(
    path: str | Path,
    centres_nm: Sequence[float],
    pearson_abs: Mapping[str, Mapping[str, ArrayLike]],
) -> Path:
    """Figure S2-like: |r| per band, ``pearson_abs[species][method]`` (B,)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    for sp, per in pearson_abs.items():
        for m, style in (("fr", "--"), ("hr", "-"), ("truth", ":")):
            if m in per:
                name = "true reflectance (reference)" if m == "truth" else m.upper()
                ax.plot(centres_nm, np.asarray(per[m]), style, marker=".", label=f"{sp} {name}")
    ax.set_xlabel("band centre [nm]")
    ax.set_ylabel("|Pearson r| with SPAD")
    ax.set_ylim(0, 1)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_spad_map(path: str | Path, points_m: ArrayLike, rgb: ArrayLike, spad: ArrayLike) -> Path:
    """Figure 12-like: RGB of the 3DMPC beside its per-point predicted SPAD."""
    plt = _plt()
    pts = np.asarray(points_m, dtype=np.float64)
    col = np.clip(np.nan_to_num(np.asarray(rgb, dtype=np.float64)) / 255.0, 0, 1)
    s = np.asarray(spad, dtype=np.float64)
    fig, axes = plt.subplots(1, 2, figsize=(10, 5), dpi=110, sharey=True)
    order = np.argsort(pts[:, 1])[::-1]
    axes[0].scatter(pts[order, 0], pts[order, 2], c=col[order], s=1.5, linewidths=0)
    _label_side_view(axes[0])
    axes[0].set_title("RGB", fontsize=10)
    fin = s[np.isfinite(s)]
    lo, hi = (np.percentile(fin, 2), np.percentile(fin, 98)) if fin.size else (0, 1)
    sc = _side_view(axes[1], pts, s, vmin=lo, vmax=hi, cmap="RdYlGn", title="predicted SPAD")
    fig.colorbar(sc, ax=axes, shrink=0.8, label="SPAD")
    return _save(fig, path)
