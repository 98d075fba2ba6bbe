"""OMPL joint-space planning: a wall in joint space, failures, time-outs, determinism."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from algorithms.motion import (
    JointSpacePlanner,
    PlanningFailure,
    densify,
    plan_joint_path,
    seed_ompl,
    set_ompl_log_level,
    validate_path,
)

LO = -np.pi * np.ones(6)
HI = np.pi * np.ones(6)
START = np.array([-1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
GOAL = np.array([1.5, 0.0, 0.0, 0.0, 0.0, 0.0])


def wall(q: np.ndarray) -> bool:
    """A box of joint space forbidden in joints 0 and 1: |q0| < 0.5 and |q1| < 2.5."""
    return not (abs(q[0]) < 0.5 and abs(q[1]) < 2.5)


def enclosed_goal(q: np.ndarray) -> bool:
    """The goal sits in a free pocket walled off by a forbidden spherical shell."""
    r = float(np.linalg.norm(q - GOAL))
    return wall(q) and not (0.2 < r < 0.5)


@pytest.fixture(scope="module", autouse=True)
def _seed() -> None:
    set_ompl_log_level("error")
    seed_ompl(42)


@pytest.mark.parametrize("planner", ["rrtconnect", "rrt"])
def test_finds_a_path_around_the_wall(planner: str) -> None:
    # The straight segment crosses the wall, so a real detour is needed.
    assert not validate_path(np.vstack([START, GOAL]), wall, 0.01).valid
    res = JointSpacePlanner(wall, LO, HI, planner=planner).plan(  # type: ignore[arg-type]
        START, GOAL, time_limit_s=5.0
    )
    assert res.planner == planner
    np.testing.assert_array_equal(res.waypoints[0], START)
    np.testing.assert_array_equal(res.waypoints[-1], GOAL)
    check = validate_path(res.waypoints, wall, 0.002)
    assert check.valid, check
    assert check.n_checked > res.length_rad / 0.002
    # Going around means |q1| >= 2.5 somewhere, so the path is longer than 2 * sqrt(2.5^2+1).
    assert np.abs(res.waypoints[:, 1]).max() >= 2.5
    assert res.length_rad > 2 * np.hypot(2.5, 1.0) - 1e-9
    assert res.planning_time_s > 0.0  # reported; how fast is `twin bench`'s business
    assert np.all(res.waypoints >= LO) and np.all(res.waypoints <= HI)


def test_interpolation_and_direct_segment() -> None:
    p = JointSpacePlanner(wall, LO, HI)
    res = p.plan(START, GOAL, time_limit_s=5.0, interpolate_step_rad=0.05)
    steps = np.linalg.norm(np.diff(res.waypoints, axis=0), axis=1)
    assert steps.max() <= 0.05 + 1e-12
    assert validate_path(res.waypoints, wall, 0.002).valid
    a, b = np.full(6, 1.0), np.full(6, 2.0)
    direct = p.plan(a, b)
    assert direct.planner == "direct"
    np.testing.assert_array_equal(direct.waypoints, np.vstack([a, b]))
    sampled = p.plan(a, b, try_direct=False, time_limit_s=2.0)
    assert sampled.planner == "rrtconnect"
    assert validate_path(sampled.waypoints, wall, 0.002).valid
    # The OMPL motion check step for the [-π, π]^6 box is 0.001 of its diagonal.
    assert p.motion_check_step_rad == pytest.approx(0.001 * np.sqrt(6) * 2 * np.pi)


def test_invalid_endpoints_fail_fast_and_clearly() -> None:
    p = JointSpacePlanner(wall, LO, HI)
    inside = np.zeros(6)
    for start, goal, reason in [
        (inside, GOAL, "invalid_start"),
        (START, inside, "invalid_goal"),
        (START, np.full(6, 4.0), "out_of_bounds"),
    ]:
        with pytest.raises(PlanningFailure) as err:
            p.plan(start, goal, time_limit_s=5.0)
        assert err.value.reason == reason
        # rejected before any sampling: no planner ran, so no planning time was spent
        assert err.value.planning_time_s == 0.0
    assert isinstance(err.value, ValueError)
    with pytest.raises(ValueError, match="allowed: rrtconnect, rrt"):
        JointSpacePlanner(wall, LO, HI, planner="prm")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="6 finite joint values"):
        p.plan(np.zeros(5), GOAL)
    with pytest.raises(ValueError, match="upper_rad > lower_rad"):
        JointSpacePlanner(wall, HI, LO)


@pytest.mark.parametrize("planner", ["rrtconnect", "rrt"])
def test_unreachable_goal_times_out(planner: str) -> None:
    """The planner gives up with reason "timeout" once its time limit is spent. Only the lower
    bound is asserted: an upper bound on wall-clock time fails on a loaded machine."""
    limit = 0.3
    with pytest.raises(PlanningFailure) as err:
        plan_joint_path(
            enclosed_goal,
            START,
            GOAL,
            LO,
            HI,
            planner=planner,  # type: ignore[arg-type]
            time_limit_s=limit,
        )
    assert err.value.reason == "timeout"
    assert err.value.planning_time_s >= limit


def test_validity_errors_propagate() -> None:
    def broken(q: np.ndarray) -> bool:
        if abs(q[0] - START[0]) > 1e-9:
            raise RuntimeError("collision checker failed")
        return True

    p = JointSpacePlanner(broken, LO, HI)
    goal = START.copy()
    goal[1] = 0.1  # start and goal pass the pre-check; any sampled state raises inside OMPL
    with pytest.raises(RuntimeError, match="collision checker failed"):
        p.plan(START, goal, try_direct=False)


def test_validate_path_counts_by_hand() -> None:
    def gap(q: np.ndarray) -> bool:
        return not (0.45 < q[0] < 0.55)

    path = np.array([[0.0], [1.0], [1.0], [3.0]])
    v = validate_path(path, gap, 0.1)
    # Segment 0: 0.1, ..., 1.0 (10 checks, 0.5 fails); segment 1: zero length (1 check);
    # segment 2: 1.1, ..., 3.0 (20 checks); plus the first waypoint.
    assert (v.n_checked, v.n_invalid, v.invalid_segments) == (32, 1, (0,))
    assert v.first_invalid is not None and v.first_invalid[0] == pytest.approx(0.5)
    d = densify(path, 0.25)
    assert d.shape == (1 + 4 + 1 + 8, 1)
    np.testing.assert_array_equal(d[[0, 4, 5, -1]], path)


_SCRIPT = textwrap.dedent("""
    import numpy as np
    from algorithms.motion import JointSpacePlanner, seed_ompl, set_ompl_log_level
    set_ompl_log_level("error")
    seed_ompl(SEED)
    def wall(q):
        return not (abs(q[0]) < 0.5 and abs(q[1]) < 2.5)
    p = JointSpacePlanner(wall, -np.pi * np.ones(6), np.pi * np.ones(6))
    s, g = np.zeros(6), np.zeros(6)
    s[0], g[0] = -1.5, 1.5
    a = p.plan(s, g, time_limit_s=5.0).waypoints
    b = p.plan(g, s, time_limit_s=5.0, simplify=False).waypoints
    print(a.tobytes().hex(), b.tobytes().hex())
