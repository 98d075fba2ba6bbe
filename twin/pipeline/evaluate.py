"""Evaluation of calibrated 3DMPCs against the twin's ground truth (seed sections 2.4 and 3.3-3.4,
Figures 9, 11, 12 and S2).

* **ROIs** (seed §2.4.2, "6 ROIs for each plant", measured by an ASD leaf clip): six discs of
  radius ``radius_m`` on the surfaces of six different leaves, centred on points of the true
  leaf surface that the 3DMPC covers. A 3DMPC point is inside an ROI when it lies within
  ``radius_m`` of the centre and within ``thickness_m`` of the leaf's tangent plane there.
* **Per-view ROI spectra**: for each view's single-frame 3DMPC, the mean reflectance of its
  points inside the ROI (views with fewer than ``min_view_points`` such points did not see
  the ROI). RMSE eq. (6) against the leaf's true band reflectance and ED range eq. (7) over
  those views, for FR and for HR.
* **Ground truth**: the leaf's PROSPECT-D reflectance, the very material the renderer shades
  that leaf with, averaged over each band's response; SPAD from the leaf's Cab by Markwell
  et al. (1995) (:func:`algorithms.traits.spad_from_cab`).
* **Study**: ROI spectra of many plants → leave-plants-out PLSR of SPAD for FR and HR per
  species (:func:`algorithms.traits.cross_validated_plsr`), per-band Pearson |r| (eq. (4)),
  and a SPAD map of a plant (a PLSR model of all the species' ROIs applied to every point).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.metrics.spectral import ed_range, pearson_per_band, spectral_rmse
from algorithms.traits import cross_validated_plsr, spad_from_cab
from algorithms.traits.plsr import PLSRResult, select_components
from twin.pipeline.mpc import PlantMPC
from twin.spectra.bands import band_weights, integrate_bands
from twin.types import Band

__all__ = [
    "ROI",
    "PlantEvaluation",
    "RoiSample",
    "StudyResult",
    "evaluate_plant",
    "leaf_band_reflectance",
    "leaf_spad",
    "run_spad_study",
    "sample_rois",
    "spad_map",
]

METHODS = ("hr", "fr")
STUDY_METHODS = (*METHODS, "truth")
"""The SPAD study's inputs: the two calibrations and, as the twin's reference, the leaves'
true reflectance (what the PLSR gives with a perfect calibration; no rig has it)."""


def leaf_band_reflectance(plant: object, bands: Sequence[Band]) -> NDArray[np.float64]:
    """(L, B) true band reflectance of every leaf: the renderer's own per-leaf materials
    (``twin.sensors.renderer._leaf_materials``, PROSPECT-D of each leaf's traits) averaged
    over each band's response (``twin.spectra.band_weights``)."""
    from twin.sensors.renderer import _leaf_materials

    mats = _leaf_materials(plant)
    spectra = np.stack([m.reflectance for m in mats])
    return np.asarray(integrate_bands(spectra, band_weights(tuple(bands))), dtype=np.float64)


def leaf_spad(plant: object) -> NDArray[np.float64]:
    """(L,) SPAD of every leaf from its Cab (Markwell et al. 1995)."""
    return spad_from_cab([leaf.cab_ug_cm2 for leaf in plant.leaves])  # type: ignore[attr-defined]


@dataclass(frozen=True)
class ROI:
    """A disc on one leaf: centre and unit normal in the base frame [m], radius [m]."""

    leaf_id: int
    centre_m: NDArray[np.float64]
    normal: NDArray[np.float64]
    radius_m: float
    thickness_m: float

    def contains(self, points_m: ArrayLike) -> NDArray[np.bool_]:
        d = np.asarray(points_m, dtype=np.float64) - self.centre_m
        return (np.linalg.norm(d, axis=1) <= self.radius_m) & (
            np.abs(d @ self.normal) <= self.thickness_m
        )


def sample_rois(
    plant: object,
    base_T_plant: ArrayLike,
    mpc: PlantMPC,
    *,
    n_rois: int = 6,
    radius_m: float = 0.008,
    thickness_m: float = 0.004,
    min_points: int = 10,
    rng: np.random.Generator | int = 0,
) -> list[ROI]:
    """Up to ``n_rois`` ROIs, on different leaves where the plant has that many (leaves drawn in
    a random order; on each, a random true-surface point whose disc holds at least
    ``min_points`` fused 3DMPC points carrying every calibration the cloud has, FR and HR:
    where the MS camera saw the leaf, as a leaf clip's spot is where the spectrum is measured,
    and the same spots for both methods, so their errors are compared on the same leaves);
    a plant with fewer usable leaves gets more than one disc on a leaf, each centred at least
    two radii from the others (a second clip spot), until ``n_rois`` or no leaf has room."""
    from scipy.spatial import cKDTree

    gen = np.random.default_rng(rng)
    t = np.asarray(base_T_plant, dtype=np.float64)
    samples = plant.sample_surface(0.003, gen)  # type: ignore[attr-defined]
    pts = samples.points @ t[:3, :3].T + t[:3, 3]
    nrm = samples.normals @ t[:3, :3].T
    names = [n for n in ("refl_hr", "refl_fr") if n in mpc.cloud.attribute_names]
    measured = np.ones(len(mpc.cloud), dtype=bool) if names else np.zeros(len(mpc.cloud), bool)
    for name in names:
        measured &= np.all(np.isfinite(mpc.cloud.attribute(name)), axis=1)
    cloud = mpc.cloud.points_m[measured]
    if len(cloud) == 0:
        return []
    tree = cKDTree(cloud)
    rois: list[ROI] = []
    leaves = np.unique(samples.leaf_id[samples.leaf_id >= 0])
    full: set[int] = set()  # leaves where no further disc fits
    while len(rois) < n_rois and len(full) < len(leaves):
        added = False
        for leaf in gen.permutation(leaves):
            if int(leaf) in full:
                continue
            taken = [r.centre_m for r in rois if r.leaf_id == int(leaf)]
            cand = np.flatnonzero(samples.leaf_id == leaf)
            found = None
            for i in gen.permutation(cand)[:200]:
                if taken and min(np.linalg.norm(pts[i] - c) for c in taken) < 2 * radius_m:
                    continue
                roi = ROI(int(leaf), pts[i], nrm[i] / np.linalg.norm(nrm[i]), radius_m, thickness_m)
                near = tree.query_ball_point(pts[i], radius_m)
                if len(near) >= min_points and int(roi.contains(cloud[near]).sum()) >= min_points:
                    found = roi
                    break
            if found is None:
                full.add(int(leaf))
                continue
            rois.append(found)
            added = True
            if len(rois) == n_rois:
                break
        if not added:
            break
    return rois


@dataclass(frozen=True)
class RoiResult:
    """One ROI: per-view spectra (N_v, B) for each method, the fused 3DMPC spectrum (B,), the
    truth (B,) and SPAD, eq. (6) RMSE and eq. (7) ED range (NaN with < 1 / < 2 views)."""

    roi: ROI
    truth: NDArray[np.float64]
    spad: float
    view_spectra: dict[str, NDArray[np.float64]]
    fused: dict[str, NDArray[np.float64]]
    rmse: dict[str, float]
    ed_range: dict[str, float]


@dataclass
class PlantEvaluation:
    plant_id: str
    species: str
    rois: list[RoiResult] = field(default_factory=list)

    def metrics(self) -> dict[str, float]:
        """Flat means over the ROIs: ``refl_rmse_hr``, ``refl_rmse_fr``, ``ed_range_hr``,
        ``ed_range_fr`` (NaN-ignoring; NaN where no ROI had the value) and ``n_rois``."""
        out: dict[str, float] = {"n_rois": float(len(self.rois))}
        for m in METHODS:
            r = np.array([x.rmse[m] for x in self.rois], dtype=float)
            e = np.array([x.ed_range[m] for x in self.rois], dtype=float)
            out[f"refl_rmse_{m}"] = float(np.nanmean(r)) if np.isfinite(r).any() else float("nan")
            out[f"ed_range_{m}"] = float(np.nanmean(e)) if np.isfinite(e).any() else float("nan")
        return out

    def samples(self) -> list[RoiSample]:
        return [
            RoiSample(
                self.species,
                self.plant_id,
                r.roi.leaf_id,
                r.spad,
                r.fused.get("hr"),
                r.fused.get("fr"),
                np.asarray(r.truth, dtype=np.float64),
            )
            for r in self.rois
        ]


def _view_spectra(
    mpc: PlantMPC, roi: ROI, method: str, min_view_points: int
) -> NDArray[np.float64]:
    rows = []
    for view in mpc.views:
        refl = view.reflectance_hr if method == "hr" else view.reflectance_fr
        if refl is None or len(view) == 0:
            continue
        inside = roi.contains(view.points_base_m) & np.all(np.isfinite(refl), axis=1)
        if int(inside.sum()) >= min_view_points:
            rows.append(refl[inside].mean(axis=0))
    n_bands = mpc.views[0].rate.shape[1] if mpc.views else 0
    return np.array(rows) if rows else np.empty((0, n_bands))


def evaluate_plant(
    plant: object,
    base_T_plant: ArrayLike,
    mpc: PlantMPC,
    bands: Sequence[Band],
    *,
    plant_id: str,
    n_rois: int = 6,
    radius_m: float = 0.008,
    min_view_points: int = 3,
    rng: np.random.Generator | int = 0,
) -> PlantEvaluation:
    """ROIs of one plant with eq. (6)/(7) of FR and HR against the true leaf reflectance."""
    truth = leaf_band_reflectance(plant, bands)
    spad = leaf_spad(plant)
    ev = PlantEvaluation(plant_id, str(getattr(plant, "species", "")))
    cloud = mpc.cloud.points_m
    for roi in sample_rois(plant, base_T_plant, mpc, n_rois=n_rois, radius_m=radius_m, rng=rng):
        views, fused, rmse, edr = {}, {}, {}, {}
        inside = roi.contains(cloud)
        for m in METHODS:
            vs = _view_spectra(mpc, roi, m, min_view_points)
            views[m] = vs
            rmse[m] = spectral_rmse(vs, truth[roi.leaf_id]) if len(vs) else float("nan")
            edr[m] = ed_range(vs) if len(vs) >= 2 else float("nan")
            name = f"refl_{m}"
            if name in mpc.cloud.attribute_names:
                vals = mpc.cloud.attribute(name)[inside]
                ok = np.all(np.isfinite(vals), axis=1)
                fused[m] = vals[ok].mean(axis=0) if ok.any() else np.full(len(bands), np.nan)
        ev.rois.append(
            RoiResult(roi, truth[roi.leaf_id], float(spad[roi.leaf_id]), views, fused, rmse, edr)
        )
    return ev


@dataclass(frozen=True)
class RoiSample:
    """One ROI of a study: its plant, leaf, true SPAD and 3DMPC spectra (B,) per method."""

    species: str
    plant_id: str
    leaf_id: int
    spad: float
    spectrum_hr: NDArray[np.float64] | None
    spectrum_fr: NDArray[np.float64] | None
    spectrum_truth: NDArray[np.float64] | None = None
    """The leaf's true band reflectance (the twin's ground truth; no rig has it): the study's
    reference of what a perfect calibration would give (:data:`STUDY_METHODS`)."""


@dataclass(frozen=True)
class SpeciesStudy:
    species: str
    n_rois: int
    n_plants: int
    plsr: dict[str, PLSRResult]
    pearson_abs: dict[str, NDArray[np.float64]]


@dataclass(frozen=True)
class StudyResult:
    species: dict[str, SpeciesStudy]

    def metrics(self) -> dict[str, float]:
        """``spad_r2_<m>``/``spad_rmse_<m>`` (mean over species) and per species
        ``spad_r2_<m>_<species>``, ``spad_rmse_<m>_<species>``, ``study_rois_<species>``."""
        out: dict[str, float] = {}
        for m in STUDY_METHODS:
            r2 = [s.plsr[m].r2 for s in self.species.values() if m in s.plsr]
            rm = [s.plsr[m].rmse for s in self.species.values() if m in s.plsr]
            out[f"spad_r2_{m}"] = float(np.mean(r2)) if r2 else float("nan")
            out[f"spad_rmse_{m}"] = float(np.mean(rm)) if rm else float("nan")
            for name, s in self.species.items():
                if m in s.plsr:
                    out[f"spad_r2_{m}_{name}"] = s.plsr[m].r2
                    out[f"spad_rmse_{m}_{name}"] = s.plsr[m].rmse
        for name, s in self.species.items():
            out[f"study_rois_{name}"] = float(s.n_rois)
        return out


def _xy(
    samples: Sequence[RoiSample], method: str
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.str_]]:
    rows: list[tuple[NDArray[np.float64], float, str]] = []
    for s in samples:
        spectrum = getattr(s, f"spectrum_{method}")
        if spectrum is not None and np.all(np.isfinite(spectrum)):
            rows.append((spectrum, s.spad, s.plant_id))
    if not rows:
        return np.empty((0, 0)), np.empty(0), np.empty(0, dtype=str)
    return (
        np.stack([r[0] for r in rows]),
        np.array([r[1] for r in rows]),
        np.array([r[2] for r in rows]),
    )


