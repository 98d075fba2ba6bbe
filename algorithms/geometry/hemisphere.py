"""Unit directions, directional hemispheres and a fixed direction grid (seed §2.1.2, Algorithm 1).

The seed's AVP estimation (Algorithm 1) projects the plant's convex-hull polygons and the rest of
the plant onto a *unit directional hemisphere* ``H_i`` centred on a part, about its main
direction. Here every hemisphere is represented by one fixed, near-uniform set of unit
directions (a Fibonacci spiral on the sphere), restricted to ``u · axis ≥ 0``; a projected point
marks the grid directions inside its angular footprint. Equal-area cells mean a count of grid
directions is a solid angle: ``count · 4π / n`` [sr].

Public API
----------
``as_unit_vector(v, name)``
    Validate a 3-vector and normalise it; ``ValueError`` on a wrong shape, NaN or zero length.
``fibonacci_sphere(n)``
    ``(n, 3)`` unit directions on an equal-area spiral (deterministic).
``DirectionGrid.with_spacing(spacing_rad)``
    The grid whose mean spacing ``sqrt(4π / n)`` is ``spacing_rad`` [rad]; methods
    ``hemisphere(axis)`` (mask of ``u · axis ≥ 0``) and ``cover(centres, angular_radii_rad)``
    (mask of directions inside any of the angular disks).
``hemisphere_basis(axis, reference)``
    Right-handed frame ``[e_lon0, e_lon90, axis]`` of a hemisphere: longitude 0 lies along the
    part of ``reference`` perpendicular to ``axis``.
``meridian_radius(axis, direction, reference)``
    The radius in the hemisphere's base plane at the longitude of ``direction`` (the seed's
    "radius in the hemisphere plane whose longitude was the same as the viewpoint"); at the
    poles, where longitude is undefined, the longitude-0 radius.
``elevation_rad(axis, directions)``
    Elevation above the hemisphere's base plane [rad], in ``[-π/2, π/2]``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Directions closer than this to the hemisphere axis (|sin| of the polar angle) count as poles.
POLE_TOL = 1e-9

_BASE_X = np.array([1.0, 0.0, 0.0])
_BASE_Y = np.array([0.0, 1.0, 0.0])


def as_unit_vector(v: ArrayLike, name: str = "vector") -> FloatArray:
    """Return ``v`` as a float64 unit 3-vector.

    Raises ``ValueError`` when ``v`` is not 3 finite numbers or has (near) zero length.
    """
    arr = np.asarray(v, dtype=np.float64)
    if arr.shape != (3,):
        raise ValueError(f"{name} must be a 3-vector, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    norm = float(np.linalg.norm(arr))
    if norm < 1e-12:
        raise ValueError(f"{name} must have non-zero length, got {arr.tolist()}")
    return arr / norm


def fibonacci_sphere(n: int) -> FloatArray:
    """``n`` near-uniform unit directions on a Fibonacci (golden-angle) spiral, ``(n, 3)``.

    Point ``i`` sits at ``z = 1 - (2i + 1)/n`` and azimuth ``i · π(3 - √5)``: every point owns
    the same area ``4π/n`` [sr] of the sphere. Deterministic (no random numbers).
    """
    if not isinstance(n, int | np.integer) or n < 2:
        raise ValueError(f"fibonacci_sphere needs an integer n >= 2, got {n!r}")
    i = np.arange(n, dtype=np.float64) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def chord_from_angle(angle_rad: ArrayLike) -> FloatArray:
    """Chord length on the unit sphere for a great-circle angle [rad]; angles ≥ π give 2."""
    a = np.clip(np.asarray(angle_rad, dtype=np.float64), 0.0, np.pi)
    return 2.0 * np.sin(0.5 * a)


@dataclass(frozen=True, eq=False)
class DirectionGrid:
    """A fixed set of unit directions covering the sphere, with a kd-tree on them.

    Compared by identity (grids are built once per spacing and shared).

    Attributes:
        directions: ``(n, 3)`` unit vectors (read-only).
        spacing_rad: mean spacing ``sqrt(4π / n)`` [rad], the ``δ`` of Algorithm 1 line 6.
        min_separation_rad: smallest angle between two grid directions [rad].
        tree: ``cKDTree`` on ``directions`` (Euclidean chord metric).
    """

    directions: FloatArray
    spacing_rad: float
    min_separation_rad: float
    tree: cKDTree = field(repr=False, compare=False)

    @staticmethod
    def with_spacing(spacing_rad: float) -> DirectionGrid:
        """The Fibonacci grid with ``n = round(4π / spacing_rad²)`` directions.

        ``spacing_rad`` must lie in ``(0, 0.5]`` [rad] (0.5 rad gives 50 directions).
        """
        if not np.isfinite(spacing_rad) or not 0.0 < spacing_rad <= 0.5:
            raise ValueError(f"spacing_rad must lie in (0, 0.5] rad, got {spacing_rad!r}")
        n = round(4.0 * np.pi / spacing_rad**2)
        dirs = fibonacci_sphere(n)
        dirs.setflags(write=False)
        tree = cKDTree(dirs)
        d, _ = tree.query(dirs, k=2)
        min_sep = float(2.0 * np.arcsin(min(1.0, 0.5 * float(d[:, 1].min()))))
        return DirectionGrid(dirs, float(np.sqrt(4.0 * np.pi / n)), min_sep, tree)

    @property
    def size(self) -> int:
        """Number of grid directions."""
        return int(self.directions.shape[0])

    @property
    def cell_solid_angle_sr(self) -> float:
        """Solid angle owned by one grid direction, ``4π / n`` [sr]."""
        return 4.0 * np.pi / self.size

    def hemisphere(self, axis: ArrayLike) -> BoolArray:
        """Mask of the directions of the closed hemisphere ``u · axis ≥ 0``."""
        a = as_unit_vector(axis, "hemisphere axis")
        return self.directions @ a >= 0.0

    def cover(self, centres: ArrayLike, angular_radii_rad: ArrayLike) -> BoolArray:
        """Mask of grid directions within ``angular_radii_rad[m]`` of some ``centres[m]``.

        ``centres`` are ``(m, 3)`` unit vectors and ``angular_radii_rad`` ``(m,)`` angles [rad]
        (≥ π covers the sphere). Exact: disks smaller than half the grid's minimum separation
        can hold at most one grid direction and are resolved by one nearest-neighbour query;
        larger disks by a ball query. ``m = 0`` gives an all-false mask.
        """
        c = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
        radii = np.asarray(angular_radii_rad, dtype=np.float64).reshape(-1)
        if radii.shape[0] != c.shape[0]:
            raise ValueError(
                f"cover needs one radius per centre, got {c.shape[0]} centres and "
                f"{radii.shape[0]} radii")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(radii))):
            raise ValueError("cover needs finite centres and radii")
        mask = np.zeros(self.size, dtype=bool)
        keep = radii > 0.0
        c, radii = c[keep], radii[keep]
        if c.shape[0] == 0:
            return mask
        chords = chord_from_angle(radii)
        # Tiny slack so a grid direction exactly on a disk's rim counts as inside.
        chords = chords * (1.0 + 1e-12) + 1e-15
        bound = float(chord_from_angle(0.5 * self.min_separation_rad))
        small = chords < bound
        if np.any(small):
            dist, idx = self.tree.query(c[small], k=1, distance_upper_bound=bound)
            hit = dist <= chords[small]
            mask[idx[hit]] = True
        if np.any(~small):
            lists = self.tree.query_ball_point(c[~small], chords[~small])
            hits = np.fromiter(itertools.chain.from_iterable(lists), dtype=np.intp)
            mask[hits] = True
        return mask


def hemisphere_basis(axis: ArrayLike, reference: ArrayLike = _BASE_X) -> FloatArray:
    """Right-handed orthonormal frame ``[e0, e1, a]`` (columns) of the hemisphere about ``axis``.

    ``e0`` (longitude 0) is the unit part of ``reference`` perpendicular to ``axis``; when
    ``reference`` is (nearly) parallel to ``axis`` the base ``x`` axis is used instead, and the
    base ``y`` axis when ``axis`` is along ``x``. ``e1 = a × e0`` (longitude +90°).
    """
    a = as_unit_vector(axis, "hemisphere axis")
    e0 = None
    for cand in (as_unit_vector(reference, "longitude reference"), _BASE_X, _BASE_Y):
        perp = cand - (cand @ a) * a
        n = float(np.linalg.norm(perp))
        if n > 1e-6:
            e0 = perp / n
            break
    if e0 is None:  # unreachable: x and y cannot both be parallel to a unit axis
        raise ValueError(f"cannot build a hemisphere frame about axis {a.tolist()}")
    return np.stack([e0, np.cross(a, e0), a], axis=1)


def elevation_rad(axis: ArrayLike, directions: ArrayLike) -> FloatArray:
    """Elevation [rad] of unit ``directions`` ``(m, 3)`` above the plane normal to ``axis``."""
    a = as_unit_vector(axis, "hemisphere axis")
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    return np.arcsin(np.clip(d @ a, -1.0, 1.0))


def meridian_radius(axis: ArrayLike, direction: ArrayLike,
                    reference: ArrayLike = _BASE_X) -> tuple[FloatArray, bool]:
    """The unit radius in the hemisphere's base plane at the longitude of ``direction``.

    That is ``e_ρ = (u - (u·a) a) / |u - (u·a) a|`` for the unit ``direction`` ``u`` and axis
    ``a``. At a pole (``|u - (u·a) a| < POLE_TOL``) the longitude is undefined and the
    longitude-0 radius ``e0`` of :func:`hemisphere_basis` is returned instead.

    Returns ``(e_rho, at_pole)``.
    """
    a = as_unit_vector(axis, "hemisphere axis")
    u = as_unit_vector(direction, "direction")
    perp = u - (u @ a) * a
    n = float(np.linalg.norm(perp))
    if n < POLE_TOL:
        return hemisphere_basis(a, reference)[:, 0], True
    return perp / n, False
