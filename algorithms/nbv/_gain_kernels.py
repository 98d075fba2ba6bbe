"""Compiled kernels of :mod:`algorithms.nbv.info_gain` (numba): the per-ray terms of all
seven gain families in one walk of each ray, and the near-surface distance field the
proximity count and the area factor read.

The rays are walked by the project's one voxel traversal
(:mod:`algorithms.motion._voxel_traversal`); the map is read from a dense window of it
(:meth:`algorithms.motion.OccupancyMap.dense_window`) that holds every voxel a ray enters.
numba's on-disk cache does not notice edits of the traversal module: delete this module's
``__pycache__`` cache files after changing it.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from algorithms.jit import cached_njit
from algorithms.motion._voxel_traversal import (
    ray_advance,
    ray_pick,
    ray_start,
    unbounded_remaining,
)

N_TERMS = 8
"""Columns of :func:`ray_gain_terms`."""
(
    T_OCCLUSION,
    T_UNKNOWN,
    T_REAR_VOXELS,
    T_REAR_ENTROPY,
    T_PROXIMITY,
    T_ENTROPY,
    T_COUNTED,
    T_AREA_CLASS,
) = range(N_TERMS)
AREA_NONE, AREA_OCCUPIED, AREA_OCCPLANE = 0.0, 1.0, 2.0
"""Area-factor classes of a ray (its first event)."""
_P_CLIP = 1e-12


@cached_njit
def near_surface_distance(
    occupied_rel: NDArray[np.int64],
    shape: NDArray[np.int64],
    voxel_m: float,
    max_m: float,
) -> NDArray[np.float64]:
    """Per voxel of a window of ``shape`` (3,): the exact Euclidean distance [m] from its
    centre to the nearest occupied cube, where that distance is below ``max_m``; inf
    elsewhere. ``occupied_rel`` (K, 3): the occupied voxels' indices relative to the window.

    The distance from the centre of voxel i to the cube of voxel j is
    v · ‖max(|i − j| − ½, 0)‖ (per axis), so every offset i − j with that distance below
    ``max_m`` is applied to every occupied voxel (a dilation; the occupied voxels outside
    the window count too)."""
    nx, ny, nz = shape[0], shape[1], shape[2]
    out = np.full((nx, ny, nz), np.inf)
    reach = math.floor(max_m / voxel_m + 0.5) + 1
    for di in range(-reach, reach + 1):
        gi = max(abs(di) - 0.5, 0.0) * voxel_m
        for dj in range(-reach, reach + 1):
            gj = max(abs(dj) - 0.5, 0.0) * voxel_m
            for dk in range(-reach, reach + 1):
                gk = max(abs(dk) - 0.5, 0.0) * voxel_m
                d = math.sqrt(gi * gi + gj * gj + gk * gk)
                if d >= max_m:
                    continue
                for n in range(occupied_rel.shape[0]):
                    i = occupied_rel[n, 0] + di
                    j = occupied_rel[n, 1] + dj
                    k = occupied_rel[n, 2] + dk
                    if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz and d < out[i, j, k]:
                        out[i, j, k] = d
    return out


@cached_njit
def ray_gain_terms(
    origins: NDArray[np.float64],
    directions: NDArray[np.float64],
    reach_m: NDArray[np.float64],
    voxel_m: float,
    window_lo: NDArray[np.int64],
    log_odds: NDArray[np.float64],
    known: NDArray[np.bool_],
    distance: NDArray[np.float64],
    roi_min_m: NDArray[np.float64],
    roi_max_m: NDArray[np.float64],
    occupied_log_odds: float,
    proximity_m: float,
) -> NDArray[np.float64]:
    """Per ray (R,) from ``origins`` (R, 3) [m] along unit ``directions`` (R, 3) up to
    ``reach_m`` (R,) [m]: the terms of every gain family (columns ``T_*``), from one walk.

    The ray enters voxels (the origin's own excluded) while their entry t < reach, up to and
    including its first occupied voxel (log-odds > ``occupied_log_odds``). Per voxel: p =
    1 / (1 + e^-l), entropy h(p) (p clipped to [1e-12, 1 − 1e-12]) [nat], visibility P_v =
    the product of (1 − p) over the voxels before it on the ray. The voxels inside the region
    of interest (``roi_min_m`` … ``roi_max_m``, centres) count; all occlude. Columns:
    Σ P_v h; unknown voxels; unknown voxels if the ray ends at an occupied voxel (else 0);
    their Σ P_v h; Σ (d_max − d) over unknown voxels with d < d_max = ``proximity_m`` (d from
    ``distance``); Σ h; counted voxels; the area-factor class of the ray's first event
    (AREA_OCCPLANE: an unknown voxel with d < d_max; AREA_OCCUPIED: an occupied voxel whose
    predecessor is known free, or that has no known voxel before it; else AREA_NONE).

    ``log_odds``, ``known``, ``distance``: dense windows of the map from voxel
    ``window_lo`` (3,) on; a ray that leaves the window raises ValueError."""
    n_rays = directions.shape[0]
    out = np.zeros((n_rays, N_TERMS))
    cur = np.empty(3, np.int64)
    step = np.empty(3, np.int64)
    remaining = np.empty(3, np.int64)
    t_max = np.empty(3, np.float64)
    t_delta = np.empty(3, np.float64)
    nx, ny, nz = log_odds.shape
    v = voxel_m
    for r in range(n_rays):
        ray_start(origins[r], directions[r], v, cur, step, t_max, t_delta)
        unbounded_remaining(step, remaining)
        vis = 1.0
        oa = unknown = rear_h = prox = ent = counted = 0.0
        area = AREA_NONE
        decided = False
        any_known = False
        prev_known = False
        first_slot = True
        ends_occupied = False
        while True:
            a = ray_pick(t_max, remaining)
            if a < 0 or t_max[a] >= reach_m[r]:
                break
            ray_advance(a, cur, step, t_max, t_delta, remaining)
            i = cur[0] - window_lo[0]
            j = cur[1] - window_lo[1]
            k = cur[2] - window_lo[2]
            if not (0 <= i < nx and 0 <= j < ny and 0 <= k < nz):
                raise ValueError("a ray left the map window; the window must hold every ray")
            lo = log_odds[i, j, k]
            kn = known[i, j, k]
            occ = kn and lo > occupied_log_odds
            in_roi = True
            for b in range(3):
                c = (cur[b] + 0.5) * v
                if not (roi_min_m[b] <= c <= roi_max_m[b]):
                    in_roi = False
            p = 1.0 / (1.0 + math.exp(-lo))
            if in_roi:
                pc = min(max(p, _P_CLIP), 1.0 - _P_CLIP)
                h = -(pc * math.log(pc) + (1.0 - pc) * math.log(1.0 - pc))
                oa += vis * h
                ent += h
                counted += 1.0
                near = False
                if not kn:
                    unknown += 1.0
                    rear_h += vis * h
                    d = distance[i, j, k]
                    if d < proximity_m:
                        prox += proximity_m - d
                        near = True
                if not decided and near:
                    area = AREA_OCCPLANE
                    decided = True
                elif not decided and occ:
                    if first_slot or prev_known or not any_known:
                        area = AREA_OCCUPIED
                    decided = True
            if occ:
                ends_occupied = True
                break
            vis *= 1.0 - p
            any_known = any_known or kn
            prev_known = kn
            first_slot = False
        out[r, T_OCCLUSION] = oa
        out[r, T_UNKNOWN] = unknown
        if ends_occupied:
            out[r, T_REAR_VOXELS] = unknown
            out[r, T_REAR_ENTROPY] = rear_h
        out[r, T_PROXIMITY] = prox
        out[r, T_ENTROPY] = ent
        out[r, T_COUNTED] = counted
        out[r, T_AREA_CLASS] = area
    return out