""")


def test_same_ompl_seed_same_paths_across_processes() -> None:
    def run(seed: int) -> str:
        out = subprocess.run(
            [sys.executable, "-c", _SCRIPT.replace("SEED", str(seed))],
            capture_output=True,
            text=True,
            timeout=60,
            check=True,
        )
        return out.stdout.strip()

    first = run(7)
    assert first == run(7)
    assert len(first) > 100
    assert first != run(8)  # the seed really drives the samples (raw RRTConnect path differs)


def test_shortcut_keeps_the_path_valid_never_longer_and_drops_needless_vertices() -> None:
    """Greedy shortcutting: a zig-zag in free space collapses to its end points; around a
    wall, every kept segment stays valid and the path does not grow."""

    def free(q: np.ndarray) -> bool:
        return True

    planner = JointSpacePlanner(free, [-3.0, -3.0], [3.0, 3.0])
    zigzag = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]]) - 1.5
    out = planner._shortcut(zigzag, deadline=float("inf"))
    np.testing.assert_array_equal(out, zigzag[[0, -1]])

    def no_wall(q: np.ndarray) -> bool:
        return not (abs(q[0]) < 0.2 and q[1] < 1.0)

    walled = JointSpacePlanner(no_wall, [-3.0, -3.0], [3.0, 3.0])
    detour = np.array([[-1.0, 0.0], [-0.5, 1.2], [0.0, 1.3], [0.5, 1.2], [1.0, 0.0]])
    short = walled._shortcut(detour, deadline=float("inf"))
    assert len(short) < len(detour)
    np.testing.assert_array_equal(short[[0, -1]], detour[[0, -1]])
    assert validate_path(short, no_wall, 0.001).valid
    assert (
        np.linalg.norm(np.diff(short, axis=0), axis=1).sum()
        <= np.linalg.norm(np.diff(detour, axis=0), axis=1).sum() + 1e-12
    )


def test_a_batched_motion_check_tests_the_states_ompl_tests() -> None:
    """check_motion with states_valid: the same answer as OMPL's checkMotion, on the same
    states bit for bit (all of them for a free motion; every state OMPL tested, for a motion
    it rejected, is among the batches')."""
    rng = np.random.default_rng(3)
    tested: list[np.ndarray] = []
    batches: list[np.ndarray] = []

    def recording(q: np.ndarray) -> bool:
        tested.append(np.array(q, dtype=np.float64))
        return wall(q)

    def batched(qs: np.ndarray) -> bool:
        batches.append(np.array(qs, dtype=np.float64))
        return all(wall(q) for q in qs)

    ompl = JointSpacePlanner(recording, LO, HI, motion_check_resolution=0.002)
    ours = JointSpacePlanner(wall, LO, HI, motion_check_resolution=0.002, states_valid=batched)
    answers = []
    for _ in range(40):
        a = rng.uniform(-3.0, 3.0, 6)
        while not wall(a):
            a = rng.uniform(-3.0, 3.0, 6)
        b = a + rng.uniform(-1.5, 1.5, 6)
        b = np.clip(b, LO, HI)
        tested.clear()
        batches.clear()
        ref = ompl.check_motion(a, b)
        got = ours.check_motion(a, b)
        answers.append(ref)
        assert got == ref
        ours_states = {s.tobytes() for batch in batches for s in batch}
        ompl_states = {s.tobytes() for s in tested}
        if ref:
            assert ompl_states == ours_states
        else:
            assert ompl_states <= ours_states
            assert not all(wall(s) for s in batches[-1])
    assert any(answers) and not all(answers)  # both kinds of motion were tried


def test_bisection_order_is_ompls_queue() -> None:
    """The interior indices in OMPL's order: middle first, then the halves' middles."""
    from algorithms.motion.ompl_planner import bisection_order

    assert bisection_order(1) == ()
    assert bisection_order(2) == (1,)
    assert bisection_order(8) == (4, 2, 6, 1, 3, 5, 7)
    for n in (3, 17, 333):
        assert sorted(bisection_order(n)) == list(range(1, n))
