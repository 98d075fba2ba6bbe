"""Statistical outlier removal (algorithms.fusion.outliers) against brute force and hand-made
clouds: a 2 mm grid on a leaf-sized square with a few stray points in mid-air; the same grid
with a one-voxel-wide stem, which the relative threshold alone removes and the chain floor
keeps."""

from __future__ import annotations

import numpy as np
import pytest

from algorithms.fusion.outliers import (
    chain_mean_neighbour_distance,
    mean_neighbour_distance,
    statistical_inlier_mask,
)


def grid_with_strays() -> tuple[np.ndarray, int]:
    """A 40 × 40 grid at 2 mm spacing in the plane z = 0.5 m, then 5 lone points 10-30 mm off
    it (as a mixed pixel floats off a leaf). Returns the points and the grid's size."""
    g = np.arange(40) * 0.002
    xx, yy = np.meshgrid(g, g)
    grid = np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, 0.5)], axis=1)
    strays = np.array(
        [
            [0.02, 0.02, 0.53],
            [0.05, 0.01, 0.52],
            [0.09, 0.09, 0.51],  # beyond the grid's corner
            [0.04, 0.07, 0.475],
            [-0.01, 0.03, 0.5],  # in the plane, 10 mm off the grid's edge
        ]
    )
    return np.vstack([grid, strays]), len(grid)


def test_mean_neighbour_distance_is_the_brute_force_one() -> None:
    rng = np.random.default_rng(3)
    p = rng.uniform(0.0, 0.05, size=(200, 3))
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    np.fill_diagonal(d, np.inf)
    brute = np.sort(d, axis=1)[:, :7].mean(axis=1)
    np.testing.assert_allclose(mean_neighbour_distance(p, 7), brute, rtol=1e-12)
    # fewer points than k + 1: all the others
    few = np.sort(d[:4, :4], axis=1)[:, :3].mean(axis=1)
    np.testing.assert_allclose(mean_neighbour_distance(p[:4], 10), few)
    assert np.isnan(mean_neighbour_distance(p[:1], 3)).all()


def test_strays_go_and_the_whole_grid_stays_edges_and_corners_included() -> None:
    pts, n_grid = grid_with_strays()
    keep = statistical_inlier_mask(pts, 20, 2.0)
    assert keep[:n_grid].all()  # a corner's 20 neighbours lie within 5.7 mm, the strays' not
    assert not keep[n_grid:].any()
    # the statistic by hand: the strays' mean distances are well above the cloud's mean + 2σ
    d = mean_neighbour_distance(pts, 20)
    assert d[n_grid:].min() > d.mean() + 2 * d.std() > d[:n_grid].max()


def test_too_few_points_are_kept_and_bad_arguments_are_errors() -> None:
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.001, 0.0]])
    assert statistical_inlier_mask(pts, 20, 2.0).all()
    with pytest.raises(ValueError, match="std_ratio"):
        statistical_inlier_mask(pts, 2, 0.0)
    with pytest.raises(ValueError, match="k must"):
        mean_neighbour_distance(pts, 0)


def test_the_chain_distance_is_the_brute_force_one_inside_a_chain() -> None:
    chain = np.zeros((61, 3))
    chain[:, 2] = np.arange(61) * 0.002
    brute = mean_neighbour_distance(chain, 20)[30]  # the middle point: 10 neighbours each side
    assert chain_mean_neighbour_distance(20, 0.002) == pytest.approx(brute, rel=1e-12)
    assert chain_mean_neighbour_distance(20, 0.002) == pytest.approx(0.011, rel=1e-12)  # 5.5 v
    assert chain_mean_neighbour_distance(3, 1.0) == pytest.approx((1 + 1 + 2) / 3)
    with pytest.raises(ValueError, match="spacing_m"):
        chain_mean_neighbour_distance(20, 0.0)


def test_a_one_voxel_stem_survives_the_floor_and_strays_still_go() -> None:
    """A clean cloud (no mixed pixels left, as after carving): the grid plus a straight stem of
    31 voxels 2 mm apart rising from its middle. The relative threshold (μ + 2σ, σ small) falls
    below the stem's 5.5-voxel mean distance and removes it; with the chain floor the whole stem
    stays, as do the grid and its corners, while the strays are still removed."""
    pts, n_grid = grid_with_strays()
    grid, strays = pts[:n_grid], pts[n_grid:]
    stem = np.zeros((31, 3))
    stem[:, :2] = grid[20 * 40 + 20, :2]
    stem[:, 2] = 0.5 + 0.002 * np.arange(1, 32)
    cloud = np.vstack([grid, stem])
    plain = statistical_inlier_mask(cloud, 20, 2.0)
    assert not plain[n_grid:].all()  # the defect: a clean cloud loses its stem
    floor = chain_mean_neighbour_distance(20, 0.002)
    keep = statistical_inlier_mask(cloud, 20, 2.0, floor_m=floor)
    inner = slice(n_grid, n_grid + 21)  # all but the 10 nearest the free tip (sparser still)
    assert keep[:n_grid].all() and keep[inner].all()
    with_strays = statistical_inlier_mask(np.vstack([cloud, strays]), 20, 2.0, floor_m=floor)
    assert with_strays[: len(cloud) - 10].all() and not with_strays[len(cloud) :].any()
    with pytest.raises(ValueError, match="floor_m"):
        statistical_inlier_mask(cloud, 20, 2.0, floor_m=-1.0)
