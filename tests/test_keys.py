"""Sorted unique int64 keys and lookups in them (``algorithms.keys``), against numpy's own."""

from __future__ import annotations

import numpy as np

from algorithms.keys import find_keys, sorted_unique


def test_sorted_unique_is_numpys_unique() -> None:
    keys = np.random.default_rng(0).integers(-(2**40), 2**40, size=5000) // 7
    keys = np.concatenate([keys, keys[:1000]])  # repeats
    assert np.array_equal(sorted_unique(keys), np.unique(keys))
    assert sorted_unique(np.zeros(0, np.int64)).size == 0


def test_find_keys_is_isin_and_the_positions_index_the_found_keys() -> None:
    rng = np.random.default_rng(1)
    table = sorted_unique(rng.integers(0, 10_000, size=3000))
    queries = rng.integers(-50, 10_050, size=4000)  # below, inside and above the table
    at, found = find_keys(table, queries)
    assert np.array_equal(found, np.isin(queries, table))
    assert np.array_equal(table[at[found]], queries[found])
    assert at.shape == found.shape == queries.shape
    at0, found0 = find_keys(np.zeros(0, np.int64), queries)
    assert not found0.any() and at0.shape == queries.shape
