"""Compiled sphere queries of :class:`algorithms.motion.occupancy.OccupancyMap` (numba): does
a sphere touch an occupied voxel cube? Over a dense grid of the occupied voxels, testing every
cube the sphere's bounding box reaches with the map's exact point-to-cube distance.

Imported on first use, so that importing :mod:`algorithms.motion` does not load numba.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from algorithms.jit import cached_njit


@cached_njit
def spheres_touch_cubes(
    centres: NDArray[np.float64],
    reach_m: NDArray[np.float64],
    occupied: NDArray[np.bool_],
    grid_lo: NDArray[np.int64],
    voxel_m: float,
    first_only: bool,
    inflation_m: float,
) -> NDArray[np.bool_]:
    """Per sphere (``centres`` (N, 3) [m], radii ``reach_m`` (N,) [m] grown by
    ``inflation_m``): True where an occupied cube lies within that radius (touching counts).
    ``occupied``: a dense grid of the occupied voxels from voxel index ``grid_lo`` (3,) on
    (every occupied voxel of the map inside it). The distance from a point c to the cube of
    voxel i is ‖max(|c − (i + ½) v| − ½ v, 0)‖ (per axis, as
    :meth:`OccupancyMap._cube_distance`). With ``first_only`` the walk stops at the first
    sphere that touches (the rest stay False). Raises ValueError for a non-finite centre or
    a negative or non-finite radius."""
    n = centres.shape[0]
    out = np.zeros(n, np.bool_)
    v = voxel_m
    h = 0.5 * v
    lo = np.empty(3, np.int64)
    hi = np.empty(3, np.int64)
    for s in range(n):
        if not (math.isfinite(reach_m[s]) and reach_m[s] >= 0.0):
            raise ValueError("radii_m must be finite and >= 0 [m]")
        for a in range(3):
            if not math.isfinite(centres[s, a]):
                raise ValueError("centers contain non-finite values; drop invalid depth first")
    for s in range(n):
        r = reach_m[s] + inflation_m
        empty = False
        for a in range(3):
            c = centres[s, a]
            # cubes [i v, (i + 1) v) within r of c along the axis, one voxel of slack
            lo[a] = max(np.int64(math.floor((c - r) / v)) - 1 - grid_lo[a], 0)
            hi[a] = min(np.int64(math.floor((c + r) / v)) + 1 - grid_lo[a], occupied.shape[a] - 1)
            if lo[a] > hi[a]:
                empty = True
        if empty:
            continue
        cx, cy, cz = centres[s, 0], centres[s, 1], centres[s, 2]
        hit = False
        for i in range(lo[0], hi[0] + 1):
            gx = max(abs(cx - (i + grid_lo[0] + 0.5) * v) - h, 0.0)
            if gx > r:
                continue
            for j in range(lo[1], hi[1] + 1):
                gy = max(abs(cy - (j + grid_lo[1] + 0.5) * v) - h, 0.0)
                if gy > r:
                    continue
                for k in range(lo[2], hi[2] + 1):
                    if not occupied[i, j, k]:
                        continue
                    gz = max(abs(cz - (k + grid_lo[2] + 0.5) * v) - h, 0.0)
                    if math.sqrt(gx * gx + gy * gy + gz * gz) <= r:
                        hit = True
                        break
                if hit:
                    break
            if hit:
                break
        out[s] = hit
        if hit and first_only:
            return out
    return out
