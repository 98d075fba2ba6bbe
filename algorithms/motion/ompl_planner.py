"""Collision-free joint-space paths with OMPL (seed section 2.1.3: RRT between viewpoints).

The one place that speaks OMPL's camelCase API; everything here is snake_case. OMPL 2.0.1's
Python bindings are used as they are: states come from ``space.allocState()`` and are
indexed ``s[i]``; the validity checker is a plain Python function of a state.

- The state space is ``RealVectorStateSpace(d)`` bounded by the joint limits [rad].
- ``SpaceInformation`` checks motions at ``motion_check_resolution`` (default 0.001), which
  OMPL defines as a *fraction of the space's maximum extent* (the diagonal of the joint box):
  for six joints in [-2π, 2π] that is 0.001 * 30.8 rad = 0.031 rad between checked states.
  :attr:`JointSpacePlanner.motion_check_step_rad` reports the value in radians. 0.002 let
  brief collisions through in the twin; 0.001 did not.
- Planners: ``"rrtconnect"`` (default) and ``"rrt"`` (LaValle and Kuffner, as in the seed).
- Solutions are shortened by greedy vertex shortcutting checked by OMPL's motion validator
  (OMPL's own ``simplifySolution`` overran its time budget ten-fold), then optionally
  densified so that no segment is longer than ``interpolate_step_rad``.
- Batched motion checks: given ``states_valid`` (all of (S, d) configurations valid?), the
  straight motions this module checks itself (the direct start-goal segment and the
  shortcuts) are checked in batches of the very states OMPL's ``DiscreteMotionValidator``
  would test one by one (its segment count, its interpolation, its bisection order), so the
  answer, and with it every path, is the same; only the per-state call overhead goes. The
  edges RRT(-Connect) checks inside OMPL still go through ``is_valid`` state by state.
- A time-out, an invalid start or goal, or a start or goal outside the joint limits raises
  :class:`PlanningFailure` (a ``ValueError``) with a ``reason``; planning never waits longer
  than ``time_limit_s`` (+ the simplification budget).

OMPL's random number generator is process-global. Call :func:`seed_ompl` once per process,
before the first plan, to make the planner's samples (and so its paths) reproducible: the
same seed and the same sequence of plan calls then give the same waypoints. OMPL accepts a
later re-seed too, but logs an error saying so, because generators created earlier keep
their streams.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
ValidityFn = Callable[[FloatArray], bool]
StatesValidityFn = Callable[[FloatArray], bool]
"""``states_valid(qs)``: True when every configuration of ``qs`` (S, d) [rad] is valid (the
same answer as ``all(is_valid(q) for q in qs)``, computed in one batch)."""
MOTION_BATCH_FIRST = 1
"""States of a batched motion check evaluated in its first batch, later batches doubling:
the goal alone first (OMPL checks it first too), so a motion that OMPL rejects at its k-th
state costs at most about 2k states here, and a free motion of n states about log2(n) + 1
batched tests instead of n single ones."""

PlannerName = Literal["rrtconnect", "rrt"]
PLANNERS: tuple[str, ...] = get_args(PlannerName)
FailureReason = Literal["invalid_start", "invalid_goal", "out_of_bounds", "timeout"]
FAILURE_REASONS: tuple[str, ...] = get_args(FailureReason)
DEFAULT_MOTION_CHECK_RESOLUTION = 0.001

_LOG_LEVELS = {
    "debug": ou.LOG_DEBUG,
    "info": ou.LOG_INFO,
    "warn": ou.LOG_WARN,
    "error": ou.LOG_ERROR,
    "none": ou.LOG_NONE,
}


class PlanningFailure(ValueError):
    """No collision-free path: ``reason`` is one of :data:`FAILURE_REASONS`.

    ``planning_time_s`` is the time spent before giving up [s] (0 when the start or goal was
    rejected before planning).
    """

    def __init__(self, reason: FailureReason, message: str, planning_time_s: float = 0.0):
        super().__init__(message)
        self.reason: FailureReason = reason
        self.planning_time_s = planning_time_s


def seed_ompl(seed: int) -> None:
    """Seed OMPL's process-global random number generator (``ompl.util.RNG.setSeed``).

    Call once per process, before the first plan; see the module docstring. ``seed`` must be
    a non-negative integer below 2**32.
    """
    if (
        isinstance(seed, bool)
        or not isinstance(seed, int | np.integer)
        or not (0 <= int(seed) < 2**32)
    ):
        raise ValueError(f"seed = {seed!r}; allowed: an integer in [0, 2**32)")
    ou.RNG.setSeed(int(seed))


def set_ompl_log_level(level: str) -> None:
    """Set OMPL's (process-global) console log level: debug, info, warn, error or none."""
    if level not in _LOG_LEVELS:
        raise ValueError(f"log level {level!r} is not known; allowed: {', '.join(_LOG_LEVELS)}")
    ou.setLogLevel(_LOG_LEVELS[level])


