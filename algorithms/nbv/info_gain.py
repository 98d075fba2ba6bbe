"""Volumetric information gain of a candidate view over a log-odds occupancy map.

The gain families compared by Delmerico et al. 2018 ("A comparison of volumetric information
gain metrics for active 3D object reconstruction", after Isler et al. 2016 and
Vasquez-Gomez et al. 2014). A view casts a grid of rays through the camera's field of view;
each ray visits every voxel it enters, in order (:func:`cast_rays`, an exact traversal), and
stops at the first occupied voxel (included) or at ``max_range_m``. Per voxel x: occupancy
probability p(x) (0.5 where never observed), entropy h(x) = -p ln p - (1-p) ln(1-p) [nat],
visibility P_v(x) = prod over the voxels before x on the ray of (1 - p). Only voxels inside
the region of interest (an axis-aligned box, normally the sensed plant's box with a margin)
count; all of them occlude.

- ``occlusion_aware``: sum of P_v h;
- ``unobserved_voxel``: the number of unknown voxels traversed;
- ``rear_side_voxel``: unknown voxels on rays that end at an occupied voxel (space behind a
  surface seen so far from its front);
- ``rear_side_entropy``: the same voxels, each weighted by P_v h;
- ``proximity_count``: unknown voxels near the observed surface, each weighted by
  d_max - d (d: distance to the nearest occupied voxel, counted where d < d_max);
- ``average_entropy``: sum of h over the voxels traversed divided by their number;
- ``area_factor``: each ray is classed by its first event: an unknown voxel within d_max of
  the surface (*occplane*), an occupied voxel seen from free space (*occupied*), or neither;
  with fractions f_occ and f_op of the rays, gain = F(f_occ; 0.2) + F(f_op; 0.8), where
  F(x; a) is Vasquez-Gomez's cubic rising from 0 to 1 at the desired fraction a and falling
  to 0 at 1 (F(x) = -2x³/a³ + 3x²/a² for x <= a; the mirrored cubic through (a, 1), (1, 0)
  with zero slope at a beyond).

On :class:`algorithms.motion.OccupancyMap` (its public queries); the traversal is compiled
(numba), the gains numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from algorithms.motion.occupancy import OccupancyMap

GainFamily = Literal[
    "occlusion_aware",
    "unobserved_voxel",
    "rear_side_voxel",
    "rear_side_entropy",
    "proximity_count",
    "average_entropy",
    "area_factor",
]
GAIN_FAMILIES: tuple[str, ...] = get_args(GainFamily)
AREA_FACTOR_OCCUPIED = 0.2
AREA_FACTOR_OCCPLANE = 0.8
"""Vasquez-Gomez's desired fractions of occupied and occplane rays."""


@dataclass(frozen=True)
class RayGrid:
    """The camera's rays: ``nx`` × ``ny`` directions over a ``hfov_deg`` × ``vfov_deg`` field
    of view (OpenCV camera frame), cast up to ``max_range_m`` [m]. Defaults: the colour
    camera's 90° × 59°."""

    nx: int = 24
    ny: int = 16
    hfov_deg: float = 90.0
    vfov_deg: float = 59.0
    max_range_m: float = 0.9

    def directions_cam(self) -> NDArray[np.float64]:
        """(nx·ny, 3) unit directions in the camera frame (z forward); one ray is the axis."""

        def axis(n: int, fov: float) -> NDArray[np.float64]:
            if n == 1:
                return np.zeros(1)
            half = np.tan(np.radians(fov) / 2)
            return np.linspace(-half, half, n)

        u, v = np.meshgrid(axis(self.nx, self.hfov_deg), axis(self.ny, self.vfov_deg))
        d = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], axis=1)
        return d / np.linalg.norm(d, axis=1, keepdims=True)


@dataclass(frozen=True)
class RayTraversal:
    """The voxels of R rays, S slots each, in ray order: ``valid`` (R, S) where a slot holds
    a voxel the ray reaches (before or at its first occupied voxel; a prefix of each row),
    ``p`` occupancy probability, ``known`` observed, ``occupied``, ``in_roi``, ``centres``
    (R, S, 3) [m]. The rays of several views are stacked view after view."""

    valid: NDArray[np.bool_]
    p: NDArray[np.float64]
    known: NDArray[np.bool_]
    occupied: NDArray[np.bool_]
    in_roi: NDArray[np.bool_]
    centres: NDArray[np.float64]

    @property
    def counted(self) -> NDArray[np.bool_]:
        return self.valid & self.in_roi

    @property
    def visibility(self) -> NDArray[np.float64]:
        """P_v (R, S): product of (1 - p) over the valid voxels before each slot."""
        q = np.where(self.valid, 1.0 - self.p, 1.0)
        cum = np.cumprod(q, axis=1)
        return np.concatenate([np.ones((q.shape[0], 1)), cum[:, :-1]], axis=1)

    @property
    def entropy(self) -> NDArray[np.float64]:
        p = np.clip(self.p, 1e-12, 1 - 1e-12)
        return -(p * np.log(p) + (1 - p) * np.log(1 - p))

    @property
    def ends_occupied(self) -> NDArray[np.bool_]:
        """(R,) True where the ray stops at an occupied voxel."""
        return np.asarray((self.valid & self.occupied).any(axis=1), dtype=bool)


