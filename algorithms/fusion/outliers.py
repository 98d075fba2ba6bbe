"""Statistical outlier removal of a point cloud (Rusu et al. 2008, PCL's
``StatisticalOutlierRemoval``; open3d's ``remove_statistical_outlier``).

For each point, the mean distance ``d̄_i`` to its ``k`` nearest other points; over the cloud,
the mean ``μ`` and standard deviation ``σ`` of those. A point with ``d̄_i > μ + n·σ`` lies
where the cloud is much sparser than a sampled surface (a lone mixed pixel, a few stray points
in mid-air) and is removed. On a fused cloud of one centroid per voxel the surface points all
have their neighbours one voxel apart, so the test separates them well; a surface's own edge is
a little sparser (half its neighbourhood is empty), which ``n = 2`` tolerates.

The relative threshold alone also cuts into a clean cloud: once the mixed pixels are gone
(free-space carving runs first), ``σ`` collapses and ``μ + n·σ`` falls below the mean distance
of thin real structures (stems, petioles, leaf edges one or two voxels wide), which are then
removed, more of them the cleaner the cloud gets, so that adding a view could take true
surface away. ``floor_m`` bounds the threshold from below: :func:`chain_mean_neighbour_distance`
of the fusion's voxel pitch, the mean distance of a point inside a straight chain of voxels one
voxel wide, the sparsest real structure a voxel fusion holds. A point that dense is never an
outlier: lone mixed pixels and stray clusters are sparser and still go, but a streak of mixed
pixels as dense as a chain now stays (0.11 % of the default tomato acquisition's fused cloud;
BENCHMARKS.md).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.fusion._arrays import as_points

__all__ = ["chain_mean_neighbour_distance", "mean_neighbour_distance", "statistical_inlier_mask"]


def mean_neighbour_distance(points_m: ArrayLike, k: int) -> NDArray[np.float64]:
    """(N,) mean distance [m] of each of the (N, 3) points to its ``k`` nearest other points
    (all ``N - 1`` of them where fewer exist; NaN for a lone point)."""
    from scipy.spatial import cKDTree

    p = as_points(points_m, "points_m")
    if int(k) != k or k < 1:
        raise ValueError(f"k must be a positive integer, got {k!r}")
    n = len(p)
    if n < 2:
        return np.full(n, np.nan)
    kk = min(int(k), n - 1)
    dist, _ = cKDTree(p).query(p, k=kk + 1)
    dist = np.asarray(dist).reshape(n, kk + 1)
    return dist[:, 1:].mean(axis=1)  # column 0: the point itself (distance 0)


def chain_mean_neighbour_distance(k: int, spacing_m: float) -> float:
    """Mean distance [m] from a point inside a straight chain of points ``spacing_m`` [m] apart
    (one voxel wide) to its ``k`` nearest others: they lie ``spacing_m · ⌈i/2⌉`` away,
    i = 1 … k (two at each multiple), so the mean is ``spacing_m · Σ⌈i/2⌉ / k``
    (5.5 · spacing for k = 20)."""
    if int(k) != k or k < 1:
        raise ValueError(f"k must be a positive integer, got {k!r}")
    if not (np.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError(f"spacing_m must be positive, got {spacing_m!r}")
    return float(spacing_m) * sum((i + 1) // 2 for i in range(1, int(k) + 1)) / int(k)


def statistical_inlier_mask(
    points_m: ArrayLike, k: int, std_ratio: float, floor_m: float = 0.0
) -> NDArray[np.bool_]:
    """(N,) True for the points whose :func:`mean_neighbour_distance` is at most
    ``max(μ + std_ratio·σ, floor_m)`` (``std_ratio`` > 0; ``floor_m`` [m] ≥ 0, see the module
    docstring; compared with a relative slack of 1e-9 so that a point exactly at the floor, as in
    a grid of exact multiples, is not lost to rounding); all True for fewer than ``k + 1``
    points (too few for statistics)."""
    if not (np.isfinite(std_ratio) and std_ratio > 0):
        raise ValueError(f"std_ratio must be positive, got {std_ratio!r}")
    if not (np.isfinite(floor_m) and floor_m >= 0):
        raise ValueError(f"floor_m must be finite and non-negative, got {floor_m!r}")
    d = mean_neighbour_distance(points_m, k)
    if len(d) < int(k) + 1:
        return np.ones(len(d), dtype=bool)
    threshold = max(float(d.mean() + float(std_ratio) * d.std()), float(floor_m) * (1 + 1e-9))
    return d <= threshold
