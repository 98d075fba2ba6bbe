"""Voxel grids: keys, down-sampling, and the multi-view :class:`FusedCloud` accumulator.

A voxel grid has an edge ``voxel_m`` [m] and an ``origin_m`` [m]; point ``p`` lies in voxel
``floor((p − origin) / voxel_m)``. Integer voxel coordinates are packed into one sortable int64
key (21 bits per axis, ±2²⁰ voxels: ±1 km at 1 mm), so every grid operation is a sort and is
deterministic: the same input gives the same bytes, voxels ordered by ``(i, j, k)``.

Two clouds compared voxel by voxel must share ``voxel_m`` *and* ``origin_m``; the default origin
is the frame's origin ``(0, 0, 0)``, never a cloud's bounding-box corner (which would move with
the cloud's outliers).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.fusion._arrays import FloatArray, as_points, positive
from algorithms.keys import find_keys, sorted_unique

if TYPE_CHECKING:
    import open3d as o3d
    import scipy.sparse

__all__ = [
    "FusedCloud",
    "VoxelDownsample",
    "occupied_keys",
    "pack_coords",
    "unpack_keys",
    "voxel_centers",
    "voxel_coords",
    "voxel_downsample",
    "voxel_keys",
]

_BITS = 21
_OFFSET = 1 << (_BITS - 1)
_MASK = (1 << _BITS) - 1
IntArray = NDArray[np.int64]


def _origin(origin_m: ArrayLike) -> FloatArray:
    o = np.asarray(origin_m, dtype=np.float64)
    if o.shape != (3,) or not np.all(np.isfinite(o)):
        raise ValueError(f"origin_m must be 3 finite numbers [m], got {origin_m!r}")
    return o


def voxel_coords(
    points_m: ArrayLike, voxel_m: float, origin_m: ArrayLike = (0.0, 0.0, 0.0)
) -> IntArray:
    """Integer voxel coordinates ``floor((p − origin) / voxel_m)`` of (N, 3) points → (N, 3)."""
    p = as_points(points_m, "points_m")
    v = positive(voxel_m, "voxel_m")
    ijk = np.floor((p - _origin(origin_m)) / v)
    if ijk.size and (ijk.min() < -_OFFSET or ijk.max() > _OFFSET - 1):
        raise ValueError(
            f"points span more than ±{_OFFSET} voxels of {v} m from origin_m; "
            "use a larger voxel_m or an origin_m near the cloud"
        )
    return ijk.astype(np.int64)


def pack_coords(ijk: ArrayLike) -> IntArray:
    """Integer voxel coordinates (N, 3) → packed sortable int64 keys (N,)."""
    c = np.asarray(ijk, dtype=np.int64)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"voxel coordinates must have shape (N, 3), got {c.shape}")
    if c.size and (c.min() < -_OFFSET or c.max() > _OFFSET - 1):
        raise ValueError(f"voxel coordinates must lie in [-{_OFFSET}, {_OFFSET - 1}]")
    shifted = c + _OFFSET
    return (shifted[:, 0] << (2 * _BITS)) | (shifted[:, 1] << _BITS) | shifted[:, 2]


def voxel_keys(
    points_m: ArrayLike, voxel_m: float, origin_m: ArrayLike = (0.0, 0.0, 0.0)
) -> IntArray:
    """Packed int64 voxel key of each of (N, 3) points; equal keys ⇔ same voxel."""
    return pack_coords(voxel_coords(points_m, voxel_m, origin_m))


def unpack_keys(keys: ArrayLike) -> IntArray:
    """Packed keys (N,) → integer voxel coordinates (N, 3)."""
    k = np.asarray(keys, dtype=np.int64).ravel()
    return np.stack([(k >> (2 * _BITS)) & _MASK, (k >> _BITS) & _MASK, k & _MASK], axis=1) - _OFFSET


def voxel_centers(
    keys: ArrayLike, voxel_m: float, origin_m: ArrayLike = (0.0, 0.0, 0.0)
) -> FloatArray:
    """Centres [m] of the voxels with the given packed keys, (N, 3)."""
    v = positive(voxel_m, "voxel_m")
    return _origin(origin_m) + (unpack_keys(keys) + 0.5) * v


def occupied_keys(
    points_m: ArrayLike, voxel_m: float, origin_m: ArrayLike = (0.0, 0.0, 0.0)
) -> IntArray:
    """Sorted unique keys of the voxels that hold at least one point (a voxel-grid filter)."""
    return sorted_unique(voxel_keys(points_m, voxel_m, origin_m))


def _as_attribute(name: str, values: ArrayLike, n: int) -> FloatArray:
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"attribute name {name!r} must be an identifier (letters, digits, _)")
    a = np.asarray(values, dtype=np.float64)
    if a.ndim not in (1, 2) or a.shape[0] != n:
        raise ValueError(
            f"attribute {name!r} must have shape ({n},) or ({n}, C) to match the "
            f"points, got {a.shape}"
        )
    if np.any(np.isinf(a)):
        raise ValueError(
            f"attribute {name!r} contains inf; allowed: finite values, NaN for 'not observed'"
        )
    return a


def _columns(a: FloatArray) -> FloatArray:
    """(N,) or (N, C) → (N, C) (also for N = 0)."""
    return a.reshape(len(a), 1 if a.ndim == 1 else a.shape[1])


def _group_sums(inverse: IntArray, n_groups: int, values: FloatArray) -> FloatArray:
    """Per-group sums of (N, C) values by bincount (fixed order: deterministic)."""
    out = np.empty((n_groups, values.shape[1]))
    for c in range(values.shape[1]):
        out[:, c] = np.bincount(inverse, weights=values[:, c], minlength=n_groups)
    return out


@dataclass(frozen=True)
class VoxelDownsample:
    """A voxel-grid filtered cloud: one point per occupied voxel, sorted by key.

    ``points_m``: (V, 3) centroid of the points in each voxel [m]; ``keys``: (V,) packed keys;
    ``counts``: (V,) points per voxel; ``attributes``: per-voxel mean of each attribute over its
    finite (non-NaN) samples, NaN where a voxel had none.
    """

    points_m: FloatArray
    keys: IntArray
    counts: IntArray
    voxel_m: float
    origin_m: FloatArray
    attributes: dict[str, FloatArray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.keys)


def voxel_downsample(
    points_m: ArrayLike,
    voxel_m: float,
    *,
    attributes: Mapping[str, ArrayLike] | None = None,
    origin_m: ArrayLike = (0.0, 0.0, 0.0),
) -> VoxelDownsample:
    """Voxel-grid down-sampling: average points (and attributes) per occupied voxel."""
    p = as_points(points_m, "points_m")
    keys = voxel_keys(p, voxel_m, origin_m)
    uniq, inverse = np.unique(keys, return_inverse=True)
    inverse = inverse.ravel()
    counts = np.bincount(inverse, minlength=len(uniq)).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        centroids = _group_sums(inverse, len(uniq), p) / counts[:, None]
    attrs: dict[str, FloatArray] = {}
    for name, values in (attributes or {}).items():
        a = _as_attribute(name, values, len(p))
        a2 = _columns(a)
        finite = np.isfinite(a2)
        sums = _group_sums(inverse, len(uniq), np.where(finite, a2, 0.0))
        n = _group_sums(inverse, len(uniq), finite.astype(np.float64))
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(n > 0, sums / np.where(n > 0, n, 1.0), np.nan)
        attrs[name] = mean[:, 0] if a.ndim == 1 else mean
    return VoxelDownsample(
        centroids, uniq, counts, positive(voxel_m, "voxel_m"), _origin(origin_m), attrs
    )


class FusedCloud:
    """Multi-view voxel fusion (seed §2.3): frames in one frame (the arm's base) are averaged
    per voxel.

    Each voxel keeps the running sum of its points' positions and attributes, its sample count,
    and which frames saw it, so the fused result does not depend on how frames were batched and
    memory grows with the number of occupied voxels, not of points. Attributes are named
    arrays (``"rgb"``: (N, 3), ``"bands"``: (N, 25), a scalar (N,)); NaN marks a sample that
    did not observe that attribute (e.g. a point outside the multispectral camera's field of
    view), and such samples do not enter the mean. Integer ``labels`` are fused by majority vote
    (ties → the smaller label).
    """

    def __init__(self, voxel_m: float, *, origin_m: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        self._voxel_m = positive(voxel_m, "voxel_m")
        self._origin = _origin(origin_m)
        self._keys: IntArray = np.empty(0, dtype=np.int64)
        self._pos_sum: FloatArray = np.empty((0, 3))
        self._count: IntArray = np.empty(0, dtype=np.int64)
        self._attr_sum: dict[str, FloatArray] = {}
        self._attr_sq: dict[str, FloatArray] = {}
        self._attr_n: dict[str, IntArray] = {}
        self._attr_1d: dict[str, bool] = {}
        self._frame_keys: list[IntArray] = []
        self._lab_keys: IntArray = np.empty(0, dtype=np.int64)
        self._lab_vals: IntArray = np.empty(0, dtype=np.int64)
        self._lab_counts: IntArray = np.empty(0, dtype=np.int64)

    # ---------------------------------------------------------------- properties
    @property
    def voxel_m(self) -> float:
        """Voxel edge [m]."""
        return self._voxel_m

    @property
    def origin_m(self) -> FloatArray:
        """Grid origin [m]."""
        return self._origin.copy()

    @property
    def n_frames(self) -> int:
        return len(self._frame_keys)

    @property
    def n_voxels(self) -> int:
        return len(self._keys)

    def __len__(self) -> int:
        return len(self._keys)

    @property
    def attribute_names(self) -> tuple[str, ...]:
        return tuple(self._attr_sum)

    @property
    def keys(self) -> IntArray:
        """(V,) sorted packed voxel keys."""
        return self._keys.copy()

    # ---------------------------------------------------------------- adding
    def add_frame(
        self,
        points_m: ArrayLike,
        attributes: Mapping[str, ArrayLike] | None = None,
        labels: ArrayLike | None = None,
    ) -> int:
        """Fuse one frame's (N, 3) points [m] (already in the fused frame) and return its id.

        ``attributes`` maps names to (N,) or (N, C) arrays; a name's channel count must stay
        the same across frames; a frame may omit a name (it then observed nothing of it).
        ``labels``: (N,) non-negative integers, fused by majority vote.
        """
        p = as_points(points_m, "points_m")
        n = len(p)
        checked = {name: _as_attribute(name, v, n) for name, v in (attributes or {}).items()}
        for name, a in checked.items():
            if name in self._attr_sum:
                want = self._attr_sum[name].shape[1]
                got = 1 if a.ndim == 1 else a.shape[1]
                if want != got or self._attr_1d[name] != (a.ndim == 1):
                    raise ValueError(
                        f"attribute {name!r} has shape {a.shape[1:]} per point in "
                        f"this frame but {'()' if self._attr_1d[name] else (want,)}"
                        " in earlier frames"
                    )
        lab: IntArray | None = None
        if labels is not None:
            la = np.asarray(labels)
            if la.shape != (n,) or (la.size and la.dtype.kind not in "iu"):
                raise ValueError(
                    f"labels must be an integer array of shape ({n},), got {la.shape} {la.dtype}"
                )
            lab = la.astype(np.int64)
            if lab.size and lab.min() < 0:
                raise ValueError("labels must be non-negative (-1 is reserved for 'no label')")

        keys = voxel_keys(p, self._voxel_m, self._origin)
        fk, finv = np.unique(keys, return_inverse=True)
        finv = finv.ravel()
        m = len(fk)
        f_pos = _group_sums(finv, m, p)
        f_cnt = np.bincount(finv, minlength=m).astype(np.int64)

        merged = np.union1d(self._keys, fk)
        old_idx = np.searchsorted(merged, self._keys)
        new_idx = np.searchsorted(merged, fk)
        size = len(merged)

        pos = np.zeros((size, 3))
        pos[old_idx] = self._pos_sum
        pos[new_idx] += f_pos
        cnt = np.zeros(size, dtype=np.int64)
        cnt[old_idx] = self._count
        cnt[new_idx] += f_cnt

        for name in list(self._attr_sum):
            c = self._attr_sum[name].shape[1]
            s = np.zeros((size, c))
            s[old_idx] = self._attr_sum[name]
            sq = np.zeros((size, c))
            sq[old_idx] = self._attr_sq[name]
            k = np.zeros((size, c), dtype=np.int64)
            k[old_idx] = self._attr_n[name]
            self._attr_sum[name], self._attr_sq[name], self._attr_n[name] = s, sq, k
        for name, a in checked.items():
            a2 = _columns(a)
            if name not in self._attr_sum:
                self._attr_sum[name] = np.zeros((size, a2.shape[1]))
                self._attr_sq[name] = np.zeros((size, a2.shape[1]))
                self._attr_n[name] = np.zeros((size, a2.shape[1]), dtype=np.int64)
                self._attr_1d[name] = a.ndim == 1
            finite = np.isfinite(a2)
            self._attr_sum[name][new_idx] += _group_sums(finv, m, np.where(finite, a2, 0.0))
            self._attr_sq[name][new_idx] += _group_sums(finv, m, np.where(finite, a2 * a2, 0.0))
            self._attr_n[name][new_idx] += np.rint(
                _group_sums(finv, m, finite.astype(np.float64))
            ).astype(np.int64)

        if lab is not None and n:
            pair = np.stack([keys, lab], axis=1)
            upair, pcount = np.unique(pair, axis=0, return_counts=True)
            all_k = np.concatenate([self._lab_keys, upair[:, 0]])
            all_v = np.concatenate([self._lab_vals, upair[:, 1]])
            all_c = np.concatenate([self._lab_counts, pcount.astype(np.int64)])
            both = np.stack([all_k, all_v], axis=1)
            ub, binv = np.unique(both, axis=0, return_inverse=True)
            self._lab_keys, self._lab_vals = ub[:, 0].copy(), ub[:, 1].copy()
            self._lab_counts = np.bincount(binv.ravel(), weights=all_c, minlength=len(ub)).astype(
                np.int64
            )

        self._keys, self._pos_sum, self._count = merged, pos, cnt
        self._frame_keys.append(fk)
        return len(self._frame_keys) - 1

    def select(self, keep: ArrayLike) -> FusedCloud:
        """A new cloud of the voxels where the (V,) boolean ``keep`` is True, with their sums,
        counts, attributes and labels unchanged; each frame keeps the kept voxels it saw (frame
        ids stay). The cloud itself is not changed."""
        k = np.asarray(keep)
        if k.shape != (len(self._keys),) or k.dtype != np.bool_:
            raise ValueError(
                f"keep must be a boolean array of shape ({len(self._keys)},), got "
                f"{k.shape} {k.dtype}"
            )
        out = FusedCloud(self._voxel_m, origin_m=self._origin)
        out._keys = self._keys[k]
        out._pos_sum = self._pos_sum[k]
        out._count = self._count[k]
        out._attr_sum = {n: a[k] for n, a in self._attr_sum.items()}
        out._attr_sq = {n: a[k] for n, a in self._attr_sq.items()}
        out._attr_n = {n: a[k] for n, a in self._attr_n.items()}
        out._attr_1d = dict(self._attr_1d)
        out._frame_keys = [fk[self._kept(fk, k)] for fk in self._frame_keys]
        lab = self._kept(self._lab_keys, k)
        out._lab_keys = self._lab_keys[lab]
        out._lab_vals = self._lab_vals[lab]
        out._lab_counts = self._lab_counts[lab]
        return out

    def _kept(self, keys: IntArray, keep: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """For packed ``keys`` (any order), whether each is a voxel of this cloud that
        ``keep`` (V,) marks: ``np.isin(keys, self._keys[keep])`` by :func:`find_keys`."""
        at, found = find_keys(self._keys, keys)
        return found & keep[at] if len(self._keys) else found

    # ---------------------------------------------------------------- exports
    @property
    def points_m(self) -> FloatArray:
        """(V, 3) centroid of all samples fused into each voxel [m]."""
        return self._pos_sum / self._count[:, None] if len(self._keys) else np.empty((0, 3))

    @property
    def voxel_centers_m(self) -> FloatArray:
        """(V, 3) voxel centres [m]."""
        return voxel_centers(self._keys, self._voxel_m, self._origin)

    @property
    def voxel_indices(self) -> IntArray:
        """(V, 3) integer voxel coordinates."""
        return unpack_keys(self._keys)

    @property
    def counts(self) -> IntArray:
        """(V,) number of point samples fused into each voxel (all frames)."""
        return self._count.copy()

    @property
    def frame_counts(self) -> IntArray:
        """(V,) number of distinct frames that saw each voxel."""
        out = np.zeros(len(self._keys), dtype=np.int64)
        for fk in self._frame_keys:
            out[np.searchsorted(self._keys, fk)] += 1
        return out

    def attribute(self, name: str) -> FloatArray:
        """Per-voxel mean of attribute ``name``: (V,) or (V, C); NaN where never observed."""
        if name not in self._attr_sum:
            raise ValueError(f"unknown attribute {name!r}; have {sorted(self._attr_sum)}")
        s, k = self._attr_sum[name], self._attr_n[name]
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(k > 0, s / np.where(k > 0, k, 1), np.nan)
        return mean[:, 0] if self._attr_1d[name] else mean

    def attribute_std(self, name: str) -> FloatArray:
        """Per-voxel population standard deviation of attribute ``name`` over its finite
        samples, ``sqrt(Σa²/n − (Σa/n)²)``: (V,) or (V, C); NaN where never observed, 0 where
        observed once. (Fuse one sample per voxel and view to get the spread over views.)"""
        if name not in self._attr_sq:
            raise ValueError(f"unknown attribute {name!r}; have {sorted(self._attr_sq)}")
        s, sq, k = self._attr_sum[name], self._attr_sq[name], self._attr_n[name]
        with np.errstate(invalid="ignore", divide="ignore"):
            kk = np.where(k > 0, k, 1)
            var = np.maximum(sq / kk - (s / kk) ** 2, 0.0)
            std = np.where(k > 0, np.sqrt(var), np.nan)
        return std[:, 0] if self._attr_1d[name] else std

    def attribute_counts(self, name: str) -> IntArray:
        """Per-voxel (and channel) number of finite samples of attribute ``name``."""
        if name not in self._attr_n:
            raise ValueError(f"unknown attribute {name!r}; have {sorted(self._attr_n)}")
        k = self._attr_n[name]
        return k[:, 0].copy() if self._attr_1d[name] else k.copy()

    def observed(self, name: str) -> NDArray[np.bool_]:
        """(V,) True where every channel of attribute ``name`` has at least one sample."""
        k = self.attribute_counts(name)
        return k > 0 if k.ndim == 1 else np.all(k > 0, axis=1)

    def labels(self, missing: int = -1) -> IntArray:
        """(V,) majority label of each voxel (ties → smaller label); ``missing`` where none."""
        out = np.full(len(self._keys), missing, dtype=np.int64)
        if len(self._lab_keys) == 0:
            return out
        order = np.lexsort((self._lab_vals, -self._lab_counts, self._lab_keys))
        k_sorted = self._lab_keys[order]
        first = np.ones(len(order), dtype=bool)
        first[1:] = k_sorted[1:] != k_sorted[:-1]
        winners = order[first]
        out[np.searchsorted(self._keys, self._lab_keys[winners])] = self._lab_vals[winners]
        return out

    def frame_voxels(self, frame_id: int) -> IntArray:
        """Indices (into the current voxel arrays) of the voxels frame ``frame_id`` saw."""
        if not 0 <= frame_id < len(self._frame_keys):
            raise ValueError(f"frame_id {frame_id} out of range; allowed 0..{self.n_frames - 1}")
        return np.searchsorted(self._keys, self._frame_keys[frame_id]).astype(np.int64)

    def frames_seeing(self, voxel_index: int) -> tuple[int, ...]:
        """Ids of the frames that saw voxel ``voxel_index``."""
        if not 0 <= voxel_index < len(self._keys):
            raise ValueError(
                f"voxel_index {voxel_index} out of range; allowed 0..{len(self._keys) - 1}"
            )
        key = self._keys[voxel_index]
        out = []
        for f, fk in enumerate(self._frame_keys):
            i = np.searchsorted(fk, key)
            if i < len(fk) and fk[i] == key:
                out.append(f)
        return tuple(out)

    def observations(self) -> scipy.sparse.csr_matrix:
        """Sparse (V, F) boolean matrix: entry (v, f) is True iff frame f saw voxel v."""
        import scipy.sparse

        rows = [np.searchsorted(self._keys, fk) for fk in self._frame_keys]
        cols = [np.full(len(fk), f, dtype=np.int64) for f, fk in enumerate(self._frame_keys)]
        r = np.concatenate(rows) if rows else np.empty(0, dtype=np.int64)
        c = np.concatenate(cols) if cols else np.empty(0, dtype=np.int64)
        mat = scipy.sparse.csr_matrix(
            (np.ones(len(r), dtype=bool), (r, c)), shape=(len(self._keys), self.n_frames)
        )
        mat.sort_indices()
        return mat

    def to_arrays(self) -> dict[str, NDArray]:
        """Everything as named arrays (for ``numpy.savez``): points, centres, keys, counts,
        frame counts, labels (if any were added) and ``attr_<name>`` for each attribute."""
        out: dict[str, NDArray] = {
            "points_m": self.points_m,
            "voxel_centers_m": self.voxel_centers_m,
            "keys": self.keys,
            "counts": self.counts,
            "frame_counts": self.frame_counts,
            "voxel_m": np.array(self._voxel_m),
            "origin_m": self.origin_m,
        }
        if len(self._lab_keys):
            out["labels"] = self.labels()
        for name in self._attr_sum:
            out[f"attr_{name}"] = self.attribute(name)
        return out

    def _colors(self, color_attribute: str | None, color_max: float) -> FloatArray | None:
        if color_attribute is None:
            return None
        c = self.attribute(color_attribute)
        if c.ndim != 2 or c.shape[1] != 3:
            raise ValueError(
                f"colour attribute {color_attribute!r} must have 3 channels, got "
                f"shape {c.shape[1:]}"
            )
        scale = positive(color_max, "color_max")
        return np.clip(np.nan_to_num(c, nan=0.0) / scale, 0.0, 1.0)

    def to_open3d(
        self, color_attribute: str | None = "rgb", color_max: float = 255.0
    ) -> o3d.geometry.PointCloud:
        """An ``open3d.geometry.PointCloud`` of the voxel centroids, coloured by
        ``color_attribute`` divided by ``color_max`` (voxels without colour are black); no
        colour if ``color_attribute`` is None or absent."""
        import open3d as o3d

        pcd = o3d.geometry.PointCloud()
        pcd.points = o3d.utility.Vector3dVector(self.points_m)
        if color_attribute is not None and color_attribute in self._attr_sum:
            colors = self._colors(color_attribute, color_max)
            assert colors is not None  # color_attribute is not None
            pcd.colors = o3d.utility.Vector3dVector(colors)
        return pcd

    def write_ply(
        self,
        path: str | Path,
        *,
        color_attribute: str | None = "rgb",
        color_max: float = 255.0,
        std_attributes: tuple[str, ...] = (),
        extra_columns: Mapping[str, ArrayLike] | None = None,
    ) -> Path:
        """Write a binary little-endian PLY atomically (temp file, rename) and return its path.

        Vertex properties: ``x y z`` (double) [m]; ``red green blue`` (uchar) from
        ``color_attribute``; every attribute as float columns ``<name>`` or ``<name>_<c>``;
        ``count`` and ``frame_count`` (int); ``label`` (int) if labels were added; for each
        name in ``std_attributes`` its :meth:`attribute_std` as ``<name>_std`` or
        ``<name>_std_<c>``; ``extra_columns``: further (V,) per-voxel columns (float, or int
        for integer arrays) by name.
        """
        path = Path(path)
        cols: list[tuple[str, str, NDArray]] = []
        pts = self.points_m
        for i, axis in enumerate("xyz"):
            cols.append((axis, "<f8", pts[:, i]))
        if color_attribute is not None and color_attribute in self._attr_sum:
            colors = self._colors(color_attribute, color_max)
            assert colors is not None
            rgb = np.rint(colors * 255.0).astype(np.uint8)
            for i, ch in enumerate(("red", "green", "blue")):
                cols.append((ch, "u1", rgb[:, i]))
        for name in self._attr_sum:
            a = self.attribute(name)
            if a.ndim == 1:
                cols.append((name, "<f4", a))
            else:
                cols.extend((f"{name}_{c}", "<f4", a[:, c]) for c in range(a.shape[1]))
        for name in std_attributes:
            sd = self.attribute_std(name)
            if sd.ndim == 1:
                cols.append((f"{name}_std", "<f4", sd))
            else:
                cols.extend((f"{name}_std_{c}", "<f4", sd[:, c]) for c in range(sd.shape[1]))
        for name, values in (extra_columns or {}).items():
            col = np.asarray(values)
            if col.shape != (len(pts),):
                raise ValueError(
                    f"extra column {name!r} must have shape ({len(pts)},), got {col.shape}"
                )
            cols.append((name, "<i4" if col.dtype.kind in "iub" else "<f4", col))
        cols.append(("count", "<i4", self._count))
        cols.append(("frame_count", "<i4", self.frame_counts))
        if len(self._lab_keys):
            cols.append(("label", "<i4", self.labels()))
        names = [c[0] for c in cols]
        if len(set(names)) != len(names):
            raise ValueError(f"PLY property names collide: {names}")
        dtype = np.dtype([(name, fmt) for name, fmt, _ in cols])
        rec = np.empty(len(pts), dtype=dtype)
        for name, _, values in cols:
            rec[name] = values
        ply_type = {"<f8": "double", "<f4": "float", "u1": "uchar", "<i4": "int"}
        header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(pts)}"]
        header += [f"property {ply_type[fmt]} {name}" for name, fmt, _ in cols]
        header.append("end_header")
        blob = ("\n".join(header) + "\n").encode("ascii") + rec.tobytes()
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(blob)
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        return path
