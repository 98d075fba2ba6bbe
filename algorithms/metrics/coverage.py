"""Point-cloud completeness, the seed's eq. (5): ``Coverage = V_fusion / V_gt``.

Seed §2.4.1: "Both the fused point clouds and the ground truth were down-sampled using the
voxel-grid filter to ensure the same spatial occupancy of a single point." Read literally, that
is two operations, and :func:`coverage` does both when ``filter_voxel_m`` is given:

1. the *filter*: both clouds pass through the same voxel-grid filter as the fusion
   (:func:`algorithms.fusion.voxel.voxel_downsample`: one centroid per occupied voxel of edge
   ``filter_voxel_m`` on the grid at ``filter_origin_m``; the fused cloud already is such a
   cloud, so for it the filter changes nothing), so that one point of either cloud stands for
   the same patch of surface;
2. the *count*: occupied voxels of both filtered clouds on one common coverage grid of edge
   ``voxel_m`` (same ``origin_m``, default the frame origin, never a cloud's own bounding-box
   corner, which would shift with outliers). ``V_gt`` counts the ground truth's.

With ``filter_voxel_m=None`` step 1 is skipped (the "dense ground truth" reading): dense ground
truth samples fill every coverage voxel the surface passes through, while a fused cloud of one
centroid per 2 mm voxel leaves out the 5 mm voxels that the surface only grazes (the centroid
of a 2 mm voxel straddling a 5 mm voxel's face lies in one of the two), so even a perfectly
observed surface scores below 1 (:func:`coverage` of a surface's own 2 mm centroids against
its dense samples: 0.895 on a tilted leaf at 5 mm, ``tests/test_metrics_coverage.py``).
Under the seed's reading the same perfect observation scores exactly 1.

``V_fusion`` is read here as the number of occupied voxels of the fused cloud that are *also*
occupied in the ground truth. Counting every fused voxel (the literal "number of voxels of the
fused point cloud") would let noise, flying pixels, the pot or the soil raise coverage — even
above 1 — without a single extra leaf voxel being seen; that plain ratio is still reported as
``plain_ratio`` for comparison with numbers computed that way.

``tolerance_voxels = r > 0`` counts a ground-truth voxel as covered when a fused voxel lies
within ``r`` voxels of it (Chebyshev distance), absorbing sensor noise of up to ~r voxels;
``r = 0`` is eq. (5) exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.fusion._arrays import as_points, positive
from algorithms.fusion.voxel import (
    occupied_keys,
    pack_coords,
    unpack_keys,
    voxel_coords,
    voxel_downsample,
)
from algorithms.keys import find_keys

__all__ = [
    "CoverageResult",
    "CumulativeCoverage",
    "LabelCoverage",
    "coverage",
    "coverage_of_keys",
    "per_label_coverage",
    "voxel_filter",
]


@dataclass(frozen=True)
class CoverageResult:
    """Eq. (5) on one voxel grid.

    ``coverage`` = ``n_covered_gt_voxels / n_gt_voxels`` ∈ [0, 1]; ``plain_ratio`` =
    ``n_fused_voxels / n_gt_voxels`` (all fused voxels, may exceed 1); ``n_fused_outside`` fused
    voxels matched no ground-truth voxel (noise, background); ``voxel_m`` [m].
    """

    coverage: float
    plain_ratio: float
    n_gt_voxels: int
    n_fused_voxels: int
    n_covered_gt_voxels: int
    n_fused_outside: int
    voxel_m: float
    tolerance_voxels: int

    @property
    def precision(self) -> float:
        """Fraction of fused voxels that lie on (or within tolerance of) the ground truth."""
        if self.n_fused_voxels == 0:
            return float("nan")
        return 1.0 - self.n_fused_outside / self.n_fused_voxels


@dataclass(frozen=True)
class LabelCoverage:
    """Coverage of one ground-truth part (a leaf): ``n_covered_gt_voxels / n_gt_voxels``."""

    label: int
    coverage: float
    n_gt_voxels: int
    n_covered_gt_voxels: int


def _offsets(r: int) -> NDArray[np.int64]:
    rng = np.arange(-r, r + 1)
    return np.stack(np.meshgrid(rng, rng, rng, indexing="ij"), axis=-1).reshape(-1, 3)


def _contains(sorted_keys: NDArray[np.int64], queries: NDArray[np.int64]) -> NDArray[np.bool_]:
    return find_keys(sorted_keys, queries)[1]


def _covered(
    gt_keys: NDArray[np.int64], fused_keys: NDArray[np.int64], r: int
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(covered mask over gt_keys, matched mask over fused_keys)."""
    if r == 0:
        return _contains(fused_keys, gt_keys), _contains(gt_keys, fused_keys)
    gt_ijk, fu_ijk = unpack_keys(gt_keys), unpack_keys(fused_keys)
    covered = np.zeros(len(gt_keys), dtype=bool)
    matched = np.zeros(len(fused_keys), dtype=bool)
    for off in _offsets(r):
        covered |= _contains(fused_keys, pack_coords(gt_ijk + off))
        matched |= _contains(gt_keys, pack_coords(fu_ijk + off))
    return covered, matched