def max_voxels_per_ray(voxel_m: float, max_range_m: float) -> int:
    """An upper bound on the voxels a ray of ``max_range_m`` enters [count]: it crosses at
    most ``max_range_m·|d_a| / voxel_m + 1`` boundaries on each axis a, and
    sum |d_a| <= sqrt(3) for a unit direction."""
    return math.ceil(math.sqrt(3.0) * max_range_m / voxel_m) + 3


def cast_rays(
    occupancy: OccupancyMap,
    origin_m: NDArray,
    directions: NDArray,
    max_range_m: float | NDArray,
    roi_min_m: NDArray,
    roi_max_m: NDArray,
) -> RayTraversal:
    """Walk each ray from ``origin_m`` ((3,), or (R, 3): one per ray) along ``directions``
    (R, 3) (unit, base frame) through the map up to ``max_range_m`` (a scalar, or (R,)) [m];
    ``roi_min_m``/``roi_max_m`` (3,) bound the region whose voxels count.

    The voxels are found by an exact traversal
    (:func:`algorithms.motion._voxel_traversal.traverse_voxels`, the project's one
    traversal, compiled): every voxel a ray
    enters before ``max_range_m``, the camera's own voxel excluded, then looked up in the map
    (:meth:`OccupancyMap.log_odds`) in one call for all rays."""
    from algorithms.motion._voxel_traversal import traverse_voxels

    d = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
    o = np.asarray(origin_m, dtype=np.float64)
    o = np.ascontiguousarray(np.broadcast_to(o.reshape(-1, 3), d.shape))
    reach = np.ascontiguousarray(np.broadcast_to(np.asarray(max_range_m, np.float64), len(d)))
    slots = max_voxels_per_ray(occupancy.voxel_m, float(reach.max(initial=0.0)))
    centres, count = traverse_voxels(o, d, occupancy.voxel_m, reach, slots)
    width = max(int(count.max(initial=0)), 1)
    centres = centres[:, :width]
    entered = np.arange(width)[None, :] < count[:, None]
    lo = np.zeros(entered.shape)
    known = np.zeros(entered.shape, dtype=bool)
    if entered.any():
        lo[entered], known[entered] = occupancy.log_odds(centres[entered])
    occupied = known & (lo > occupancy.occupied_log_odds) & entered
    before_hit: NDArray[np.bool_] = (np.cumsum(occupied, axis=1) - occupied) == 0
    valid = entered & before_hit
    in_roi = np.all((centres >= roi_min_m) & (centres <= roi_max_m), axis=2)
    return RayTraversal(valid, 1.0 / (1.0 + np.exp(-lo)), known, occupied, in_roi, centres)


