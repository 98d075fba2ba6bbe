"""PlanningWorld.states_valid, the batched validity of the planner's straight-motion checks,
against is_valid state by state, and the planner's checks and shortcuts with and without it."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from algorithms.motion import JointSpacePlanner, OccupancyMap
from twin.config import Scenario, from_dict
from twin.pipeline.planning import MOTION_CHECK_STEP_RAD, PlanningWorld
from twin.scene import build_scene


@pytest.fixture(scope="module")
def world() -> PlanningWorld:
    scene = build_scene(from_dict(Scenario, {"schema_version": 1, "seed": 1}))
    occupancy = OccupancyMap(0.01, inflation_radius_m=0.02)
    # a wall of observed points 0.55 m in front of the arm's base, seen from its shoulder
    yy, zz = np.meshgrid(np.linspace(-0.3, 0.3, 40), np.linspace(0.1, 0.7, 40))
    wall = np.stack([np.full(yy.size, 0.55), yy.ravel(), zz.ravel()], axis=1)
    occupancy.integrate(wall, np.array([0.0, 0.0, 0.5]))
    assert occupancy.n_occupied > 0
    return PlanningWorld(scene, occupancy)


def _motions(world: PlanningWorld, n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(11)
    home = np.asarray(world.model.home_rad)
    out = []
    for _ in range(n):
        a = home + rng.uniform(-1.2, 1.2, 6)
        b = a + rng.uniform(-1.0, 1.0, 6)
        t = np.linspace(0.0, 1.0, 40)[:, None]
        out.append(a + (b - a) * t)
    return out


def test_states_valid_is_is_valid_of_every_state(world: PlanningWorld) -> None:
    answers = []
    for qs in _motions(world, 30):
        ref = all(world.is_valid(q) for q in qs)
        assert world.states_valid(qs) == ref
        answers.append(ref)
        # a free prefix and the single states as well
        for q in qs[::13]:
            assert world.states_valid(q[None]) == world.is_valid(q)
    assert any(answers) and not all(answers)  # both kinds were tried


def test_the_batched_planner_checks_and_shortcuts_the_same(world: PlanningWorld) -> None:
    """OMPL's own motion checks and the batched ones agree on every straight motion, and
    the shortcutting (no random numbers) of the same raw paths gives bit-equal paths."""
    lim = world.model.joint_limits_rad
    extent = float(np.linalg.norm(lim[:, 1] - lim[:, 0]))
    kw = {"range_rad": 1.0, "motion_check_resolution": MOTION_CHECK_STEP_RAD / extent}
    plain = JointSpacePlanner(world.is_valid, lim[:, 0], lim[:, 1], **kw)  # type: ignore[arg-type]
    batched = JointSpacePlanner(
        world.is_valid,
        lim[:, 0],
        lim[:, 1],
        states_valid=world.states_valid,
        **kw,  # type: ignore[arg-type]
    )
    valid = [q for qs in _motions(world, 12) for q in qs[::13] if world.is_valid(q)]
    assert len(valid) >= 12
    answers = []
    for a, b in itertools.pairwise(valid):
        ref = plain.check_motion(a, b)
        assert batched.check_motion(a, b) == ref
        answers.append(ref)
    assert any(answers) and not all(answers)
    rng = np.random.default_rng(2)
    shortened = 0
    for _ in range(8):
        raw = np.array([valid[i] for i in rng.choice(len(valid), 5, replace=False)])
        # a raw path of motions that are all valid, as a planner's solution is
        keep = [raw[0]]
        for q in raw[1:]:
            if plain.check_motion(keep[-1], q):
                keep.append(q)
        path = np.array(keep)
        short = plain._shortcut(path, deadline=time.perf_counter() + 60.0)
        got = batched._shortcut(path, deadline=time.perf_counter() + 60.0)
        np.testing.assert_array_equal(got, short)
        shortened += len(short) < len(path)
    assert shortened > 0