@dataclass(frozen=True)
class PlanResult:
    """A collision-free joint path.

    ``waypoints`` (K, d) [rad] run from the start to the goal (both exactly as given);
    ``planning_time_s`` is OMPL's solve time [s] (0 for a direct segment);
    ``simplify_time_s`` the path simplification time [s]; ``planner`` the planner's name, or
    ``"direct"`` when the straight segment was valid; ``raw_waypoint_count`` the number of
    states the planner returned before simplification and interpolation.
    """

    waypoints: FloatArray
    planning_time_s: float
    simplify_time_s: float
    planner: str
    raw_waypoint_count: int

    @property
    def length_rad(self) -> float:
        """Sum of Euclidean joint-space segment lengths [rad]."""
        return float(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1).sum())


@dataclass(frozen=True)
class PathValidation:
    """Dense re-check of a path: ``n_checked`` configurations were tested, ``n_invalid`` of
    them failed; ``invalid_segments`` lists the segment indices (segment k joins waypoints
    k and k+1) that contain a failing configuration; ``first_invalid`` is the first failing
    configuration along the path [rad], or ``None``."""

    n_checked: int
    n_invalid: int
    invalid_segments: tuple[int, ...]
    first_invalid: FloatArray | None

    @property
    def valid(self) -> bool:
        return self.n_invalid == 0


def densify(waypoints: ArrayLike, max_step_rad: float) -> FloatArray:
    """Insert evenly spaced configurations so no segment exceeds ``max_step_rad`` [rad] (L2).

    The given waypoints are kept exactly; a segment of length L is cut into ceil(L / step)
    equal parts. Returns (K', d).
    """
    w = _as_path(waypoints)
    if not (math.isfinite(max_step_rad) and max_step_rad > 0):
        raise ValueError(f"max_step_rad = {max_step_rad}; allowed: a finite value > 0")
    if w.shape[0] == 1:
        return w.copy()
    seg = np.diff(w, axis=0)
    parts = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / max_step_rad)).astype(int)
    out = [w[:1]]
    for k in range(seg.shape[0]):
        t = np.arange(1, parts[k] + 1)[:, None] / parts[k]
        pts = w[k] + t * seg[k]
        pts[-1] = w[k + 1]
        out.append(pts)
    return np.vstack(out)


def validate_path(
    waypoints: ArrayLike, is_valid: ValidityFn, resolution_rad: float
) -> PathValidation:
    """Re-check a joint path densely: every configuration on a grid of step <= resolution_rad.

    Each segment is sampled at ceil(L / resolution_rad) + 1 evenly spaced configurations
    (both ends included; shared ends are checked once), and ``is_valid(q)`` is called on each
    (q a (d,) array [rad]). Independent of OMPL; the twin uses it to count collisions.
    """
    w = _as_path(waypoints)
    if not (math.isfinite(resolution_rad) and resolution_rad > 0):
        raise ValueError(f"resolution_rad = {resolution_rad}; allowed: a finite value > 0")
    first: FloatArray | None = None
    start_bad = not bool(is_valid(w[0].copy()))
    n_checked, n_invalid = 1, int(start_bad)
    if start_bad:
        first = w[0].copy()
    bad_segments: list[int] = []
    for k in range(w.shape[0] - 1):
        seg = w[k + 1] - w[k]
        parts = max(1, math.ceil(float(np.linalg.norm(seg)) / resolution_rad))
        bad_here = start_bad and k == 0
        for j in range(1, parts + 1):
            q = w[k + 1].copy() if j == parts else w[k] + (j / parts) * seg
            n_checked += 1
            if not bool(is_valid(q)):
                n_invalid += 1
                bad_here = True
                if first is None:
                    first = q
        if bad_here:
            bad_segments.append(k)
    return PathValidation(
        n_checked=n_checked,
        n_invalid=n_invalid,
        invalid_segments=tuple(bad_segments),
        first_invalid=first,
    )


