"""Coverage, the seed's eq. (5), on a common voxel grid."""

from __future__ import annotations

import numpy as np
import pytest

from algorithms.metrics.coverage import CumulativeCoverage, coverage, per_label_coverage


def leaf(n: int, seed: int, x0: float = 0.0) -> np.ndarray:
    """n random samples of a curved 0.1 m × 0.06 m leaf-like sheet [m]."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.0, 0.1, n)
    v = rng.uniform(-0.03, 0.03, n)
    return np.column_stack([u + x0, v, 0.2 + 0.3 * v * v + 0.1 * u * u])


def brute_force_coverage(fused: np.ndarray, gt: np.ndarray, voxel: float) -> float:
    g = {tuple(np.floor(p / voxel).astype(int)) for p in gt}
    f = {tuple(np.floor(p / voxel).astype(int)) for p in fused}
    return len(g & f) / len(g)


def test_identical_clouds_give_one() -> None:
    gt = leaf(5000, 0)
    res = coverage(gt, gt)
    assert res.coverage == 1.0 and res.plain_ratio == 1.0 and res.n_fused_outside == 0
    assert res.voxel_m == 0.005


def test_half_a_cloud_gives_half() -> None:
    # GT points at the centres of a 40 × 20 grid of 5 mm voxels; fused keeps the first 20 columns
    i, j = np.meshgrid(np.arange(40), np.arange(20), indexing="ij")
    gt = np.column_stack(
        [(i.ravel() + 0.5) * 0.005, (j.ravel() + 0.5) * 0.005, np.full(i.size, 0.0025)]
    )
    half = gt[gt[:, 0] < 0.1]
    res = coverage(half, gt)
    assert res.n_gt_voxels == 800 and res.n_covered_gt_voxels == 400
    assert res.coverage == 0.5 and res.plain_ratio == 0.5
    # and on a random surface, half the leaf by area covers about half the voxels
    sheet = leaf(20000, 1)
    cut = coverage(sheet[sheet[:, 0] < 0.05], sheet)
    assert cut.coverage == pytest.approx(0.5, abs=0.03)


def test_far_noise_does_not_raise_coverage_but_raises_the_plain_ratio() -> None:
    gt = leaf(20000, 2)
    seen = leaf(4000, 3)  # a sparser scan of the same leaf
    rng = np.random.default_rng(4)
    noise = rng.uniform(1.0, 2.0, (3000, 3))  # flying pixels a metre away
    clean = coverage(seen, gt)
    noisy = coverage(np.concatenate([seen, noise]), gt)
    assert noisy.coverage == clean.coverage
    assert noisy.n_covered_gt_voxels == clean.n_covered_gt_voxels
    assert noisy.plain_ratio > clean.plain_ratio
    assert (
        noisy.n_fused_outside - clean.n_fused_outside == noisy.n_fused_voxels - clean.n_fused_voxels
    )
    assert noisy.precision < clean.precision


@pytest.mark.parametrize("voxel", [0.005, 0.002])
def test_coverage_matches_brute_force_sets(voxel: float) -> None:
    gt = leaf(8000, 5)
    fused = np.concatenate([leaf(1500, 6), leaf(500, 7, x0=0.3)])
    res = coverage(fused, gt, voxel_m=voxel)
    assert res.coverage == pytest.approx(brute_force_coverage(fused, gt, voxel), abs=0)
    # a coarser grid makes a sparse scan look more complete
    assert coverage(fused, gt, voxel_m=0.005).coverage > coverage(fused, gt, voxel_m=0.002).coverage


@pytest.mark.parametrize("voxel", [0.005, 0.002])
def test_cumulative_coverage_is_the_coverage_of_the_union_so_far(voxel: float) -> None:
    gt = leaf(8000, 5)
    views = [leaf(300, 10 + i) for i in range(5)] + [np.zeros((0, 3)), leaf(200, 20, x0=0.3)]
    running = CumulativeCoverage(gt, voxel)
    assert running.coverage == 0.0
    got = [running.add(v) for v in views]
    for n in range(1, len(views) + 1):
        union = np.concatenate(views[:n])
        assert got[n - 1] == brute_force_coverage(union, gt, voxel)
        assert got[n - 1] == coverage(union, gt, voxel_m=voxel).coverage
    assert np.all(np.diff(got) >= 0) and got[-1] > got[0]
    assert got[-2] == got[-1]  # the far sheet off the leaf adds nothing
    with pytest.raises(ValueError, match="empty"):
        CumulativeCoverage(np.zeros((0, 3)), voxel)


def test_common_origin_and_tolerance() -> None:
    gt = leaf(6000, 8)
    gt[:, 2] = 0.2025  # a flat sheet in the middle of one voxel layer
    shifted = gt + np.array([0.0, 0.0, 0.005])  # one voxel off along its normal
    assert coverage(shifted, gt).coverage == 0.0
    assert coverage(shifted, gt, tolerance_voxels=1).coverage == 1.0
    assert coverage(shifted, gt, tolerance_voxels=1).n_fused_outside == 0
    assert coverage(shifted + np.array([0.0, 0.0, 0.005]), gt, tolerance_voxels=1).coverage == 0.0
    # moving the grid origin moves both clouds' voxels together
    o = coverage(leaf(2000, 9), gt, origin_m=(0.0021, -0.0013, 0.0007))
    assert o.coverage == pytest.approx(
        brute_force_coverage(
            leaf(2000, 9) - [0.0021, -0.0013, 0.0007], gt - [0.0021, -0.0013, 0.0007], 0.005
        ),
        abs=0,
    )


def test_per_leaf_coverage() -> None:
    a, b = leaf(6000, 10), leaf(6000, 11, x0=0.2)
    gt = np.concatenate([a, b])
    labels = np.repeat([3, 7], [len(a), len(b)])
    fused = np.concatenate([a, b[b[:, 0] < 0.25]])
    out = per_label_coverage(fused, gt, labels)
    assert list(out) == [3, 7]
    assert out[3].coverage == 1.0
    assert out[7].coverage == pytest.approx(0.5, abs=0.04)
    assert out[7].n_gt_voxels == coverage(b, b).n_gt_voxels


def test_bad_inputs_raise_clear_errors() -> None:
    gt = leaf(100, 12)
    with pytest.raises(ValueError, match="empty"):
        coverage(gt, np.empty((0, 3)))
    with pytest.raises(ValueError, match="voxel_m"):
        coverage(gt, gt, voxel_m=-1.0)
    with pytest.raises(ValueError, match="tolerance_voxels"):
        coverage(gt, gt, tolerance_voxels=-1)
    with pytest.raises(ValueError, match="gt_labels"):
        per_label_coverage(gt, gt, np.zeros(99, dtype=int))
    assert coverage(np.empty((0, 3)), gt).coverage == 0.0


def tilted_leaf(n: int, seed: int) -> np.ndarray:
    """:func:`leaf` turned 25°, 35°, 10° about x, y, z, so it cuts the grid's faces
    obliquely (flat in one voxel layer, it would graze none)."""
    from scipy.spatial.transform import Rotation

    return leaf(n, seed) @ Rotation.from_euler("xyz", [25, 35, 10], degrees=True).as_matrix().T


def _fuse_2mm(points: np.ndarray) -> np.ndarray:
    """The acquisition's fusion of one perfect frame: one centroid per 2 mm voxel."""
    from algorithms.fusion.voxel import FusedCloud

    fused = FusedCloud(0.002)
    fused.add_frame(points)
    return fused.points_m


