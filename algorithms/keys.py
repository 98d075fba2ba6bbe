"""Sorted unique int64 keys by one sort (packed voxel keys, indices), and lookups in them.

numpy 2's ``np.unique`` of integers goes through a hash table and then sorts; on packed voxel
keys (whose low bits vary little) it is 10-20× slower than sorting once and keeping each run's
first element, which gives exactly the same array (sorted ascending, each value once).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def sorted_unique(keys: ArrayLike) -> NDArray[np.int64]:
    """The distinct values of the int64 ``keys`` (any shape, flattened), ascending: equal to
    ``np.unique(keys)``."""
    s = np.sort(np.asarray(keys, dtype=np.int64).ravel())
    if s.size == 0:
        return s
    keep = np.empty(s.shape[0], dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]


def find_keys(
    sorted_keys: NDArray[np.int64], queries: ArrayLike
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Where each of the int64 ``queries`` (any order) lies in the ascending unique
    ``sorted_keys`` (:func:`sorted_unique`): ``(positions, found)``, both shaped like
    ``queries``; ``positions`` is clipped to the array and means something only where
    ``found`` (binary search: no sort of the queries)."""
    q = np.asarray(queries, dtype=np.int64)
    if len(sorted_keys) == 0:
        return np.zeros(q.shape, dtype=np.int64), np.zeros(q.shape, dtype=bool)
    at = np.minimum(np.searchsorted(sorted_keys, q), len(sorted_keys) - 1)
    return at, sorted_keys[at] == q
