"""Information-gain families (Delmerico et al. 2018) on hand-made 1 m occupancy grids: each
family ranks two candidate views the way its formula says, with the exact numbers.

The grid: one scan from (0.5, 0.5, 0.5) to the endpoint (3.5, 0.5, 0.5) along +x, so voxels
x = 0, 1, 2 of row y = 0 got one miss (p = 0.4), voxel x = 3 one hit (p = 0.7); everything
else is unknown (p = 0.5).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from algorithms.motion.occupancy import OccupancyMap
from algorithms.nbv.bench_steps import GreedyGainStep, open_candidates
from algorithms.nbv.info_gain import (
    GAIN_FAMILIES,
    RayGrid,
    _area_factor_curve,
    cast_rays,
    information_gain,
    view_gain,
)
from algorithms.nbv.strategy import CandidateViews, SensedCloud
from algorithms.nbv.viewpoint import Viewpoint

ONE_RAY = RayGrid(nx=1, ny=1, max_range_m=4.0)
LO, HI = np.full(3, -10.0), np.full(3, 10.0)


def h(p: float) -> float:
    return -(p * math.log(p) + (1 - p) * math.log(1 - p))


def looking(direction: str, origin: tuple[float, float, float]) -> np.ndarray:
    """base_T_cam of a camera at ``origin`` whose optical axis (camera z) is base +x or -x."""
    z = np.array([1.0, 0, 0]) if direction == "+x" else np.array([-1.0, 0, 0])
    y = np.array([0, 0, -1.0])
    t = np.eye(4)
    t[:3, :3] = np.stack([np.cross(y, z), y, z], axis=1)
    t[:3, 3] = origin
    assert np.linalg.det(t[:3, :3]) == pytest.approx(1.0)
    return t


@pytest.fixture()
def grid() -> OccupancyMap:
    m = OccupancyMap(1.0)
    m.integrate(np.array([[3.5, 0.5, 0.5]]), np.array([0.5, 0.5, 0.5]))
    assert m.probability(np.array([[1.5, 0.5, 0.5]]))[0] == pytest.approx(0.4)
    assert m.probability(np.array([[3.5, 0.5, 0.5]]))[0] == pytest.approx(0.7)
    assert m.probability(np.array([[1.5, 1.5, 0.5]]))[0] == pytest.approx(0.5)
    return m


def gain(family: str, m: OccupancyMap, pose: np.ndarray, proximity_m: float = 2.0) -> float:
    return view_gain(family, m, pose, ONE_RAY, LO, HI, proximity_m)


VIEW_A = looking("+x", (-0.5, 0.5, 0.5))  # along the scanned row: free, free, free, hit
VIEW_B = looking("+x", (-0.5, 1.5, 0.5))  # the row beside it: four unknown voxels
VIEW_C = looking("-x", (5.5, 0.5, 0.5))  # from behind: one unknown voxel, then the hit
VIEW_D = looking("+x", (-0.5, 3.5, 0.5))  # far from the surface: four unknown voxels


def test_the_rays_visit_the_voxels_in_order_and_stop_at_the_first_occupied(
    grid: OccupancyMap,
) -> None:
    r = cast_rays(grid, VIEW_A[:3, 3], VIEW_A[:3, 2][None, :], 4.0, LO, HI)
    xs = r.centres[0, r.valid[0], 0]
    assert xs.tolist() == [0.5, 1.5, 2.5, 3.5]
    assert r.p[0, r.valid[0]] == pytest.approx([0.4, 0.4, 0.4, 0.7])
    assert r.visibility[0, r.valid[0]] == pytest.approx([1.0, 0.6, 0.36, 0.216])
    assert r.ends_occupied.tolist() == [True]


def test_occlusion_aware_sums_visibility_times_entropy(grid: OccupancyMap) -> None:
    a = h(0.4) * (1 + 0.6 + 0.36) + 0.216 * h(0.7)
    b = h(0.5) * (1 + 0.5 + 0.25 + 0.125)
    assert gain("occlusion_aware", grid, VIEW_A) == pytest.approx(a, rel=1e-12)
    assert gain("occlusion_aware", grid, VIEW_B) == pytest.approx(b, rel=1e-12)
    assert a > b  # uncertain free space in front of a surface beats fading unknown space


def test_unobserved_voxel_counts_unknown_voxels(grid: OccupancyMap) -> None:
    assert gain("unobserved_voxel", grid, VIEW_A) == 0.0
    assert gain("unobserved_voxel", grid, VIEW_B) == 4.0


def test_rear_side_families_count_unknown_space_in_front_of_a_hit(grid: OccupancyMap) -> None:
    assert gain("rear_side_voxel", grid, VIEW_C) == 1.0  # voxel x = 4, then the hit
    assert gain("rear_side_voxel", grid, VIEW_B) == 0.0  # unknown, but no surface behind
    assert gain("rear_side_entropy", grid, VIEW_C) == pytest.approx(h(0.5))
    assert gain("rear_side_entropy", grid, VIEW_B) == 0.0


def test_proximity_count_weights_unknown_voxels_by_closeness_to_the_surface(
    grid: OccupancyMap,
) -> None:
    # row y = 1 centres at x = 1.5, 2.5, 3.5 lie sqrt(2.5), sqrt(0.5), 0.5 m from the hit cube
    expected = (2 - math.sqrt(2.5)) + (2 - math.sqrt(0.5)) + (2 - 0.5)
    assert gain("proximity_count", grid, VIEW_B) == pytest.approx(expected, rel=1e-12)
    assert gain("proximity_count", grid, VIEW_D) == 0.0


def test_average_entropy_is_entropy_per_traversed_voxel(grid: OccupancyMap) -> None:
    a = (3 * h(0.4) + h(0.7)) / 4
    assert gain("average_entropy", grid, VIEW_A) == pytest.approx(a, rel=1e-12)
    assert gain("average_entropy", grid, VIEW_B) == pytest.approx(h(0.5), rel=1e-12)
    assert gain("average_entropy", grid, VIEW_B) > a


def test_area_factor_prefers_the_desired_share_of_rays_on_the_surface(grid: OccupancyMap) -> None:
    # only row y = 0 counts; one ray of five hits the surface from free space: share 0.2,
    # Vasquez-Gomez's optimum; all five on the surface: share 1, gain 0
    lo, hi = np.zeros(3), np.array([4.0, 1.0, 1.0])
    origin = np.array([-0.5, 0.5, 0.5])
    away = [
        np.array([0.0, 0.0, 1.0]),
        np.array([0.0, 0.0, -1.0]),
        np.array([-1.0, 0, 0]),
        np.array([0.0, -1.0, 0.0]),
    ]
    one_on = np.array([[1.0, 0, 0], *away])
    all_on = np.tile([1.0, 0, 0], (5, 1))
    g_one = information_gain("area_factor", cast_rays(grid, origin, one_on, 4.0, lo, hi), grid, 0.3)
    g_all = information_gain("area_factor", cast_rays(grid, origin, all_on, 4.0, lo, hi), grid, 0.3)
    assert g_one == pytest.approx(1.0)
    assert g_all == pytest.approx(0.0)


def test_the_area_factor_curve_peaks_at_its_desired_share() -> None:
    for a in (0.2, 0.8):
        assert _area_factor_curve(0.0, a) == 0.0
        assert _area_factor_curve(a, a) == pytest.approx(1.0)
        assert _area_factor_curve(1.0, a) == pytest.approx(0.0, abs=1e-12)
        xs = np.linspace(0, 1, 201)
        ys = np.array([_area_factor_curve(x, a) for x in xs])
        assert np.all(np.abs(np.diff(ys)) <= 1.5 / min(a, 1 - a) * 0.005 + 1e-12)  # slope <= 1.5/a
        assert xs[np.argmax(ys)] == pytest.approx(a)


def test_unknown_family_is_a_clear_error(grid: OccupancyMap) -> None:
    with pytest.raises(ValueError, match="allowed"):
        gain("entropy_of_everything", grid, VIEW_A)
    assert len(GAIN_FAMILIES) == 7


def _vp(pose: np.ndarray) -> Viewpoint:
    return Viewpoint(pose, "nbv", pose[:3, 3] + pose[:3, 2])


def test_the_greedy_step_picks_the_best_view_and_the_motion_cost_can_overrule_it(
    grid: OccupancyMap,
) -> None:
    views = (_vp(VIEW_A), _vp(VIEW_B))
    near_b = np.zeros((1, 6))
    far_a = np.full((1, 6), 1.0)
    cand = CandidateViews(views, (far_a, near_b))
    sensed = SensedCloud(
        np.array([[3.5, 0.5, 0.5]] * 60) + np.linspace(0, 0.5, 60)[:, None],
        0.5,
        1,
        occupancy=grid,
        joint_state_rad=np.zeros(6),
        candidates=cand,
    )
    rng = np.random.default_rng(0)
    # inside the sensed box + 5 m margin both rows count: occlusion-aware prefers A
    plain = GreedyGainStep("oa", "occlusion_aware", rays=ONE_RAY, roi_margin_m=5.0)
    assert plain.propose(sensed, rng).viewpoints[0] == views[0]
    # A is sqrt(6) rad away, B 0 rad: with λ = 0.1 /rad, A's utility 1 - 0.245 < B's 0.896
    mc = GreedyGainStep("oa_mc", "occlusion_aware", 0.1, rays=ONE_RAY, roi_margin_m=5.0)
    assert mc.propose(sensed, rng).viewpoints[0] == views[1]
    visited = SensedCloud(
        sensed.points_m,
        0.5,
        1,
        occupancy=grid,
        joint_state_rad=np.zeros(6),
        candidates=cand,
        visited_base_T_cam=(VIEW_A,),
    )
    assert open_candidates(visited, "oa").tolist() == [1]


def test_the_traversal_enters_every_voxel_a_dense_sampling_of_the_ray_meets() -> None:
    """Brute force: 2000 samples per voxel along random rays give the voxels in order; the
    exact traversal holds exactly those (a voxel clipped by less than 1/2000 of an edge may
    be missed by the samples only), each one a face neighbour of the one before."""
    from algorithms.motion._voxel_traversal import traverse_voxels
    from algorithms.nbv.info_gain import max_voxels_per_ray

    rng = np.random.default_rng(3)
    v, reach = 0.02, 0.5
    origin = rng.uniform(-0.1, 0.1, 3)
    dirs = rng.normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    origins = np.repeat(origin[None, :], len(dirs), axis=0)
    centres, count = traverse_voxels(
        origins, dirs, v, np.full(len(dirs), reach), max_voxels_per_ray(v, reach)
    )
    t = np.arange(0.5, reach / v * 2000) * (v / 2000)
    start = np.floor(origin / v).astype(np.int64)
    for r in range(len(dirs)):
        exact = np.floor(centres[r, : count[r]] / v).astype(np.int64)
        assert np.all(np.abs(np.diff(np.vstack([start, exact]), axis=0)).sum(axis=1) == 1)
        sampled = np.floor((origin + t[:, None] * dirs[r]) / v).astype(np.int64)
        keep = np.ones(len(sampled), dtype=bool)
        keep[1:] = np.any(sampled[1:] != sampled[:-1], axis=1)
        sampled = sampled[keep]
        sampled = sampled[np.any(sampled != start, axis=1)]
        seen = {tuple(x) for x in sampled}
        assert seen <= {tuple(x) for x in exact}
        assert len(exact) - len(sampled) <= 1  # the samples may miss a corner voxel at most
        pos = [next(i for i, e in enumerate(exact) if np.array_equal(e, x)) for x in sampled]
        assert pos == sorted(pos)  # in the ray's order


def _scanned_blob() -> tuple[OccupancyMap, np.ndarray, np.ndarray, np.ndarray]:
    """A 2 cm map of a noisy ellipsoid "plant" scanned from four sides (free space carved,
    hits on its surface, unknown behind it), the plant's box, and 40 cameras on a view
    sphere about it looking at its centre."""
    from algorithms.nbv.bench_steps import view_sphere_candidates

    rng = np.random.default_rng(5)
    centre = np.array([0.6, 0.05, 0.25])
    u = rng.normal(size=(6000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    surface = centre + u * np.array([0.12, 0.09, 0.16]) * rng.uniform(0.9, 1.1, (6000, 1))
    m = OccupancyMap(0.02)
    for az in (0.0, 1.3, 2.9, 4.4):
        origin = centre + 0.55 * np.array([np.cos(az), np.sin(az), 0.6])
        facing = (surface - centre) @ (origin - centre) > 0
        m.integrate(surface[facing], origin)
    views = view_sphere_candidates(centre, 0.5, 40)
    poses = np.array([vp.pose for vp in views])
    return m, surface.min(axis=0) - 0.05, surface.max(axis=0) + 0.05, poses


def test_the_compiled_gains_match_the_numpy_reference_on_a_scanned_map() -> None:
    """Every family, the compiled one-walk kernel against the numpy reference (cast_rays +
    information_gains) on the same rays: the counting families (unobserved and rear-side
    voxels, the area factor's ray shares) exactly; the float families to a relative 1e-12
    (the same products and sums, but p and h(p) by libm against numpy's exp/log, and the
    sums in another order: a few ulp per term over some 10^4 terms)."""
    from algorithms.nbv.info_gain import view_gain_table

    m, lo, hi, poses = _scanned_blob()
    assert 100 < m.n_occupied < m.n_known
    rays = RayGrid(nx=12, ny=8)
    fast = view_gain_table(GAIN_FAMILIES, m, poses, rays, lo, hi, 0.06)
    ref = view_gain_table(GAIN_FAMILIES, m, poses, rays, lo, hi, 0.06, method="numpy")
    for family in ("unobserved_voxel", "rear_side_voxel", "area_factor"):
        np.testing.assert_array_equal(fast[family], ref[family], err_msg=family)
    for family in ("occlusion_aware", "rear_side_entropy", "proximity_count", "average_entropy"):
        np.testing.assert_allclose(fast[family], ref[family], rtol=1e-12, err_msg=family)
    for family in GAIN_FAMILIES:  # the views differ: the comparison is not between zeros
        assert np.ptp(ref[family]) > 0, family
    assert fast["rear_side_voxel"].max() > 0 and fast["proximity_count"].max() > 0


def test_the_near_surface_distance_field_is_the_exact_cube_distance() -> None:
    """The dense dilation of the gain kernel against the map's exact distance query
    (k-d tree + cube test) at every voxel centre of a window: equal below d_max (to
    rounding: both are v · ‖max(|Δi| − ½, 0)‖, one from integer offsets), inf beyond."""
    from algorithms.nbv._gain_kernels import near_surface_distance

    m, lo, hi, _ = _scanned_blob()
    w_lo = np.floor(lo / m.voxel_m).astype(np.int64)
    shape = np.floor(hi / m.voxel_m).astype(np.int64) - w_lo + 1
    field = near_surface_distance(m.occupied_voxels() - w_lo, shape, m.voxel_m, 0.06)
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
    exact = m.distance_to_occupied(m.voxel_center(idx + w_lo))
    near = exact < 0.06 - 1e-12
    np.testing.assert_allclose(field.reshape(-1)[near], exact[near], rtol=1e-12, atol=1e-15)
    assert np.all(np.isinf(field.reshape(-1)[exact >= 0.06 + 1e-12]))
    assert near.sum() > 1000 and np.count_nonzero(field == 0) == m.n_occupied


def test_the_dense_window_is_the_log_odds_of_every_voxel_in_it(grid: OccupancyMap) -> None:
    values, known = grid.dense_window(np.array([-1, -1, 0]), (6, 3, 1))
    idx = np.stack(np.meshgrid(np.arange(6), np.arange(3), [0], indexing="ij"), -1)
    lo_ref, known_ref = grid.log_odds(grid.voxel_center(idx.reshape(-1, 3) + np.array([-1, -1, 0])))
    np.testing.assert_array_equal(values.reshape(-1), lo_ref)
    np.testing.assert_array_equal(known.reshape(-1), known_ref)
    assert known.sum() == 4


def test_the_compiled_gains_repeat_and_fall_back_to_the_reference(monkeypatch) -> None:
    """The compiled table twice: bit-equal (one code path). With the window limit at one cell
    the table comes from the numpy reference: equal to ``method="numpy"`` bit for bit."""
    from algorithms.nbv import info_gain
    from algorithms.nbv.info_gain import view_gain_table

    m, lo, hi, poses = _scanned_blob()
    rays = RayGrid(nx=6, ny=4)
    a = view_gain_table(GAIN_FAMILIES, m, poses[:8], rays, lo, hi, 0.06)
    b = view_gain_table(GAIN_FAMILIES, m, poses[:8], rays, lo, hi, 0.06)
    ref = view_gain_table(GAIN_FAMILIES, m, poses[:8], rays, lo, hi, 0.06, method="numpy")
    monkeypatch.setattr(info_gain, "MAX_WINDOW_CELLS", 1)
    fallback = view_gain_table(GAIN_FAMILIES, m, poses[:8], rays, lo, hi, 0.06)
    for f in GAIN_FAMILIES:
        np.testing.assert_array_equal(a[f], b[f])
        np.testing.assert_array_equal(fallback[f], ref[f])
    with pytest.raises(ValueError, match="allowed"):
        view_gain_table(("occlusion_aware",), m, poses[:1], rays, lo, hi, 0.06, method="gpu")
