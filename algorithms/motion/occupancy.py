"""An OctoMap-like voxel occupancy map, built only from observed points (seed section 2.1.3).

The seed converts the scene point cloud into an OctoMap before planning with RRT. This map
keeps the same measurement model on a flat voxel hash (no octree):

- space is cut into cubes of edge ``voxel_m`` aligned with the frame's origin; voxel
  ``(i, j, k)`` spans ``[i v, (i+1) v) x [j v, (j+1) v) x [k v, (k+1) v)``;
- :meth:`OccupancyMap.integrate` takes one scan (points in the map frame, normally the arm's
  base frame, and the sensor origin): the voxel of every endpoint gets a *hit*; with
  ``carve_free=True`` every voxel a ray crosses before its endpoint gets a *miss*, found by
  an exact 3-D voxel traversal (Amanatides and Woo 1987), compiled with numba
  (:mod:`algorithms.motion._voxel_traversal`, the project's one traversal, which the
  information gain of :mod:`algorithms.nbv.info_gain` walks too; a vectorised numpy
  reference visits the same voxels). Within one scan a voxel is updated once, and a hit
  wins over a miss (as in OctoMap);
- each voxel holds a clamped log-odds occupancy: + log(p_hit / (1 - p_hit)) per hit,
  + log(p_miss / (1 - p_miss)) per miss, clamped to the logits of [p_min, p_max]; it is
  occupied when the log-odds exceeds logit(p_occupied). Defaults are OctoMap's (0.7, 0.4,
  0.1192, 0.971, 0.5). Voxels never observed are unknown, and queries treat them as free:
  only observed data makes obstacles.

Obstacles are the occupied voxel cubes, Minkowski-inflated by ``inflation_radius_m``.
Distance queries are exact for cubes: a k-d tree over occupied voxel centres gives the
nearest centre distance ``d``, which bounds the distance to the nearest cube between
``d - v√3/2`` and ``d - v/2``; only points inside that band are resolved by testing the
cubes near them exactly. Keys pack the three voxel indices into one int64 (21 bits each), so
the map spans ±2^20 voxels per axis (±21 km at 2 cm).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from algorithms.keys import sorted_unique

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

UNKNOWN = -1
FREE = 0
OCCUPIED = 1

_BITS = 21
_OFF = 1 << (_BITS - 1)
_MASK = (1 << _BITS) - 1
_RAY_CHUNK = 50_000
TRAVERSALS = ("compiled", "numpy")
"""The voxel traversals :class:`OccupancyMap` offers (identical results)."""
_SPHERE_GRID_MAX_CELLS = 1 << 26
"""Largest box of the occupied voxels (cells, one byte each) the compiled sphere test grids;
a larger one is tested through the k-d tree."""
_DEDUPE_MAX_CELLS = 1 << 22
"""Largest voxel box (cells) over which the compiled traversal records each voxel once (a
4 MB bitmap); larger scans record every visit and are made unique by sorting."""


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


def _points(x: ArrayLike, name: str) -> FloatArray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1 and a.shape == (3,):
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must be an (N, 3) array [m]; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contain non-finite values; drop invalid depth first")
    return a


class OccupancyMap:
    """Voxel occupancy from observed scans.

    ``voxel_m``: voxel edge [m] (> 0). ``inflation_radius_m``: obstacles grow by this
    distance [m] (>= 0) in every query. ``p_hit``, ``p_miss``: the sensor model's hit and
    miss probabilities; ``p_min``, ``p_max``: clamping; ``p_occupied``: the occupancy
    threshold (all probabilities in (0, 1); OctoMap's defaults). ``traversal``: how
    :meth:`integrate` finds the voxels a ray crosses, ``"compiled"`` (numba, one ray at a
    time) or ``"numpy"`` (the vectorised reference, some 10-20× slower); both visit exactly
    the same voxels, so the maps are identical.
    """

    def __init__(
        self,
        voxel_m: float,
        *,
        inflation_radius_m: float = 0.0,
        p_hit: float = 0.7,
        p_miss: float = 0.4,
        p_min: float = 0.1192,
        p_max: float = 0.971,
        p_occupied: float = 0.5,
        traversal: str = "compiled",
    ) -> None:
        if not (math.isfinite(voxel_m) and voxel_m > 0):
            raise ValueError(f"voxel_m = {voxel_m}; allowed: a finite value > 0 [m]")
        if not (math.isfinite(inflation_radius_m) and inflation_radius_m >= 0):
            raise ValueError(
                f"inflation_radius_m = {inflation_radius_m}; allowed: a finite value >= 0 [m]"
            )
        for name, p in (
            ("p_hit", p_hit),
            ("p_miss", p_miss),
            ("p_min", p_min),
            ("p_max", p_max),
            ("p_occupied", p_occupied),
        ):
            if not 0.0 < p < 1.0:
                raise ValueError(f"{name} = {p}; allowed: (0, 1)")
        if not (p_hit > 0.5 > p_miss and p_min < p_occupied < p_max):
            raise ValueError("need p_hit > 0.5 > p_miss and p_min < p_occupied < p_max")
        if traversal not in TRAVERSALS:
            raise ValueError(f"traversal = {traversal!r}; allowed: {', '.join(TRAVERSALS)}")
        self.traversal = traversal
        self.voxel_m = float(voxel_m)
        self.inflation_radius_m = float(inflation_radius_m)
        self._l_hit = _logit(p_hit)
        self._l_miss = _logit(p_miss)
        self._l_min = _logit(p_min)
        self._l_max = _logit(p_max)
        self._l_occ = _logit(p_occupied)
        self._keys: IntArray = np.empty(0, dtype=np.int64)
        self._logodds: FloatArray = np.empty(0, dtype=np.float64)
        self._tree: cKDTree | None = None
        self._occ_index: IntArray | None = None
        self._occ_grid: tuple[BoolArray, IntArray] | None = None
        self._n_occupied: int | None = None

    # ----------------------------------------------------------------- voxel indexing
    def voxel_index(self, points: ArrayLike) -> IntArray:
        """Integer voxel indices (N, 3) of points (N, 3) [m]: floor(x / voxel_m)."""
        p = _points(points, "points")
        idx = np.floor(p / self.voxel_m).astype(np.int64)
        if np.any(idx < -_OFF) or np.any(idx >= _OFF):
            raise ValueError(
                f"points lie beyond ±{_OFF} voxels ({_OFF * self.voxel_m:g} m) from the map origin"
            )
        return idx

    def voxel_center(self, index: ArrayLike) -> FloatArray:
        """Centres (N, 3) [m] of voxels with integer indices (N, 3)."""
        i = np.asarray(index, dtype=np.float64).reshape(-1, 3)
        return (i + 0.5) * self.voxel_m

    @staticmethod
    def _pack(idx: IntArray) -> IntArray:
        u = idx + _OFF
        return (u[:, 0] << (2 * _BITS)) | (u[:, 1] << _BITS) | u[:, 2]

    @staticmethod
    def _unpack(keys: IntArray) -> IntArray:
        return (
            np.stack([(keys >> (2 * _BITS)) & _MASK, (keys >> _BITS) & _MASK, keys & _MASK], axis=1)
            - _OFF
        )

    # ----------------------------------------------------------------- integration
    def _traverse(
        self,
        origin: FloatArray,
        ends: FloatArray,
        include_last: BoolArray,
        *,
        dedupe: bool = False,
    ) -> IntArray:
        """Keys of the voxels the segments origin -> ends[r] cross, start voxel included,
        ray after ray: the compiled traversal
        (:func:`algorithms.motion._voxel_traversal.traverse_keys`), which visits exactly the
        voxels of :meth:`_traverse_numpy` (the same arithmetic, one ray at a time). With
        ``dedupe`` a voxel is recorded once where the scan's voxel box is small enough (up
        to :data:`_DEDUPE_MAX_CELLS` cells); the keys are not sorted."""
        from algorithms.motion._voxel_traversal import traverse_keys

        return traverse_keys(
            np.ascontiguousarray(origin, dtype=np.float64),
            np.ascontiguousarray(ends, dtype=np.float64),
            np.ascontiguousarray(include_last, dtype=np.bool_),
            self.voxel_m,
            _DEDUPE_MAX_CELLS if dedupe else 0,
        )

    def _traverse_numpy(
        self, origin: FloatArray, ends: FloatArray, include_last: BoolArray
    ) -> IntArray:
        """The vectorised numpy reference of :meth:`_traverse` (the same voxels, grouped by
        step instead of by ray; one numpy pass per voxel step, so some 10x slower).

        The end voxel is included only where ``include_last``. Exact traversal: per ray, the
        axis whose next voxel boundary is nearest (smallest parametric t) is stepped, never
        more often than the index difference on that axis, so every ray ends exactly in its
        end voxel after |di| + |dj| + |dk| steps.
        """
        v = self.voxel_m
        i0 = np.floor(origin / v).astype(np.int64)
        i1 = np.floor(ends / v).astype(np.int64)
        d = ends - origin
        step = np.sign(i1 - i0)
        remaining = np.abs(i1 - i0)
        total = remaining.sum(axis=1)
        order = np.argsort(-total, kind="stable")
        step, remaining, total = step[order], remaining[order], total[order]
        d, keep_last = d[order], include_last[order]
        with np.errstate(divide="ignore", invalid="ignore"):
            boundary = (i0[None, :] + (step > 0)) * v
            t_max = np.where(step != 0, (boundary - origin[None, :]) / d, np.inf)
            t_delta = np.where(step != 0, v / np.abs(d), np.inf)
        neg_total = -total
        cur = np.broadcast_to(i0, d.shape).copy()
        out: list[IntArray] = []
        first = (total > 0) | keep_last
        out.append(self._pack(cur[first]))
        for k in range(int(total.max(initial=0))):
            n_act = int(np.searchsorted(neg_total, -k, side="left"))  # rays with total > k
            tm = np.where(remaining[:n_act] > 0, t_max[:n_act], np.inf)
            axis = np.argmin(tm, axis=1)
            rows = np.arange(n_act)
            cur[rows, axis] += step[rows, axis]
            t_max[rows, axis] += t_delta[rows, axis]
            remaining[rows, axis] -= 1
            last = total[:n_act] == k + 1
            rec = ~last | keep_last[:n_act]
            out.append(self._pack(cur[:n_act][rec]))
        return np.concatenate(out)

    def integrate(
        self,
        points_base: ArrayLike,
        sensor_origin: ArrayLike | None,
        *,
        carve_free: bool = True,
        max_range_m: float | None = None,
    ) -> None:
        """Add one scan: endpoints (N, 3) [m] seen from ``sensor_origin`` (3,) [m].

        Endpoint voxels get a hit. With ``carve_free`` the voxels each ray crosses before its
        endpoint get a miss (needs ``sensor_origin``; ``None`` allows only
        ``carve_free=False``). With ``max_range_m``, endpoints farther than that from the
        origin are not hits; their rays are carved up to ``max_range_m`` (as OctoMap does).
        """
        p = _points(points_base, "points_base")
        if max_range_m is not None and not (math.isfinite(max_range_m) and max_range_m > 0):
            raise ValueError(f"max_range_m = {max_range_m}; allowed: None or a value > 0 [m]")
        if sensor_origin is None:
            if carve_free or max_range_m is not None:
                raise ValueError(
                    "sensor_origin is None; free-space carving and max_range_m "
                    "need it (pass carve_free=False, max_range_m=None)"
                )
            o = None
        else:
            o = _points(sensor_origin, "sensor_origin")
            if o.shape[0] != 1:
                raise ValueError(f"sensor_origin must be one (3,) point; got {o.shape}")
            o = o[0]
        is_hit = np.ones(p.shape[0], dtype=bool)
        ends = p
        if o is not None and max_range_m is not None:
            rng = np.linalg.norm(p - o, axis=1)
            far = rng > max_range_m
            if np.any(far):
                ends = p.copy()
                ends[far] = o + (p[far] - o) * (max_range_m / rng[far])[:, None]
                is_hit = ~far
        hits = sorted_unique(self._pack(self.voxel_index(ends[is_hit])))
        if carve_free and o is not None and p.shape[0] > 0:
            self.voxel_index(o[None, :])  # range check of the origin
            free_parts = [
                self._traverse(
                    o, ends[s : s + _RAY_CHUNK], ~is_hit[s : s + _RAY_CHUNK], dedupe=True
                )
                if self.traversal == "compiled"
                else self._traverse_numpy(o, ends[s : s + _RAY_CHUNK], ~is_hit[s : s + _RAY_CHUNK])
                for s in range(0, p.shape[0], _RAY_CHUNK)
            ]
            free = sorted_unique(np.concatenate(free_parts))
            if hits.size:  # a hit wins over a miss within one scan
                pos = np.minimum(np.searchsorted(hits, free), hits.size - 1)
                free = free[hits[pos] != free]
        else:
            free = np.empty(0, dtype=np.int64)
        if hits.size == 0 and free.size == 0:
            return
        keys = sorted_unique(np.concatenate([self._keys, hits, free]))
        vals = np.zeros(keys.shape[0])
        vals[np.searchsorted(keys, self._keys)] = self._logodds
        vals[np.searchsorted(keys, hits)] += self._l_hit
        vals[np.searchsorted(keys, free)] += self._l_miss
        np.clip(vals, self._l_min, self._l_max, out=vals)
        self._keys, self._logodds = keys, vals
        self._tree = None
        self._occ_index = None
        self._occ_grid = None
        self._n_occupied = None

    # ----------------------------------------------------------------- state queries
    @property
    def n_known(self) -> int:
        """Number of observed (free or occupied) voxels."""
        return int(self._keys.shape[0])

    @property
    def n_occupied(self) -> int:
        """Number of occupied voxels (counted once per map state)."""
        if self._n_occupied is None:
            self._n_occupied = int(np.count_nonzero(self._logodds > self._l_occ))
        return self._n_occupied

    def occupied_voxels(self) -> IntArray:
        """Integer indices (K, 3) of the occupied voxels, sorted by key."""
        return self._unpack(self._keys[self._logodds > self._l_occ])

    def occupied_centers(self) -> FloatArray:
        """Centres (K, 3) [m] of the occupied voxels."""
        return self.voxel_center(self.occupied_voxels())

    def keys(self, points: ArrayLike) -> IntArray:
        """Packed int64 voxel keys (N,) of points (N, 3) [m], for :meth:`state_of_keys` (a
        fixed query grid packs its keys once)."""
        return self._pack(self.voxel_index(points))

    def state(self, points: ArrayLike) -> NDArray[np.int8]:
        """Per point (N, 3) [m]: OCCUPIED (1), FREE (0) or UNKNOWN (-1) for its voxel.

        No inflation: this is the raw map.
        """
        return self.state_of_keys(self.keys(points))

    def state_of_keys(self, keys: IntArray) -> NDArray[np.int8]:
        """:meth:`state` of the voxels with packed keys (N,) from :meth:`keys`."""
        keys = np.asarray(keys, dtype=np.int64)
        out = np.full(keys.shape[0], UNKNOWN, dtype=np.int8)
        if self._keys.size == 0:
            return out
        pos = np.minimum(np.searchsorted(self._keys, keys), self._keys.size - 1)
        found = self._keys[pos] == keys
        occ = self._logodds[pos] > self._l_occ
        out[found & occ] = OCCUPIED
        out[found & ~occ] = FREE
        return out

    def log_odds(self, points: ArrayLike) -> tuple[FloatArray, BoolArray]:
        """Per point (N, 3) [m]: the clamped log-odds of its voxel (0, the prior p = 0.5,
        where never observed) and whether the voxel was observed (for information gain)."""
        keys = self._pack(self.voxel_index(points))
        values = np.zeros(keys.shape[0])
        known = np.zeros(keys.shape[0], dtype=bool)
        if self._keys.size == 0:
            return values, known
        pos = np.minimum(np.searchsorted(self._keys, keys), self._keys.size - 1)
        known = self._keys[pos] == keys
        values[known] = self._logodds[pos[known]]
        return values, known

    def dense_window(
        self, lo_index: ArrayLike, shape: tuple[int, int, int]
    ) -> tuple[FloatArray, BoolArray]:
        """The voxels with indices ``lo_index`` (3,) … ``lo_index + shape - 1`` as dense
        arrays of ``shape``: the clamped log-odds (0 where never observed) and whether each
        was observed; :meth:`log_odds` of every voxel centre in the box, in one pass over
        the map (for kernels that look voxels up by index)."""
        lo = np.asarray(lo_index, dtype=np.int64).reshape(3)
        dims = np.asarray(shape, dtype=np.int64).reshape(3)
        if np.any(dims < 1):
            raise ValueError(f"shape = {shape}; allowed: three sizes >= 1 [voxels]")
        values = np.zeros(tuple(int(x) for x in dims))
        known = np.zeros(values.shape, dtype=bool)
        if self._keys.size:
            rel = self._unpack(self._keys) - lo
            inside = np.all((rel >= 0) & (rel < dims), axis=1)
            i, j, k = rel[inside].T
            values[i, j, k] = self._logodds[inside]
            known[i, j, k] = True
        return values, known

    def probability(self, points: ArrayLike) -> FloatArray:
        """Per point (N, 3) [m]: the occupancy probability of its voxel, 1 / (1 + e^-l)
        (0.5 where never observed)."""
        values, _ = self.log_odds(points)
        return 1.0 / (1.0 + np.exp(-values))

    @property
    def occupied_log_odds(self) -> float:
        """The log-odds above which a voxel is occupied: logit(p_occupied)."""
        return self._l_occ

    def _occupied_tree(self) -> tuple[cKDTree | None, IntArray]:
        if self._occ_index is None:
            self._occ_index = self.occupied_voxels()
            self._tree = (
                cKDTree(self.voxel_center(self._occ_index)) if self._occ_index.shape[0] else None
            )
        return self._tree, self._occ_index

    def _cube_distance(self, pts: FloatArray, cand: list[list[int]]) -> FloatArray:
        """Exact distance [m] from each point to the nearest of its candidate cubes."""
        _, occ = self._occupied_tree()
        lens = np.array([len(c) for c in cand], dtype=np.intp)
        out = np.full(pts.shape[0], np.inf)
        has = lens > 0
        if not np.any(has):
            return out
        flat = np.concatenate([np.asarray(c, dtype=np.intp) for c in cand if len(c)])
        rep = np.repeat(np.arange(pts.shape[0]), lens)
        centres = self.voxel_center(occ[flat])
        gap = np.maximum(np.abs(pts[rep] - centres) - 0.5 * self.voxel_m, 0.0)
        dist = np.sqrt(np.einsum("ij,ij->i", gap, gap))
        starts = np.concatenate([[0], np.cumsum(lens[has])[:-1]])
        out[has] = np.minimum.reduceat(dist, starts)
        return out

    def distance_to_occupied(self, points: ArrayLike) -> FloatArray:
        """Exact Euclidean distance [m] from each point (N, 3) to the nearest occupied cube.

        0 inside an occupied voxel; ``inf`` when nothing is occupied. Inflation is not
        subtracted.
        """
        p = _points(points, "points")
        tree, _ = self._occupied_tree()
        if tree is None or p.shape[0] == 0:
            return np.full(p.shape[0], np.inf)
        h = 0.5 * self.voxel_m
        d, _ = tree.query(p, k=1)
        upper = np.maximum(d - h, 0.0)
        cand = tree.query_ball_point(p, upper + h * math.sqrt(3.0) + 1e-12)
        return self._cube_distance(p, list(cand))

    def _occupied_grid(self) -> tuple[BoolArray, IntArray] | None:
        """A dense grid of the occupied voxels over their box and the box's first voxel
        index (built once per map state); None when the box exceeds
        :data:`_SPHERE_GRID_MAX_CELLS` or nothing is occupied."""
        if self._occ_grid is None:
            if self.n_occupied == 0:
                return None
            _, occ = self._occupied_tree()
            lo = occ.min(axis=0)
            shape = occ.max(axis=0) - lo + 1
            if int(np.prod(shape)) > _SPHERE_GRID_MAX_CELLS:
                return None
            grid = np.zeros(tuple(int(x) for x in shape), dtype=bool)
            grid[tuple((occ - lo).T)] = True
            self._occ_grid = (grid, lo)
        return self._occ_grid

    def _sphere_test(self, centers: ArrayLike, radii_m: ArrayLike, first_only: bool) -> BoolArray:
        """Per sphere: does it touch an occupied cube inflated by ``inflation_radius_m``? By
        the compiled test over a dense grid of the occupied voxels
        (:func:`algorithms.motion._sphere_kernels.spheres_touch_cubes`, every cube in reach
        by the exact cube distance); by the k-d tree where that grid would be too large. With
        ``first_only`` the result is complete only up to the first sphere that touches."""
        c = np.asarray(centers, dtype=np.float64)
        if c.ndim != 2 or c.shape[1] != 3:
            c = _points(c, "centers")
        r = np.asarray(radii_m, dtype=np.float64)
        if r.shape != (c.shape[0],):
            r = np.broadcast_to(r, (c.shape[0],))
        dense = self._occupied_grid() if self.n_occupied and c.shape[0] else None
        if dense is not None:  # the kernel checks the values
            from algorithms.motion._sphere_kernels import spheres_touch_cubes

            grid, lo = dense
            return spheres_touch_cubes(
                np.ascontiguousarray(c),
                np.ascontiguousarray(r),
                grid,
                lo,
                self.voxel_m,
                first_only,
                self.inflation_radius_m,
            )
        c = _points(c, "centers")
        if not np.all(np.isfinite(r)) or np.any(r < 0):
            raise ValueError("radii_m must be finite and >= 0 [m]")
        if self.n_occupied == 0 or c.shape[0] == 0:
            return np.zeros(c.shape[0], dtype=bool)
        reach = r + self.inflation_radius_m
        return self._sphere_test_tree(c, reach, first_only)

    def _sphere_test_tree(self, c: FloatArray, reach: FloatArray, first_only: bool) -> BoolArray:
        """:meth:`_sphere_test` through the k-d tree over the occupied voxel centres: a
        sphere whose nearest centre is within ``reach`` + v/2 certainly touches; one farther
        than ``reach`` + v√3/2 certainly does not; the spheres between are resolved by
        testing the cubes near them exactly."""
        tree, _ = self._occupied_tree()
        if tree is None or c.shape[0] == 0:
            return np.zeros(c.shape[0], dtype=bool)
        h = 0.5 * self.voxel_m
        band = h * math.sqrt(3.0)
        d, _ = tree.query(c, k=1, distance_upper_bound=float(reach.max()) + band + 1e-9)
        hit = np.maximum(d - h, 0.0) <= reach
        if first_only and np.any(hit):
            return hit
        amb = ~hit & (d - band <= reach)
        if np.any(amb):
            cand = tree.query_ball_point(c[amb], reach[amb] + band + 1e-12)
            hit[amb] = self._cube_distance(c[amb], list(cand)) <= reach[amb]
        return hit

    def spheres_in_collision(self, centers: ArrayLike, radii_m: ArrayLike) -> BoolArray:
        """Per sphere: does it touch an occupied cube inflated by ``inflation_radius_m``?

        ``centers`` (N, 3) [m], ``radii_m`` (N,) or a scalar [m] (>= 0). Exact for cubes
        (touching counts as a collision); unknown space is free.
        """
        return self._sphere_test(centers, radii_m, first_only=False)

    def any_collision(self, centers: ArrayLike, radii_m: ArrayLike) -> bool:
        """True when any sphere touches the inflated obstacles (for ``is_valid(q)``).

        Stops before the exact cube tests when a sphere certainly collides.
        """
        return bool(np.any(self._sphere_test(centers, radii_m, first_only=True)))

    def capsules_in_collision(
        self, p0: ArrayLike, p1: ArrayLike, radii_m: ArrayLike, *, spacing_m: float | None = None
    ) -> BoolArray:
        """Per capsule (segment p0[i] - p1[i] (N, 3) [m], radius radii_m[i] [m]): collision?

        Each capsule is covered by spheres on its axis spaced at most s apart (``spacing_m``,
        default ``voxel_m / 2``), each of radius r + s / 2, so the test never misses a
        collision and over-reports by at most s / 2 (``voxel_m / 4`` by default).
        """
        a = _points(p0, "p0")
        b = _points(p1, "p1")
        if a.shape != b.shape:
            raise ValueError(f"p0 and p1 must have the same shape; got {a.shape}, {b.shape}")
        r = np.broadcast_to(np.asarray(radii_m, dtype=np.float64), (a.shape[0],))
        if not np.all(np.isfinite(r)) or np.any(r < 0):
            raise ValueError("radii_m must be finite and >= 0 [m]")
        s = 0.5 * self.voxel_m if spacing_m is None else float(spacing_m)
        if not (math.isfinite(s) and s > 0):
            raise ValueError(f"spacing_m = {spacing_m}; allowed: None or a value > 0 [m]")
        length = np.linalg.norm(b - a, axis=1)
        parts = np.maximum(1, np.ceil(length / s)).astype(np.intp)
        owner = np.repeat(np.arange(a.shape[0]), parts + 1)
        starts = np.concatenate([[0], np.cumsum(parts + 1)[:-1]])
        t = (np.arange(owner.shape[0]) - starts[owner]) / parts[owner]
        pts = a[owner] + t[:, None] * (b - a)[owner]
        step = length[owner] / parts[owner]
        hit = self.spheres_in_collision(pts, r[owner] + 0.5 * step)
        out = np.zeros(a.shape[0], dtype=bool)
        np.logical_or.at(out, owner, hit)
        return out

    def is_occupied(self, points: ArrayLike) -> BoolArray:
        """Per point (N, 3) [m]: inside an occupied voxel inflated by ``inflation_radius_m``.

        Without inflation this is ``state(points) == OCCUPIED``.
        """
        if self.inflation_radius_m == 0.0:
            return self.state(points) == OCCUPIED
        return self.spheres_in_collision(points, 0.0)
