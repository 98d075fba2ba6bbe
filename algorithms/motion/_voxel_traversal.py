"""The project's one voxel traversal (Amanatides and Woo 1987), compiled with numba.

Every caller walks its rays with the same three functions, so there is one recurrence:

- :func:`ray_start`: per axis the voxel index ``floor(o / v)``, the step sign of the
  direction ``d``, the first boundary crossing ``t_max = (boundary − o) / d`` with the
  boundary ``(i + [d > 0]) · v``, and the increment ``t_delta = v / |d|`` (``d`` of any
  length: ``t`` is in units of ``|d|``);
- :func:`ray_pick`: the axis to cross next, the first minimum of ``t_max`` over the axes that
  may still step (``remaining > 0``; ties go to the lowest axis: an edge or a corner);
- :func:`ray_advance`: enter the next voxel on that axis (one ``t_max += t_delta``).

The callers differ only in when a ray stops:

- :func:`traverse_keys` (:meth:`algorithms.motion.occupancy.OccupancyMap.integrate`): a
  segment ``origin → end`` steps exactly ``|Δi|`` times on each axis (``remaining`` = the
  index difference), so it ends in the end voxel whatever the rounding;
- :func:`traverse_voxels` and the gain kernel of :mod:`algorithms.nbv._gain_kernels`: a ray
  along a unit direction enters voxels while their entry ``t`` is below its range
  (``remaining`` unbounded on every axis the ray moves along).

The arithmetic is IEEE-754 double without fast-math (numba's default) in the same order as the
vectorised numpy reference :meth:`OccupancyMap._traverse_numpy`, so both visit identical
voxels (``tests/test_motion_occupancy.py``). Imported on first use, so that importing
:mod:`algorithms.motion` does not load numba.

numba's on-disk cache does not notice edits of a module a cached kernel calls into: after
changing this module, delete the ``__pycache__/*.nbi``/``*.nbc`` files of
:mod:`algorithms.nbv._gain_kernels` too.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from algorithms.jit import cached_njit

_BITS = 21
_OFF = 1 << (_BITS - 1)
UNBOUNDED = np.int64(1) << np.int64(62)
"""``remaining`` of an axis along which a ray may step without limit (a range-limited ray)."""


@cached_njit
def pack_key(i: int, j: int, k: int) -> int:
    """One int64 per voxel index (21 bits an axis), as :meth:`OccupancyMap._pack`."""
    return ((i + _OFF) << (2 * _BITS)) | ((j + _OFF) << _BITS) | (k + _OFF)


@cached_njit
def ray_start(
    origin: NDArray[np.float64],
    direction: NDArray[np.float64],
    voxel_m: float,
    cur: NDArray[np.int64],
    step: NDArray[np.int64],
    t_max: NDArray[np.float64],
    t_delta: NDArray[np.float64],
) -> None:
    """Set up the walk of the ray ``origin`` (3,) [m] + t · ``direction`` (3,): fills
    ``cur`` (the origin's voxel), ``step`` (−1, 0, +1), ``t_max`` (t of the first boundary
    crossing per axis, inf where the ray does not move) and ``t_delta`` (t per voxel)."""
    v = voxel_m
    for a in range(3):
        o = origin[a]
        i = np.int64(np.floor(o / v))
        cur[a] = i
        d = direction[a]
        if d > 0.0:
            step[a] = 1
            t_max[a] = ((i + 1) * v - o) / d
            t_delta[a] = v / abs(d)
        elif d < 0.0:
            step[a] = -1
            t_max[a] = (i * v - o) / d
            t_delta[a] = v / abs(d)
        else:
            step[a] = 0
            t_max[a] = np.inf
            t_delta[a] = np.inf


@cached_njit
def ray_pick(t_max: NDArray[np.float64], remaining: NDArray[np.int64]) -> int:
    """The axis whose boundary the ray crosses next: the first minimum of ``t_max`` over the
    axes with ``remaining > 0``; −1 when none may step."""
    axis = -1
    best = np.inf
    for a in range(3):
        if remaining[a] > 0 and (axis < 0 or t_max[a] < best):
            axis = a
            best = t_max[a]
    return axis


@cached_njit
def ray_advance(
    axis: int,
    cur: NDArray[np.int64],
    step: NDArray[np.int64],
    t_max: NDArray[np.float64],
    t_delta: NDArray[np.float64],
    remaining: NDArray[np.int64],
) -> None:
    """Enter the next voxel across ``axis`` (from :func:`ray_pick`)."""
    cur[axis] += step[axis]
    t_max[axis] += t_delta[axis]
    remaining[axis] -= 1


@cached_njit
def unbounded_remaining(step: NDArray[np.int64], remaining: NDArray[np.int64]) -> None:
    """``remaining`` of a range-limited ray: unbounded on the axes it moves along, 0 else."""
    for a in range(3):
        remaining[a] = UNBOUNDED if step[a] != 0 else 0


@cached_njit
def traverse_keys(
    origin: NDArray[np.float64],
    ends: NDArray[np.float64],
    include_last: NDArray[np.bool_],
    voxel_m: float,
    dedupe_max_cells: int,
) -> NDArray[np.int64]:
    """Packed keys of the voxels each segment ``origin`` (3,) → ``ends[r]`` (N, 3) [m]
    crosses, ray after ray, the start voxel included and the end voxel only where
    ``include_last[r]`` (a ray whose start and end voxel coincide records that voxel only
    where ``include_last[r]``). Keys pack ``floor(x / voxel_m)`` per axis as
    :meth:`OccupancyMap._pack` does.

    ``dedupe_max_cells > 0``: when the voxel box spanned by the origin and the ends (which
    holds every ray, a segment lying in the box of its end points) has at most that many
    cells, each voxel is recorded once, at its first visit (a dense bitmap over the box);
    otherwise, and with 0, every visit is recorded (|di| + |dj| + |dk| + 1 per ray, less the
    end voxels left out).
    """
    v = voxel_m
    n = ends.shape[0]
    i0 = np.empty(3, np.int64)
    lo = np.empty(3, np.int64)
    hi = np.empty(3, np.int64)
    for a in range(3):
        i0[a] = np.int64(np.floor(origin[a] / v))
        lo[a] = i0[a]
        hi[a] = i0[a]
    i1 = np.empty((n, 3), np.int64)
    count = 0
    for r in range(n):
        tot = 0
        for a in range(3):
            e = np.int64(np.floor(ends[r, a] / v))
            i1[r, a] = e
            tot += abs(e - i0[a])
            lo[a] = min(lo[a], e)
            hi[a] = max(hi[a], e)
        count += tot + 1
    ny = hi[1] - lo[1] + 1
    nz = hi[2] - lo[2] + 1
    cells = (hi[0] - lo[0] + 1) * ny * nz
    dedupe = 0 < cells <= dedupe_max_cells
    seen = np.zeros(cells if dedupe else 1, np.bool_)
    if dedupe:
        count = min(count, cells)
    out = np.empty(count, np.int64)
    m = 0
    cur = np.empty(3, np.int64)
    step = np.empty(3, np.int64)
    remaining = np.empty(3, np.int64)
    t_max = np.empty(3, np.float64)
    t_delta = np.empty(3, np.float64)
    d = np.empty(3, np.float64)
    for r in range(n):
        for a in range(3):
            d[a] = ends[r, a] - origin[a]
        ray_start(origin, d, v, cur, step, t_max, t_delta)
        total = 0
        for a in range(3):
            # the index difference decides the steps (a ray within one voxel on an axis
            # never crosses it, whatever its direction says)
            remaining[a] = abs(i1[r, a] - i0[a])
            total += remaining[a]
        for k in range(-1, total):
            if k >= 0:
                ray_advance(ray_pick(t_max, remaining), cur, step, t_max, t_delta, remaining)
            if k + 1 == total and not include_last[r]:
                continue
            if dedupe:
                c = ((cur[0] - lo[0]) * ny + (cur[1] - lo[1])) * nz + (cur[2] - lo[2])
                if seen[c]:
                    continue
                seen[c] = True
            out[m] = pack_key(cur[0], cur[1], cur[2])
            m += 1
    return out[:m]


@cached_njit
def traverse_voxels(
    origins: NDArray[np.float64],
    directions: NDArray[np.float64],
    voxel_m: float,
    max_range_m: NDArray[np.float64],
    max_slots: int,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The voxels each ray from ``origins[r]`` (R, 3) [m] along ``directions[r]`` (R, 3)
    (unit) enters before ``max_range_m[r]`` (R,) [m], in order, the origin's own voxel
    excluded: their centres ``(R, max_slots, 3)`` [m] (zero beyond a ray's count) and the
    count per ray (R,). A voxel is entered at the t of its boundary and kept while
    t < max_range_m[r]."""
    n_rays = directions.shape[0]
    out = np.zeros((n_rays, max_slots, 3), dtype=np.float64)
    count = np.zeros(n_rays, dtype=np.int64)
    cur = np.empty(3, dtype=np.int64)
    step = np.empty(3, dtype=np.int64)
    remaining = np.empty(3, dtype=np.int64)
    t_max = np.empty(3, dtype=np.float64)
    t_delta = np.empty(3, dtype=np.float64)
    for r in range(n_rays):
        ray_start(origins[r], directions[r], voxel_m, cur, step, t_max, t_delta)
        unbounded_remaining(step, remaining)
        n = 0
        while n < max_slots:
            a = ray_pick(t_max, remaining)
            if a < 0 or t_max[a] >= max_range_m[r]:
                break
            ray_advance(a, cur, step, t_max, t_delta, remaining)
            for b in range(3):
                out[r, n, b] = (cur[b] + 0.5) * voxel_m
            n += 1
        count[r] = n
    return out, count
