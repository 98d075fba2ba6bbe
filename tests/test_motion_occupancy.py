"""Occupancy map: marking, free-space carving, log-odds, inflation and exact sphere queries."""

from __future__ import annotations

import numpy as np
import pytest

from algorithms.motion import FREE, OCCUPIED, UNKNOWN, OccupancyMap


def _cube_distance_brute(points: np.ndarray, centres: np.ndarray, voxel: float) -> np.ndarray:
    gap = np.maximum(np.abs(points[:, None, :] - centres[None, :, :]) - voxel / 2, 0.0)
    return np.sqrt((gap**2).sum(-1)).min(axis=1)


def _grid(n: int, voxel: float) -> np.ndarray:
    g = np.stack(np.meshgrid(*[np.arange(-n, n + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return (g + 0.5) * voxel


def test_marks_exactly_the_endpoint_voxels() -> None:
    m = OccupancyMap(0.1)
    cloud = np.array(
        [
            [0.05, 0.05, 0.05],
            [0.01, 0.09, 0.02],  # both in voxel (0, 0, 0)
            [0.26, -0.01, 0.31],  # voxel (2, -1, 3)
            [-0.15, 0.0, 0.999],
        ]
    )  # voxel (-2, 0, 9)
    m.integrate(cloud, None, carve_free=False)
    assert {tuple(v) for v in m.occupied_voxels()} == {(0, 0, 0), (2, -1, 3), (-2, 0, 9)}
    assert m.n_known == m.n_occupied == 3
    q = np.array(
        [
            [0.0, 0.0, 0.0],
            [0.0999, 0.0999, 0.0999],
            [0.1, 0.05, 0.05],
            [0.25, -0.05, 0.35],
            [-0.2, 0.0, 0.95],
            [-0.2001, 0.0, 0.95],
        ]
    )
    np.testing.assert_array_equal(m.is_occupied(q), [True, True, False, True, True, False])
    np.testing.assert_array_equal(
        m.state(q), [OCCUPIED, OCCUPIED, UNKNOWN, OCCUPIED, OCCUPIED, UNKNOWN]
    )
    np.testing.assert_allclose(m.occupied_centers(), (m.occupied_voxels() + 0.5) * 0.1)


def test_free_space_carving_axis_and_diagonal() -> None:
    m = OccupancyMap(0.1)
    m.integrate(np.array([[0.55, 0.05, 0.05]]), np.array([0.05, 0.05, 0.05]))
    q = (np.array([[i, 0, 0] for i in range(7)]) + 0.5) * 0.1
    np.testing.assert_array_equal(m.state(q), [FREE] * 5 + [OCCUPIED, UNKNOWN])
    # A 2-D diagonal, traced by hand: the line y = 0.5 + (2/3)(x - 0.5) crosses x = 1
    # (y = 0.83), y = 1 (x = 1.25), x = 2 (y = 1.5), y = 2 (x = 2.75), x = 3 (y = 2.17).
    d = OccupancyMap(1.0)
    d.integrate(np.array([[3.5, 2.5, 0.5]]), np.array([0.5, 0.5, 0.5]))
    free = {(0, 0, 0), (1, 0, 0), (1, 1, 0), (2, 1, 0), (2, 2, 0)}
    centres = d.voxel_center(np.array(sorted(free)))
    assert np.all(d.state(centres) == FREE)
    assert d.n_known == 6
    assert d.occupied_voxels().tolist() == [[3, 2, 0]]


def test_traversal_is_connected_for_random_rays() -> None:
    rng = np.random.default_rng(0)
    m = OccupancyMap(0.05)
    origin = np.array([0.013, -0.021, 0.4])
    ends = origin + rng.uniform(-1.0, 1.0, (300, 3))
    keys = m._traverse(origin, ends, np.ones(300, dtype=bool))
    # Every ray visits |di| + |dj| + |dk| + 1 voxels, the last being its end voxel.
    i0 = np.floor(origin / 0.05).astype(int)
    i1 = np.floor(ends / 0.05).astype(int)
    assert keys.shape[0] == int(np.abs(i1 - i0).sum() + 300)
    assert np.all(np.isin(m._pack(i1), keys))


def test_log_odds_updates_and_hit_wins_within_a_scan() -> None:
    m = OccupancyMap(0.1)
    origin = np.array([0.05, 0.05, 0.05])
    target = np.array([[0.35, 0.05, 0.05]])  # voxel (3, 0, 0)
    m.integrate(target, origin)
    # One scan: a ray ending in (3,0,0) and a longer ray through it; the hit wins.
    m2 = OccupancyMap(0.1)
    m2.integrate(np.array([[0.35, 0.05, 0.05], [0.75, 0.05, 0.05]]), origin)
    assert m2.state(target)[0] == OCCUPIED
    # Later scans that pass through it lower it by logit(0.4) = -0.405 each: after one hit
    # (+0.847) two misses leave +0.036 (occupied), three give -0.37 (free).
    through = np.array([[0.75, 0.05, 0.05]])
    for expected in (OCCUPIED, OCCUPIED, FREE):
        m.integrate(through, origin)
        assert m.state(target)[0] == expected
    # Clamping: 50 hits saturate at logit(0.971) = 3.51 (not 42.4), so 8 misses leave 0.27
    # and the 9th frees the voxel.
    c = OccupancyMap(0.1)
    for _ in range(50):
        c.integrate(target, origin)
    for _ in range(8):
        c.integrate(through, origin)
    assert c.state(target)[0] == OCCUPIED
    c.integrate(through, origin)
    assert c.state(target)[0] == FREE


def test_max_range_truncates_rays() -> None:
    m = OccupancyMap(0.1)
    m.integrate(np.array([[0.95, 0.05, 0.05]]), np.array([0.05, 0.05, 0.05]), max_range_m=0.5)
    q = (np.array([[i, 0, 0] for i in range(10)]) + 0.5) * 0.1
    np.testing.assert_array_equal(m.state(q), [FREE] * 6 + [UNKNOWN] * 4)
    assert m.n_occupied == 0


@pytest.mark.parametrize(("radius_voxels", "expected"), [(0.0, 1), (1.0, 27), (2.0, 81)])
def test_inflation_grows_by_the_right_number_of_voxels(radius_voxels: float, expected: int) -> None:
    # Voxel centres within r of the unit cube: r = 1 voxel gives the 3x3x3 block; r = 2 adds
    # the 6 x 9 face-adjacent centres at distance 1.5 to 1.66 voxels (edge ones are at 2.12).
    v = 0.02
    m = OccupancyMap(v, inflation_radius_m=radius_voxels * v)
    m.integrate(np.array([[0.01, 0.01, 0.01]]), None, carve_free=False)
    assert int(m.is_occupied(_grid(4, v)).sum()) == expected


@pytest.mark.parametrize("grid_cells", [1 << 26, 1])
def test_distance_and_sphere_queries_match_brute_force(grid_cells: int, monkeypatch) -> None:
    """Both sphere tests (the compiled one over a dense grid of the occupied voxels and, with
    a 1-cell limit, the k-d tree) against brute force over every occupied cube."""
    from algorithms.motion import occupancy

    monkeypatch.setattr(occupancy, "_SPHERE_GRID_MAX_CELLS", grid_cells)
    rng = np.random.default_rng(4)
    v = 0.05
    m = OccupancyMap(v, inflation_radius_m=0.03)
    m.integrate(rng.uniform(-0.4, 0.4, (300, 3)), np.array([1.0, 0.0, 0.0]))
    centres = m.occupied_centers()
    q = rng.uniform(-0.6, 0.6, (800, 3))
    exact = _cube_distance_brute(q, centres, v)
    np.testing.assert_allclose(m.distance_to_occupied(q), exact, atol=1e-12)
    radii = rng.uniform(0.0, 0.1, 800)
    np.testing.assert_array_equal(m.spheres_in_collision(q, radii), exact <= radii + 0.03)
    assert m.any_collision(q, radii) == bool(np.any(exact <= radii + 0.03))
    clear = exact > radii + 0.03
    assert not m.any_collision(q[clear], radii[clear]) and 0 < clear.sum() < len(q)
    for s in np.flatnonzero(~clear)[:50]:  # one sphere that touches among clear ones
        assert m.any_collision(np.vstack([q[clear][:20], q[s]]), np.r_[radii[clear][:20], radii[s]])
    far = np.array([[5.0, 5.0, 5.0]])
    assert not m.any_collision(far, 0.1)
    assert OccupancyMap(v).distance_to_occupied(far)[0] == np.inf


def test_capsules_never_miss_and_over_report_at_most_a_quarter_voxel() -> None:
    rng = np.random.default_rng(9)
    v = 0.04
    m = OccupancyMap(v)
    m.integrate(rng.uniform(-0.3, 0.3, (120, 3)), None, carve_free=False)
    centres = m.occupied_centers()
    p0 = rng.uniform(-0.5, 0.5, (100, 3))
    p1 = p0 + rng.uniform(-0.3, 0.3, (100, 3))
    r = rng.uniform(0.0, 0.06, 100)
    got = m.capsules_in_collision(p0, p1, r)
    # Dense samples (<= 0.26 mm apart) give the true axis-to-cubes distance within 0.13 mm.
    t = np.linspace(0.0, 1.0, 2001)
    true_d = np.array(
        [
            _cube_distance_brute(a + t[:, None] * (b - a), centres, v).min()
            for a, b in zip(p0, p1, strict=True)
        ]
    )
    assert np.all(got[true_d <= r - 2e-4])
    assert not np.any(got[true_d > r + v / 4 + 2e-4])
    assert 10 < int(got.sum()) < 90  # both outcomes occur


def test_bad_input_is_rejected() -> None:
    with pytest.raises(ValueError, match="voxel_m"):
        OccupancyMap(0.0)
    with pytest.raises(ValueError, match="inflation_radius_m"):
        OccupancyMap(0.1, inflation_radius_m=-1.0)
    with pytest.raises(ValueError, match="p_hit"):
        OccupancyMap(0.1, p_hit=1.0)
    m = OccupancyMap(0.1)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        m.integrate(np.zeros((4, 2)), np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        m.integrate(np.array([[np.nan, 0.0, 0.0]]), np.zeros(3))
    with pytest.raises(ValueError, match="sensor_origin is None"):
        m.integrate(np.zeros((1, 3)), None)
    with pytest.raises(ValueError, match="radii_m"):
        m.spheres_in_collision(np.zeros((1, 3)), -0.1)
    with pytest.raises(ValueError, match="beyond"):
        m.integrate(np.array([[1e6, 0.0, 0.0]]), None, carve_free=False)


def _random_rays(rng: np.random.Generator, voxel: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """An origin and n ray ends, with the hard cases: ends on voxel faces (a coordinate an
    exact multiple of the voxel), zero-length rays, rays in a coordinate plane or along an
    axis, and rays that stay in the origin's voxel."""
    origin = rng.uniform(-0.5, 0.5, 3)
    ends = origin + rng.uniform(-1.0, 1.0, (n, 3)) * rng.uniform(0.0, 1.0, (n, 1))
    ends[:40] = np.round(ends[:40] / voxel) * voxel
    ends[40:50] = origin
    ends[50:70, 0] = origin[0]
    ends[70:90, 1:] = origin[1:]
    ends[90:100] = origin + rng.uniform(-0.2, 0.2, (10, 3)) * voxel
    return origin, ends


def test_compiled_traversal_visits_exactly_the_numpy_voxels() -> None:
    """The compiled traversal against the vectorised numpy reference on random rays: the same
    multiset of voxel visits (sorted keys equal, ray counts included), and with ``dedupe``
    exactly the set of visited voxels. Integer results of the same IEEE-754 arithmetic:
    compared exactly."""
    rng = np.random.default_rng(7)
    for voxel in (0.02, 0.05, 0.1):
        m = OccupancyMap(voxel)
        for _ in range(5):
            origin, ends = _random_rays(rng, voxel, 2000)
            last = rng.random(ends.shape[0]) < 0.5
            ref = m._traverse_numpy(origin, ends, last)
            got = m._traverse(origin, ends, last)
            np.testing.assert_array_equal(np.sort(got), np.sort(ref))
            once = m._traverse(origin, ends, last, dedupe=True)
            assert once.size == np.unique(once).size
            np.testing.assert_array_equal(np.sort(once), np.unique(ref))


@pytest.mark.parametrize("bitmap_cells", [1 << 22, 1])
def test_compiled_and_numpy_maps_are_identical(bitmap_cells: int, monkeypatch) -> None:
    """Whole scans (carving, max range, repeated scans) fused with either traversal: the same
    voxels, and the same log-odds. The log-odds of a voxel are the clamped sum of the same
    hit/miss increments in the same scan order in both maps (the update code is shared and is
    fed identical key sets), so the float tolerance from the arithmetic is zero. Both ways
    of the compiled path are run: the voxel box deduplicated in a bitmap, and (a 1-cell
    limit) every visit kept and sorted."""
    from algorithms.motion import occupancy

    monkeypatch.setattr(occupancy, "_DEDUPE_MAX_CELLS", bitmap_cells)
    rng = np.random.default_rng(11)
    fast = OccupancyMap(0.03)
    ref = OccupancyMap(0.03, traversal="numpy")
    for _ in range(6):
        origin, ends = _random_rays(rng, 0.03, 1500)
        for m in (fast, ref):
            m.integrate(ends, origin, max_range_m=0.8)
    assert fast.n_known == ref.n_known > 1000
    np.testing.assert_array_equal(fast._keys, ref._keys)
    np.testing.assert_array_equal(fast._logodds, ref._logodds)
    assert 0 < fast.n_occupied == ref.n_occupied < fast.n_known
    with pytest.raises(ValueError, match="traversal"):
        OccupancyMap(0.03, traversal="octree")


def test_state_of_keys_matches_state() -> None:
    rng = np.random.default_rng(3)
    m = OccupancyMap(0.05)
    origin, ends = _random_rays(rng, 0.05, 500)
    m.integrate(ends, origin)
    q = rng.uniform(-1.5, 1.5, (3000, 3))
    np.testing.assert_array_equal(m.state_of_keys(m.keys(q)), m.state(q))
    assert set(np.unique(m.state(q))) == {UNKNOWN, FREE, OCCUPIED}


def test_the_one_traversal_crosses_edges_and_corners_lowest_axis_first() -> None:
    """Hand-made rays on a 1 m grid through a voxel edge and a corner: a tie between axes
    steps the lowest axis first, so the walk stays face-connected; both stopping rules (a
    segment's end voxel, a ray's range) give the voxels traced by hand."""
    from algorithms.motion._voxel_traversal import traverse_keys, traverse_voxels

    m = OccupancyMap(1.0)
    o = np.array([0.5, 0.5, 0.5])
    edge = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (2, 1, 0), (2, 2, 0)]  # along (1, 1, 0)
    corner = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (1, 1, 1), (2, 1, 1), (2, 2, 1), (2, 2, 2)]
    for direction, expected in (((1.0, 1.0, 0.0), edge), ((1.0, 1.0, 1.0), corner)):
        d = np.array(direction) / np.linalg.norm(direction)
        end = np.array(expected[-1]) + 0.5
        keys = traverse_keys(o, end[None, :], np.ones(1, bool), 1.0, 0)
        assert [tuple(x) for x in m._unpack(keys)] == expected
        # the range ends inside the last voxel: between its entry and the next boundary
        reach = np.linalg.norm(end - o)
        centres, count = traverse_voxels(o[None, :], d[None, :], 1.0, np.array([reach]), 16)
        got = np.floor(centres[0, : count[0]]).astype(int)
        assert [tuple(x) for x in got] == expected[1:]


def test_both_stopping_rules_of_the_traversal_visit_the_same_voxels() -> None:
    """Random segments walked as segments (the occupancy map: exactly |Δi| steps an axis)
    and as unit rays cut at their length (the information gain): the same voxels, the
    start voxel aside, wherever the end lies more than 1e-9 m from a voxel face (there the
    two rules legitimately differ: t < range against the end point's floor)."""
    from algorithms.motion._voxel_traversal import traverse_keys, traverse_voxels

    rng = np.random.default_rng(2)
    v = 0.02
    origin = rng.uniform(-0.3, 0.3, 3)
    ends = origin + rng.uniform(-0.6, 0.6, (500, 3))
    frac = ends / v - np.floor(ends / v)
    ends = ends[np.all(np.minimum(frac, 1 - frac) * v > 1e-9, axis=1)]
    length = np.linalg.norm(ends - origin, axis=1)
    dirs = (ends - origin) / length[:, None]
    centres, count = traverse_voxels(
        np.repeat(origin[None, :], len(ends), axis=0), dirs, v, length, 200
    )
    m = OccupancyMap(v)
    for r in range(len(ends)):
        keys = traverse_keys(origin, ends[r : r + 1], np.ones(1, bool), v, 0)
        assert m._unpack(keys)[1:].tolist() == m.voxel_index(centres[r, : count[r]]).tolist()
    assert len(ends) > 450 and count.sum() > 20 * len(ends)


def test_the_compiled_sphere_test_rejects_bad_values() -> None:
    m = OccupancyMap(1.0)
    m.integrate(np.array([[0.5, 0.5, 0.5]]), None, carve_free=False)
    with pytest.raises(ValueError, match="radii_m"):
        m.any_collision(np.zeros((2, 3)), np.array([0.1, -0.1]))
    with pytest.raises(ValueError, match="non-finite"):
        m.any_collision(np.array([[0.5, 0.5, 0.5], [np.nan, 0, 0]]), 0.1)
    assert m.any_collision(np.array([[2.0, 0.5, 0.5]]), 1.0)  # touching counts (exact)
    assert not m.any_collision(np.array([[2.0001, 0.5, 0.5]]), 1.0)
    assert not m.any_collision(np.array([[2.0, 2.0, 0.5]]), 1.4142)  # the edge: √2 away
    assert m.any_collision(np.array([[2.0, 2.0, 0.5]]), 1.4143)


def test_scan_updates_match_a_voxel_by_voxel_reference() -> None:
    """Six scans (carving, max range, re-observed and new voxels) against a dict that adds
    each scan's increments voxel by voxel: the same keys, and the same log-odds bit for bit
    (each voxel gets the same clamped sum of the same increments in the same order)."""
    rng = np.random.default_rng(12)
    m = OccupancyMap(0.03)
    ref: dict[int, float] = {}
    for _ in range(6):
        origin, ends = _random_rays(rng, 0.03, 800)
        m.integrate(ends, origin, max_range_m=0.8)
        rng_m = np.linalg.norm(ends - origin, axis=1)
        far = rng_m > 0.8
        cut = ends.copy()
        cut[far] = origin + (ends[far] - origin) * (0.8 / rng_m[far])[:, None]
        hits = set(m._pack(m.voxel_index(cut[~far])).tolist())
        free = set(m._traverse_numpy(origin, cut, far).tolist()) - hits
        for keys, inc in ((hits, m._l_hit), (free, m._l_miss)):
            for k in keys:
                ref[k] = min(max(ref.get(k, 0.0) + inc, m._l_min), m._l_max)
    assert m._keys.tolist() == sorted(ref)
    assert m._logodds.tolist() == [ref[k] for k in sorted(ref)]
    assert 0 < m.n_occupied < m.n_known