def _check(voxel_m: float, tolerance_voxels: int) -> tuple[float, int]:
    v = positive(voxel_m, "voxel_m")
    if int(tolerance_voxels) != tolerance_voxels or tolerance_voxels < 0:
        raise ValueError(
            f"tolerance_voxels must be a non-negative integer, got {tolerance_voxels!r}"
        )
    return v, int(tolerance_voxels)


def voxel_filter(
    points_m: ArrayLike, voxel_m: float, origin_m: ArrayLike = (0.0, 0.0, 0.0)
) -> NDArray[np.float64]:
    """The seed's voxel-grid filter (§2.4.1) of (N, 3) points [m]: the (V, 3) centroids of the
    occupied voxels of edge ``voxel_m`` [m] on the grid at ``origin_m`` [m], the same filter as
    the fusion's (:func:`algorithms.fusion.voxel.voxel_downsample`)."""
    p = as_points(points_m, "points_m")
    if len(p) == 0:
        return np.zeros((0, 3))
    return voxel_downsample(p, voxel_m, origin_m=origin_m).points_m


def coverage(
    fused_points_m: ArrayLike,
    gt_points_m: ArrayLike,
    *,
    voxel_m: float = 0.005,
    origin_m: ArrayLike = (0.0, 0.0, 0.0),
    tolerance_voxels: int = 0,
    filter_voxel_m: float | None = None,
    filter_origin_m: ArrayLike = (0.0, 0.0, 0.0),
) -> CoverageResult:
    """Eq. (5) coverage of ``fused`` (N, 3) against ground truth ``gt`` (M, 3), both [m] in
    one frame, on a common grid of edge ``voxel_m`` [m] anchored at ``origin_m`` [m].

    ``filter_voxel_m`` [m]: first pass both clouds through the seed's voxel-grid filter
    (:func:`voxel_filter`, grid at ``filter_origin_m`` [m]; give the fusion's voxel and grid
    origin); None counts the points as given (see the module docstring for both readings).
    """
    v, r = _check(voxel_m, tolerance_voxels)
    gt = as_points(gt_points_m, "gt_points_m")
    fused = as_points(fused_points_m, "fused_points_m")
    if len(gt) == 0:
        raise ValueError("gt_points_m is empty; coverage needs a non-empty ground truth")
    if filter_voxel_m is not None:
        gt = voxel_filter(gt, filter_voxel_m, filter_origin_m)
        fused = voxel_filter(fused, filter_voxel_m, filter_origin_m)
    return coverage_of_keys(
        occupied_keys(fused, v, origin_m),
        occupied_keys(gt, v, origin_m),
        voxel_m=v,
        tolerance_voxels=r,
    )


def coverage_of_keys(
    fused_keys: NDArray[np.int64],
    gt_keys: NDArray[np.int64],
    *,
    voxel_m: float,
    tolerance_voxels: int = 0,
) -> CoverageResult:
    """Eq. (5) of clouds already voxelised: sorted unique packed keys
    (:func:`algorithms.fusion.voxel.occupied_keys`) of the fused and the ground-truth voxels
    of edge ``voxel_m`` [m] on one grid (what :func:`coverage` computes after voxelising; an
    env that keeps its fused keys asks this directly)."""
    v, r = _check(voxel_m, tolerance_voxels)
    gt_keys = np.asarray(gt_keys, dtype=np.int64)
    fused_keys = np.asarray(fused_keys, dtype=np.int64)
    if len(gt_keys) == 0:
        raise ValueError("gt_keys is empty; coverage needs a non-empty ground truth")
    covered, matched = _covered(gt_keys, fused_keys, r)
    n_gt, n_fu = len(gt_keys), len(fused_keys)
    return CoverageResult(
        coverage=float(covered.sum()) / n_gt,
        plain_ratio=n_fu / n_gt,
        n_gt_voxels=n_gt,
        n_fused_voxels=n_fu,
        n_covered_gt_voxels=int(covered.sum()),
        n_fused_outside=int(n_fu - matched.sum()),
        voxel_m=v,
        tolerance_voxels=r,
    )