def run_spad_study(
    samples: Sequence[RoiSample], *, min_rois: int = 60, max_components: int = 10
) -> StudyResult:
    """Leave-plants-out PLSR of SPAD on FR and HR ROI spectra (and on the true spectra, the
    twin's reference, where the samples carry them), per species, and per-band
    Pearson |r| (eq. (4)). A species with fewer than ``min_rois`` usable ROIs raises
    ValueError (the issue's floor for a result that means something)."""
    out: dict[str, SpeciesStudy] = {}
    for species in sorted({s.species for s in samples}):
        sub = [s for s in samples if s.species == species]
        plsr: dict[str, PLSRResult] = {}
        pear: dict[str, NDArray[np.float64]] = {}
        for m in STUDY_METHODS:
            x, y, g = _xy(sub, m)
            if len(y) == 0:
                continue
            if len(y) < min_rois:
                raise ValueError(
                    f"species {species!r}: {len(y)} usable {m.upper()} ROIs, at "
                    f"least {min_rois} required (add plants to the study)"
                )
            plsr[m] = cross_validated_plsr(x, y, g, max_components=max_components)
            pear[m] = np.abs(pearson_per_band(x, y))
        out[species] = SpeciesStudy(species, len(sub), len({s.plant_id for s in sub}), plsr, pear)
    return StudyResult(out)


def spad_map(
    samples: Sequence[RoiSample],
    mpc: PlantMPC | ArrayLike,
    method: str = "hr",
    *,
    max_components: int = 10,
) -> NDArray[np.float64]:
    """(V,) SPAD predicted at every fused 3DMPC point (NaN where its reflectance is missing)
    by a PLSR model of all ``samples`` (components by grouped CV over their plants).

    ``mpc``: the whole-plant 3DMPC, or its (V, B) ``method`` reflectance (e.g. read back from
    its PLY)."""
    from sklearn.cross_decomposition import PLSRegression

    x, y, g = _xy(samples, method)
    if len(y) == 0:
        raise ValueError(f"no ROI sample carries {method.upper()} reflectance")
    k = select_components(x, y, g, max_components=max_components)
    model = PLSRegression(n_components=k, scale=True).fit(x, y)
    refl = (
        mpc.reflectance(method) if isinstance(mpc, PlantMPC) else np.asarray(mpc, dtype=np.float64)
    )
    ok = np.all(np.isfinite(refl), axis=1)
    out = np.full(len(refl), np.nan)
    if ok.any():
        out[ok] = model.predict(refl[ok]).ravel()
    return out