@functools.lru_cache(maxsize=512)
def bisection_order(n_segments: int) -> tuple[int, ...]:
    """The indices j (1 … n-1) of the interior states of a motion cut into ``n_segments``
    segments, in the order OMPL's ``DiscreteMotionValidator`` checks them: the middle of
    [1, n-1] first, then the middles of the halves, breadth first (a queue)."""
    order: list[int] = []
    if n_segments < 2:
        return ()
    queue = [(1, n_segments - 1)]
    head = 0
    while head < len(queue):
        lo, hi = queue[head]
        head += 1
        mid = (lo + hi) // 2
        order.append(mid)
        if lo < mid:
            queue.append((lo, mid - 1))
        if hi > mid:
            queue.append((mid + 1, hi))
    return tuple(order)


def _as_path(waypoints: ArrayLike) -> FloatArray:
    w = np.asarray(waypoints, dtype=np.float64)
    if w.ndim != 2 or w.shape[0] < 1 or w.shape[1] < 1:
        raise ValueError(f"waypoints must be a (K, d) array with K >= 1; got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("waypoints contain non-finite values")
    return w


class JointSpacePlanner:
    """Plans collision-free paths in a box of joint space with OMPL.

    ``is_valid(q) -> bool`` receives a (d,) float array [rad] and says whether the arm is
    collision-free there. ``lower_rad`` and ``upper_rad`` (d,) are the joint limits [rad].
    ``planner`` is ``"rrtconnect"`` or ``"rrt"``; ``range_rad`` the planner's maximum edge
    length [rad] (``None``: OMPL's default, 20 % of the space's extent);
    ``motion_check_resolution`` the OMPL motion-check resolution as a fraction of the space's
    extent (see the module docstring); ``states_valid`` the batched form of ``is_valid``
    (:data:`StatesValidityFn`) for the motions this class checks itself (the module
    docstring; ``None``: OMPL checks them state by state).
    """

    def __init__(
        self,
        is_valid: ValidityFn,
        lower_rad: ArrayLike,
        upper_rad: ArrayLike,
        *,
        planner: PlannerName = "rrtconnect",
        range_rad: float | None = None,
        motion_check_resolution: float = DEFAULT_MOTION_CHECK_RESOLUTION,
        states_valid: StatesValidityFn | None = None,
    ) -> None:
        if not callable(is_valid):
            raise ValueError("is_valid must be a callable q -> bool")
        if planner not in PLANNERS:
            raise ValueError(f"planner {planner!r} is not known; allowed: {', '.join(PLANNERS)}")
        lo = np.asarray(lower_rad, dtype=np.float64).reshape(-1)
        hi = np.asarray(upper_rad, dtype=np.float64).reshape(-1)
        if lo.shape != hi.shape or lo.size < 1:
            raise ValueError(
                f"lower_rad and upper_rad must be (d,) arrays of equal length; "
                f"got {np.shape(lower_rad)} and {np.shape(upper_rad)}"
            )
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
            raise ValueError("joint limits must be finite with upper_rad > lower_rad per joint")
        if not (0.0 < motion_check_resolution < 1.0):
            raise ValueError(
                f"motion_check_resolution = {motion_check_resolution}; allowed: "
                f"(0, 1), a fraction of the joint box diagonal"
            )
        if range_rad is not None and not (math.isfinite(range_rad) and range_rad > 0):
            raise ValueError(f"range_rad = {range_rad}; allowed: None or a finite value > 0")
        if states_valid is not None and not callable(states_valid):
            raise ValueError("states_valid must be None or a callable qs (S, d) -> bool")
        self._is_valid = is_valid
        self._states_valid = states_valid
        self.lower_rad = lo.copy()
        self.upper_rad = hi.copy()
        self.lower_rad.setflags(write=False)
        self.upper_rad.setflags(write=False)
        self.planner: PlannerName = planner
        self.range_rad = range_rad
        self.dim = int(lo.size)

        self._space = ob.RealVectorStateSpace(self.dim)
        bounds = ob.RealVectorBounds(self.dim)
        for i in range(self.dim):
            bounds.setLow(i, float(lo[i]))
            bounds.setHigh(i, float(hi[i]))
        self._space.setBounds(bounds)
        self._si = ob.SpaceInformation(self._space)
        self._si.setStateValidityChecker(self._check_state)
        self._si.setStateValidityCheckingResolution(float(motion_check_resolution))
        self._si.setup()
        self.motion_check_resolution = float(motion_check_resolution)

    @property
    def motion_check_step_rad(self) -> float:
        """The joint-space distance between states OMPL checks along a motion [rad]."""
        return self.motion_check_resolution * float(self._space.getMaximumExtent())

    def is_valid(self, q: ArrayLike) -> bool:
        """The validity callable on one configuration (d,) [rad], within the joint limits."""
        x = np.asarray(q, dtype=np.float64).reshape(-1)
        return bool(
            np.all(x >= self.lower_rad) and np.all(x <= self.upper_rad) and self._is_valid(x)
        )

    def _check_state(self, state: ob.State) -> bool:
        q = np.fromiter((state[i] for i in range(self.dim)), dtype=np.float64, count=self.dim)
        return bool(self._is_valid(q))

    def _state(self, q: FloatArray) -> ob.State:
        s = self._space.allocState()
        for i in range(self.dim):
            s[i] = float(q[i])
        return s

    def check_motion(self, q_from: FloatArray, q_to: FloatArray) -> bool:
        """OMPL's ``checkMotion`` of the straight motion ``q_from`` → ``q_to`` (d,) [rad]:
        ``q_from`` is assumed valid, ``q_to`` and the states at ``j / n`` (j = 1 … n-1,
        ``n`` = OMPL's ``validSegmentCount``) are checked. With ``states_valid`` the same
        states, interpolated with OMPL's arithmetic (``from + (to - from) * t``), are checked
        in batches in OMPL's bisection order (:data:`MOTION_BATCH_FIRST` first, then doubling),
        stopping at the first batch with an invalid state."""
        s0, s1 = self._state(q_from), self._state(q_to)
        if self._states_valid is None:
            return bool(self._si.checkMotion(s0, s1))
        a = np.asarray(q_from, dtype=np.float64)
        b = np.asarray(q_to, dtype=np.float64)
        n = int(self._space.validSegmentCount(s0, s1))
        t = np.asarray(bisection_order(n), dtype=np.float64) / float(n)
        states = np.vstack([b[None, :], a[None, :] + (b - a)[None, :] * t[:, None]])
        start, size = 0, MOTION_BATCH_FIRST
        while start < states.shape[0]:
            if not self._states_valid(states[start : start + size]):
                return False
            start, size = start + size, 2 * size
        return True

    def _check_endpoint(self, q: ArrayLike, name: str) -> FloatArray:
        x = np.asarray(q, dtype=np.float64).reshape(-1)
        if x.shape != (self.dim,) or not np.all(np.isfinite(x)):
            raise ValueError(
                f"{name} must be {self.dim} finite joint values [rad]; got shape {np.shape(q)}"
            )
        out = (x < self.lower_rad) | (x > self.upper_rad)
        if np.any(out):
            j = int(np.flatnonzero(out)[0])
            raise PlanningFailure(
                "out_of_bounds",
                f"{name} joint {j} = {x[j]:.6g} rad is outside the limits "
                f"[{self.lower_rad[j]:.6g}, {self.upper_rad[j]:.6g}] rad",
            )
        return x

    def _shortcut(self, path: FloatArray, deadline: float) -> FloatArray:
        """Greedy vertex shortcutting: from each kept waypoint, jump to the farthest later
        waypoint the motion validator connects directly. Every motion checked is one OMPL
        itself would check; the result is never longer than the input. Stops at
        ``deadline`` (``time.perf_counter()`` seconds), keeping the rest of the path as is.

        OMPL's ``simplifySolution(t)`` was replaced by this: it overran its time budget
        ten-fold on 6-joint paths (0.25 s for a 0.02 s budget), dominating leg times.
        """
        keep = [0]
        i, n = 0, len(path)
        while i < n - 1:
            if time.perf_counter() > deadline:
                keep.extend(range(i + 1, n))
                break
            j = n - 1
            while j > i + 1 and not self.check_motion(path[i], path[j]):
                j -= 1
            keep.append(j)
            i = j
        return path[keep]

    def plan(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        *,
        time_limit_s: float = 1.0,
        simplify: bool = True,
        simplify_time_s: float = 0.5,
        interpolate_step_rad: float | None = None,
        try_direct: bool = True,
    ) -> PlanResult:
        """A collision-free path from ``start`` to ``goal`` (d,) [rad].

        ``time_limit_s``: OMPL's planning time limit [s]. ``simplify``: shorten the solution
        by greedy vertex shortcutting (:meth:`_shortcut`), for at most ``simplify_time_s`` [s].
        ``interpolate_step_rad``: if given, densify the result so that no segment is longer
        [rad]. ``try_direct``: first check the straight segment with OMPL's motion validator
        and return it when valid (no sampling; ``planner == "direct"``).

        Raises :class:`PlanningFailure` for a start or goal outside the limits
        (``"out_of_bounds"``) or in collision (``"invalid_start"``, ``"invalid_goal"``) and
        when no exact solution was found within the time limit (``"timeout"``).
        """
        if not (math.isfinite(time_limit_s) and time_limit_s > 0):
            raise ValueError(f"time_limit_s = {time_limit_s}; allowed: a finite value > 0")
        if not (math.isfinite(simplify_time_s) and simplify_time_s >= 0):
            raise ValueError(f"simplify_time_s = {simplify_time_s}; allowed: a finite value >= 0")
        q0 = self._check_endpoint(start, "start")
        q1 = self._check_endpoint(goal, "goal")
        if not self._is_valid(q0.copy()):
            raise PlanningFailure(
                "invalid_start",
                f"start {np.round(q0, 4).tolist()} rad is in collision (is_valid returned False)",
            )
        if not self._is_valid(q1.copy()):
            raise PlanningFailure(
                "invalid_goal",
                f"goal {np.round(q1, 4).tolist()} rad is in collision (is_valid returned False)",
            )
        if try_direct and self.check_motion(q0, q1):
            path = np.vstack([q0, q1])
            if interpolate_step_rad is not None:
                path = densify(path, interpolate_step_rad)
            path.setflags(write=False)
            return PlanResult(
                waypoints=path,
                planning_time_s=0.0,
                simplify_time_s=0.0,
                planner="direct",
                raw_waypoint_count=2,
            )

        ss = og.SimpleSetup(self._si)
        s0, s1 = self._state(q0), self._state(q1)
        ss.setStartAndGoalStates(s0, s1)
        algo = og.RRTConnect(self._si) if self.planner == "rrtconnect" else og.RRT(self._si)
        if self.range_rad is not None:
            algo.setRange(float(self.range_rad))
        ss.setPlanner(algo)
        t0 = time.perf_counter()
        status = ss.solve(float(time_limit_s))
        t_plan = time.perf_counter() - t0
        if not ss.haveExactSolutionPath():
            raise PlanningFailure(
                "timeout",
                f"{self.planner} found no collision-free path in "
                f"{time_limit_s:g} s (OMPL status: {status.asString()})",
                planning_time_s=t_plan,
            )
        raw_count = int(ss.getSolutionPath().getStateCount())
        sol = ss.getSolutionPath()
        path = np.array(
            [[sol.getState(k)[i] for i in range(self.dim)] for k in range(sol.getStateCount())],
            dtype=np.float64,
        )
        path[0], path[-1] = q0, q1
        t_simp = 0.0
        if simplify and simplify_time_s > 0:
            t1 = time.perf_counter()
            path = self._shortcut(path, deadline=t1 + float(simplify_time_s))
            t_simp = time.perf_counter() - t1
        if interpolate_step_rad is not None:
            path = densify(path, interpolate_step_rad)
        path.setflags(write=False)
        return PlanResult(
            waypoints=path,
            planning_time_s=t_plan,
            simplify_time_s=t_simp,
            planner=self.planner,
            raw_waypoint_count=raw_count,
        )


def plan_joint_path(
    is_valid: ValidityFn,
    start: ArrayLike,
    goal: ArrayLike,
    lower_rad: ArrayLike,
    upper_rad: ArrayLike,
    *,
    planner: PlannerName = "rrtconnect",
    time_limit_s: float = 1.0,
    simplify: bool = True,
    interpolate_step_rad: float | None = None,
    motion_check_resolution: float = DEFAULT_MOTION_CHECK_RESOLUTION,
) -> PlanResult:
    """One-shot :meth:`JointSpacePlanner.plan` (see there for the arguments and errors)."""
    return JointSpacePlanner(
        is_valid,
        lower_rad,
        upper_rad,
        planner=planner,
        motion_check_resolution=motion_check_resolution,
    ).plan(
        start,
        goal,
        time_limit_s=time_limit_s,
        simplify=simplify,
        interpolate_step_rad=interpolate_step_rad,
    )