class CumulativeCoverage:
    """Eq. (5) coverage (tolerance 0, no filter) of the union of clouds added one at a time,
    without keeping them: the ground truth's occupied voxels are marked as each cloud is
    added, so after clouds c₁ … cₙ :attr:`coverage` equals :func:`coverage` of their
    concatenation against ``gt_points_m`` exactly (a test), and it never decreases.

    The NBV literature's *observed* surface coverage when the clouds are the views' points:
    what the views have seen, before fusion and the cloud filters decide what is delivered.
    ``gt_points_m`` (M, 3) and every cloud [m] in one frame; ``voxel_m`` [m], ``origin_m``
    [m] as in :func:`coverage`."""

    def __init__(
        self, gt_points_m: ArrayLike, voxel_m: float, origin_m: ArrayLike = (0.0, 0.0, 0.0)
    ) -> None:
        self._voxel_m = positive(voxel_m, "voxel_m")
        self._origin = origin_m
        self._gt_keys = occupied_keys(as_points(gt_points_m, "gt_points_m"), voxel_m, origin_m)
        if len(self._gt_keys) == 0:
            raise ValueError("gt_points_m is empty; coverage needs a non-empty ground truth")
        self._covered = np.zeros(len(self._gt_keys), dtype=bool)

    def add(self, points_m: ArrayLike) -> float:
        """Mark the ground-truth voxels that the (N, 3) ``points_m`` [m] occupy; returns
        :attr:`coverage`."""
        p = as_points(points_m, "points_m")
        if len(p):
            at, found = find_keys(self._gt_keys, occupied_keys(p, self._voxel_m, self._origin))
            self._covered[at[found]] = True
        return self.coverage

    @property
    def coverage(self) -> float:
        """Covered ground-truth voxels / ground-truth voxels, of everything added so far."""
        return float(np.count_nonzero(self._covered)) / len(self._gt_keys)


def per_label_coverage(
    fused_points_m: ArrayLike,
    gt_points_m: ArrayLike,
    gt_labels: ArrayLike,
    *,
    voxel_m: float = 0.005,
    origin_m: ArrayLike = (0.0, 0.0, 0.0),
    tolerance_voxels: int = 0,
) -> dict[int, LabelCoverage]:
    """Eq. (5) per ground-truth part: for each label L (e.g. a leaf id), the fraction of the
    voxels occupied by L's ground-truth points that the fused cloud occupies.

    A voxel holding points of several labels counts towards each of them. Returns
    ``{label: LabelCoverage}`` in ascending label order.
    """
    v, r = _check(voxel_m, tolerance_voxels)
    gt = as_points(gt_points_m, "gt_points_m")
    labels = np.asarray(gt_labels)
    if labels.shape != (len(gt),) or (labels.size and labels.dtype.kind not in "iu"):
        raise ValueError(
            f"gt_labels must be an integer array of shape ({len(gt)},), got "
            f"{labels.shape} {labels.dtype}"
        )
    if len(gt) == 0:
        raise ValueError("gt_points_m is empty; coverage needs a non-empty ground truth")
    fused_keys = occupied_keys(as_points(fused_points_m, "fused_points_m"), v, origin_m)
    gt_ijk = voxel_coords(gt, v, origin_m)
    pairs = np.unique(np.stack([labels.astype(np.int64), pack_coords(gt_ijk)], axis=1), axis=0)
    covered, _ = _covered(pairs[:, 1], fused_keys, r)
    out: dict[int, LabelCoverage] = {}
    uniq, start, count = np.unique(pairs[:, 0], return_index=True, return_counts=True)
    for lab, s, n in zip(uniq, start, count, strict=True):
        c = int(covered[s : s + n].sum())
        out[int(lab)] = LabelCoverage(int(lab), c / int(n), int(n), c)
    return out