def test_a_perfectly_observed_surface_covers_one_under_the_seeds_filter() -> None:
    """Seed §2.4.1: both clouds through the same voxel-grid filter, then counted. A surface
    observed perfectly (the fusion of its own dense samples) covers exactly 1; counted against
    the dense samples instead, the 5 mm voxels the surface only grazes are lost."""
    gt = tilted_leaf(200_000, 20)
    fused = _fuse_2mm(gt)
    seed = coverage(fused, gt, voxel_m=0.005, filter_voxel_m=0.002)
    dense = coverage(fused, gt, voxel_m=0.005)
    assert seed.coverage == 1.0 and seed.n_fused_outside == 0
    assert dense.coverage < 0.92  # the discretisation loss of the dense reading (0.895)
    assert seed.n_gt_voxels < dense.n_gt_voxels
    # the filter changes nothing on a cloud that already is one centroid per 2 mm voxel
    assert (
        coverage(fused, gt, voxel_m=0.005, filter_voxel_m=0.002).n_fused_voxels
        == coverage(fused, gt, voxel_m=0.005).n_fused_voxels
    )
    # an independent perfect scan of the same surface (other samples): ~1, not exactly
    other = coverage(_fuse_2mm(tilted_leaf(200_000, 21)), gt, voxel_m=0.005, filter_voxel_m=0.002)
    assert other.coverage > 0.99
    # and on random grid origins too, the perfect observation stays at 1
    for origin in np.random.default_rng(22).uniform(0.0, 0.005, (4, 3)):
        assert (
            coverage(fused, gt, voxel_m=0.005, origin_m=origin, filter_voxel_m=0.002).coverage
            == 1.0
        )


def test_seed_filter_matches_brute_force_centroids() -> None:
    """The filtered coverage against plain Python: group by floor(p / 2 mm), average, count the
    centroids' 5 mm voxels as sets."""
    gt = tilted_leaf(30_000, 23)
    fused = tilted_leaf(3_000, 24)

    def centroids(p: np.ndarray, v: float) -> np.ndarray:
        groups: dict[tuple[int, ...], list[np.ndarray]] = {}
        for x in p:
            groups.setdefault(tuple(np.floor(x / v).astype(int)), []).append(x)
        return np.array([np.mean(g, axis=0) for g in groups.values()])

    want = brute_force_coverage(centroids(fused, 0.002), centroids(gt, 0.002), 0.005)
    got = coverage(fused, gt, voxel_m=0.005, filter_voxel_m=0.002).coverage
    assert got == pytest.approx(want, abs=1e-12)
    assert got != coverage(fused, gt, voxel_m=0.005).coverage