def box_exit_m(
    origins: NDArray, directions: NDArray, box_min: NDArray, box_max: NDArray
) -> NDArray[np.float64]:
    """Per ray (R, 3 origins and unit directions): the distance [m] at which it leaves the
    axis-aligned box ``box_min``–``box_max`` (3,) for good (slab method), 0 where it misses
    the box or the box lies behind it."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (box_min - origins) / directions
        t2 = (box_max - origins) / directions
    inside = (origins >= box_min) & (origins <= box_max)
    lo = np.where(directions == 0, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    hi = np.where(directions == 0, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    t_in, t_out = lo.max(axis=1), hi.min(axis=1)
    return np.where((t_out >= t_in) & (t_out > 0), t_out, 0.0)


def _voxel_keys(centres: NDArray, voxel_m: float) -> NDArray[np.int64]:
    """One int64 per voxel centre (N, 3) [m]: its indices packed 21 bits each (for unique)."""
    idx = np.floor(centres / voxel_m).astype(np.int64) + (1 << 20)
    return np.asarray((idx[:, 0] << 42) | (idx[:, 1] << 21) | idx[:, 2], dtype=np.int64)


def _area_factor_curve(x: float, a: float) -> float:
    if x <= a:
        return -2 * x**3 / a**3 + 3 * x**2 / a**2
    m3 = (a - 1) ** 3
    return (-2 * x**3 + (3 * a + 3) * x**2 - 6 * a * x + 3 * a - 1) / m3


def information_gains(
    family: str,
    rays: RayTraversal,
    occupancy: OccupancyMap,
    proximity_m: float,
    n_views: int = 1,
) -> NDArray[np.float64]:
    """The gain of ``family`` (module docstring) of each of ``n_views`` views whose rays are
    stacked in ``rays`` (the same number per view, view after view); ``proximity_m`` is d_max
    of the proximity count and the area factor [m]."""
    if family not in GAIN_FAMILIES:
        raise ValueError(f"information gain family {family!r}: allowed {GAIN_FAMILIES}")
    n_rays = rays.p.shape[0]
    if n_views < 1 or n_rays % n_views:
        raise ValueError(f"{n_rays} rays cannot be split evenly into n_views = {n_views}")

    def per_view(x: NDArray) -> NDArray[np.float64]:
        return np.asarray(x.reshape(n_views, -1).sum(axis=1), dtype=np.float64)

    c = rays.counted
    unknown = c & ~rays.known
    if family == "occlusion_aware":
        return per_view(np.where(c, rays.visibility * rays.entropy, 0.0))
    if family == "unobserved_voxel":
        return per_view(unknown)
    if family in ("rear_side_voxel", "rear_side_entropy"):
        rear = unknown & rays.ends_occupied[:, None]
        if family == "rear_side_voxel":
            return per_view(rear)
        return per_view(np.where(rear, rays.visibility * rays.entropy, 0.0))
    if family == "average_entropy":
        n = per_view(c)
        total = per_view(np.where(c, rays.entropy, 0.0))
        return np.divide(total, n, out=np.zeros(n_views), where=n > 0)
    dist = np.full(rays.p.shape, np.inf)
    if np.any(unknown):  # each voxel once: the rays of neighbouring views share many
        centres = rays.centres[unknown]
        _, first_of, inverse = np.unique(
            _voxel_keys(centres, occupancy.voxel_m), return_index=True, return_inverse=True
        )
        dist[unknown] = occupancy.distance_to_occupied(centres[first_of])[inverse]
    near = unknown & (dist < proximity_m)
    if family == "proximity_count":
        return per_view(np.where(near, proximity_m - dist, 0.0))
    # area_factor: each ray's first event
    occ_event = c & rays.occupied
    event = near | occ_event
    first = np.argmax(event, axis=1)
    has = event.any(axis=1)
    rows = np.arange(n_rays)
    is_op = has & near[rows, first]
    # an occupied first event counts when the voxel before it is known free, or when nothing
    # known lies before it on the ray (the valid slots are a prefix, so "before" is 0 … first-1)
    j = np.maximum(first - 1, 0)
    known_before = np.cumsum(rays.known & rays.valid, axis=1)[rows, j] > 0
    prev_free = rays.known[rows, j] & ~rays.occupied[rows, j]
    prev_ok = (first == 0) | prev_free | ~known_before
    is_occ = has & ~is_op & prev_ok
    rays_per_view = n_rays // n_views
    return _area_factor_gains(per_view(is_occ) / rays_per_view, per_view(is_op) / rays_per_view)


def _area_factor_gains(f_occ: NDArray, f_op: NDArray) -> NDArray[np.float64]:
    """Vasquez-Gomez's area factor F(f_occ; 0.2) + F(f_op; 0.8) per view (fractions (V,))."""
    return np.array(
        [
            _area_factor_curve(float(a), AREA_FACTOR_OCCUPIED)
            + _area_factor_curve(float(b), AREA_FACTOR_OCCPLANE)
            for a, b in zip(f_occ, f_op, strict=True)
        ]
    )


def information_gain(
    family: str, rays: RayTraversal, occupancy: OccupancyMap, proximity_m: float
) -> float:
    """The gain of ``family`` over the traversal ``rays`` of one view
    (:func:`information_gains`)."""
    return float(information_gains(family, rays, occupancy, proximity_m)[0])


