"""CollisionQuery.sweep_spheres: one kinematics pass per configuration for a straight-move
check, against the per-configuration in_collision and arm_spheres it batches."""

from __future__ import annotations

import numpy as np
import pytest

from algorithms.keys import sorted_unique
from twin.config import Scenario, from_dict
from twin.robot.collision import CollisionQuery
from twin.scene import build_scene


@pytest.fixture(scope="module")
def scene():
    return build_scene(from_dict(Scenario, {"schema_version": 1, "seed": 1}))


def test_sweep_matches_the_per_configuration_queries(scene) -> None:
    """Spheres equal arm_spheres' per configuration (the same products of the same posed
    frames, batched: compared to 1e-12 m, a few ulp of metre-sized coordinates), and the
    first colliding index is the first in_collision."""
    rng = np.random.default_rng(5)
    home = np.asarray(scene.scenario.arm.home_rad)
    ref = CollisionQuery(scene, plant_geometry=False)
    cq = CollisionQuery(scene, plant_geometry=False)
    free = home + np.linspace(0.0, 0.2, 7)[:, None] * np.array([1, -1, 1, 1, -1, 1])
    assert not any(ref.in_collision(q) for q in free)
    first, centres, radii = cq.sweep_spheres(free, 0.03)
    assert first == -1
    per = [ref.arm_spheres(q, 0.03) for q in free]
    np.testing.assert_allclose(centres, np.concatenate([c for c, _ in per]), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(radii, np.concatenate([r for _, r in per]))
    for _ in range(20):
        qs = home + rng.uniform(-1.5, 1.5, (8, 6))
        hits = [ref.in_collision(q) for q in qs]
        first, centres, radii = cq.sweep_spheres(qs, 0.03)
        assert first == (hits.index(True) if any(hits) else -1)
        assert (centres.shape[0] == 0) == (first >= 0)


def test_sorted_unique_is_numpys_unique() -> None:
    rng = np.random.default_rng(2)
    for a in (rng.integers(-50, 50, 1000), rng.integers(0, 1 << 62, 300), np.zeros(0, np.int64)):
        np.testing.assert_array_equal(sorted_unique(a), np.unique(a))
    np.testing.assert_array_equal(sorted_unique(np.array([[3, 1], [3, 2]])), [1, 2, 3])


def test_sweep_reports_the_first_configuration_outside_the_joint_limits(scene) -> None:
    """A sample beyond a joint limit counts as colliding (in_collision's rule), in order."""
    home = np.asarray(scene.scenario.arm.home_rad)
    cq = CollisionQuery(scene, plant_geometry=False)
    qs = np.repeat(home[None], 4, axis=0)
    qs[2, 0] = cq.limits[0, 1] + 1e-3
    assert cq.in_collision(qs[2]) and not cq.in_collision(qs[1])
    first, centres, radii = cq.sweep_spheres(qs, 0.03)
    assert first == 2 and centres.shape == (0, 3) and radii.shape == (0,)
    # the sweep leaves the query posed at its last checked sample: arm_spheres agrees
    c, _ = cq.arm_spheres(qs[1], 0.03)
    c_ref, _ = CollisionQuery(scene, plant_geometry=False).arm_spheres(qs[1], 0.03)
    np.testing.assert_array_equal(c, c_ref)


def test_path_collisions_counts_what_in_collision_says_sample_by_sample(scene) -> None:
    """The referee's lean loop against in_collision on the same samples (a + s (b - a)),
    with the plant and an allowance, through collisions and beyond a joint limit."""
    import itertools

    rng = np.random.default_rng(8)
    home = np.asarray(scene.scenario.arm.home_rad)
    ref = CollisionQuery(scene)
    cq = CollisionQuery(scene)
    counts = []
    for k in range(12):
        w = home + rng.uniform(-1.2, 1.2, (3, 6))
        if k == 0:
            w[1, 0] = cq.limits[0, 1] + 0.01  # a waypoint beyond a joint limit
        for include_plant, allowance in ((True, 0.005), (False, 0.0)):
            want = 0
            for a, b in itertools.pairwise(w):
                n = max(1, int(np.ceil(np.max(np.abs(b - a)) / 0.01)))
                for s in np.linspace(0.0, 1.0, n + 1)[1:]:
                    want += ref.in_collision(a + s * (b - a), include_plant, allowance)
            got = cq.path_collisions(w, 0.01, include_plant, allowance)
            assert got == want
            counts.append(got)
    assert cq.path_collisions(home[None], 0.01) == int(ref.in_collision(home, True))
    assert any(c > 0 for c in counts) and any(c == 0 for c in counts)