VIEWS_PER_CAST = 16
"""Views whose rays the numpy reference (:func:`cast_rays`) traverses in one call (bounds its
arrays to some 10 MB at the default ray grid)."""
MAX_WINDOW_CELLS = 1 << 23
"""Largest dense map window (cells, some 17 bytes each) the compiled gain kernel reads; a
larger one (a fine voxel over a wide scene) falls back to the numpy reference."""
GAIN_METHODS = ("compiled", "numpy")
"""How :func:`view_gain_table` evaluates: one compiled walk per ray that yields every
family's terms (:func:`algorithms.nbv._gain_kernels.ray_gain_terms`), or the numpy
reference (:func:`cast_rays` + :func:`information_gains`, one family at a time)."""


def _ray_fan(
    poses: NDArray[np.float64], grid: RayGrid
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Origins and unit directions (V·R, 3) of the rays of cameras ``poses`` (V, 4, 4),
    view after view."""
    cam_dirs = grid.directions_cam()
    dirs = np.einsum("vij,rj->vri", poses[:, :3, :3], cam_dirs).reshape(-1, 3)
    origins = np.repeat(poses[:, :3, 3], len(cam_dirs), axis=0)
    return np.ascontiguousarray(origins), np.ascontiguousarray(dirs)


def _cut_box(
    occupancy: OccupancyMap, lo: NDArray[np.float64], hi: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The box beyond which a ray meets nothing that counts, occludes or ends it: the region
    of interest and every occupied voxel, grown by one voxel [m]."""
    occ = occupancy.occupied_centers()
    half = 0.5 * occupancy.voxel_m
    box_lo = np.minimum(lo, occ.min(axis=0) - half) if len(occ) else lo
    box_hi = np.maximum(hi, occ.max(axis=0) + half) if len(occ) else hi
    return box_lo - occupancy.voxel_m, box_hi + occupancy.voxel_m


def _gains_from_terms(family: str, terms: NDArray[np.float64], n_views: int) -> NDArray[np.float64]:
    """The ``family`` gain of each of ``n_views`` views from the per-ray terms of
    :func:`~algorithms.nbv._gain_kernels.ray_gain_terms` (rays view after view)."""
    from algorithms.nbv import _gain_kernels as k

    def per_view(column: int) -> NDArray[np.float64]:
        return np.asarray(terms[:, column].reshape(n_views, -1).sum(axis=1), dtype=np.float64)

    column = {
        "occlusion_aware": k.T_OCCLUSION,
        "unobserved_voxel": k.T_UNKNOWN,
        "rear_side_voxel": k.T_REAR_VOXELS,
        "rear_side_entropy": k.T_REAR_ENTROPY,
        "proximity_count": k.T_PROXIMITY,
    }
    if family in column:
        return per_view(column[family])
    if family == "average_entropy":
        n = per_view(k.T_COUNTED)
        return np.divide(per_view(k.T_ENTROPY), n, out=np.zeros(n_views), where=n > 0)
    cls = terms[:, k.T_AREA_CLASS].reshape(n_views, -1)
    f_occ = (cls == k.AREA_OCCUPIED).sum(axis=1) / cls.shape[1]
    f_op = (cls == k.AREA_OCCPLANE).sum(axis=1) / cls.shape[1]
    return _area_factor_gains(f_occ, f_op)


def _compiled_table(
    families: tuple[str, ...],
    occupancy: OccupancyMap,
    poses: NDArray[np.float64],
    grid: RayGrid,
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    proximity_m: float,
) -> dict[str, NDArray[np.float64]] | None:
    """:func:`view_gain_table` by the compiled kernel; None where the map window that holds
    every ray would exceed :data:`MAX_WINDOW_CELLS`."""
    from algorithms.nbv._gain_kernels import near_surface_distance, ray_gain_terms

    v = occupancy.voxel_m
    box_lo, box_hi = _cut_box(occupancy, lo, hi)
    origins, dirs = _ray_fan(poses, grid)
    reach = np.minimum(grid.max_range_m, box_exit_m(origins, dirs, box_lo, box_hi))
    # every voxel a ray enters lies in the box of the origins and the cut box (a ray is cut
    # where it leaves that box), give or take one voxel of rounding
    w_lo = np.floor(np.minimum(origins.min(axis=0), box_lo) / v).astype(np.int64) - 1
    w_hi = np.floor(np.maximum(origins.max(axis=0), box_hi) / v).astype(np.int64) + 1
    shape = w_hi - w_lo + 1
    if int(np.prod(shape)) > MAX_WINDOW_CELLS:
        return None
    dims = (int(shape[0]), int(shape[1]), int(shape[2]))
    log_odds, known = occupancy.dense_window(w_lo, dims)
    distance = near_surface_distance(
        np.ascontiguousarray(occupancy.occupied_voxels() - w_lo), shape, v, float(proximity_m)
    )
    terms = ray_gain_terms(
        origins,
        dirs,
        reach,
        v,
        w_lo,
        log_odds,
        known,
        distance,
        lo,
        hi,
        occupancy.occupied_log_odds,
        float(proximity_m),
    )
    return {f: _gains_from_terms(f, terms, len(poses)) for f in families}


def _numpy_table(
    families: tuple[str, ...],
    occupancy: OccupancyMap,
    poses: NDArray[np.float64],
    grid: RayGrid,
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    proximity_m: float,
) -> dict[str, NDArray[np.float64]]:
    """:func:`view_gain_table` by the numpy reference, :data:`VIEWS_PER_CAST` views per
    traversal."""
    box_lo, box_hi = _cut_box(occupancy, lo, hi)
    out = {f: np.zeros(len(poses)) for f in families}
    for s in range(0, len(poses), VIEWS_PER_CAST):
        chunk = poses[s : s + VIEWS_PER_CAST]
        origins, dirs = _ray_fan(chunk, grid)
        reach = np.minimum(grid.max_range_m, box_exit_m(origins, dirs, box_lo, box_hi))
        rays = cast_rays(occupancy, origins, dirs, reach, lo, hi)
        for f in families:
            out[f][s : s + len(chunk)] = information_gains(
                f, rays, occupancy, proximity_m, len(chunk)
            )
    return out


def view_gain_table(
    families: tuple[str, ...] | list[str],
    occupancy: OccupancyMap,
    base_T_cams: NDArray,
    grid: RayGrid,
    roi_min_m: NDArray,
    roi_max_m: NDArray,
    proximity_m: float,
    method: str = "compiled",
) -> dict[str, NDArray[np.float64]]:
    """The gain of each family in ``families`` for cameras at ``base_T_cams`` (V, 4, 4)
    over ``occupancy``: ``{family: (V,)}``, all from one walk of each ray (``method``
    "compiled", :data:`GAIN_METHODS`). Beyond the box of the region of interest and every
    occupied voxel a ray meets nothing that counts, occludes or ends it: it is cut there
    (the gains are those of the whole ray).

    The compiled kernel and the numpy reference walk the same voxels (the same traversal
    arithmetic) and agree exactly on the counting families (unobserved and rear-side voxels,
    the area factor's ray classes); the float families differ by rounding only (p = 1 / (1 +
    e^-l) and h(p) by libm against numpy's exp/log, and the sums in another order), a
    relative 1e-12 at most (``tests/test_nbv_info_gain.py``)."""
    bad = [f for f in families if f not in GAIN_FAMILIES]
    if bad:
        raise ValueError(f"information gain families {bad}: allowed {GAIN_FAMILIES}")
    if method not in GAIN_METHODS:
        raise ValueError(f"method = {method!r}; allowed: {', '.join(GAIN_METHODS)}")
    poses = np.asarray(base_T_cams, dtype=np.float64).reshape(-1, 4, 4)
    lo = np.ascontiguousarray(roi_min_m, dtype=np.float64)
    hi = np.ascontiguousarray(roi_max_m, dtype=np.float64)
    fams = tuple(families)
    if len(poses) == 0:
        return {f: np.zeros(0) for f in fams}
    if method == "compiled":
        table = _compiled_table(fams, occupancy, poses, grid, lo, hi, proximity_m)
        if table is not None:
            return table
    return _numpy_table(fams, occupancy, poses, grid, lo, hi, proximity_m)


def view_gains(
    family: str,
    occupancy: OccupancyMap,
    base_T_cams: NDArray,
    grid: RayGrid,
    roi_min_m: NDArray,
    roi_max_m: NDArray,
    proximity_m: float,
    method: str = "compiled",
) -> NDArray[np.float64]:
    """The ``family`` gain of cameras at ``base_T_cams`` (V, 4, 4) over ``occupancy`` (V,)
    (:func:`view_gain_table`)."""
    return view_gain_table(
        (family,), occupancy, base_T_cams, grid, roi_min_m, roi_max_m, proximity_m, method
    )[family]


def view_gain(
    family: str,
    occupancy: OccupancyMap,
    base_T_cam: NDArray,
    grid: RayGrid,
    roi_min_m: NDArray,
    roi_max_m: NDArray,
    proximity_m: float,
) -> float:
    """The ``family`` gain of a camera at ``base_T_cam`` (4, 4) over ``occupancy``."""
    return float(
        view_gains(family, occupancy, base_T_cam, grid, roi_min_m, roi_max_m, proximity_m)[0]
    )
