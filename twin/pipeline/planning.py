"""Arm planning on any robot: viewpoint IK, what the planner may know, collision-free paths.

The planner's world is what a real robot would know (seed section 2.1.3): the arm itself and
the known static geometry (UGV, ground, pot, stands, references) from its
:class:`~twin.robot.planning_model.PlanningModel`, and an occupancy map built only from what
the cameras have observed so far — never the plant's ground truth. In the twin, the referee
(``SimArm.follow`` in the sim package) checks executed paths against everything, plant
included, and counts collisions.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from algorithms.kinematics.ur_ik import ik_all
from algorithms.motion import (
    JointSpacePlanner,
    OccupancyMap,
    PlanningFailure,
    seed_ompl,
    set_ompl_log_level,
)
from twin.errors import PlanningError
from twin.robot.planning_model import PlanningModel
from twin.robot.sensor_head import TCP_T_RGBD

if TYPE_CHECKING:
    from twin.config import AcquisitionConfig
    from twin.scene import Scene

RGBD_T_TCP = np.linalg.inv(TCP_T_RGBD)
"""The inverse of eq. (3) for the seed's sensor head (a robot's own comes from its model)."""
MOTION_CHECK_STEP_RAD = 0.003
"""Joint-space distance between the states the planner checks along a motion [rad]."""
FALLBACK_ROLLS_DEG = (90.0, -90.0, 180.0)
"""Rolls about the optical axis tried when the seed's orientation is out of reach [deg]."""
SIMPLIFY_TIME_S = 0.02
"""Budget of the path shortcutting per leg [s]."""
PLANNER_RANGE_RAD = 1.0
"""Longest tree edge of RRT(-Connect) [rad]; OMPL's default (20 % of the ±2π box, 5.8 rad)
spends its time validating long edges that fail."""


class PlanningWorld:
    """The validity function the planner uses: static geometry + observed occupancy.

    ``model`` is the robot's :class:`PlanningModel`. A compiled ``Scene`` is accepted too
    (``PlanningModel.from_scene``) for the sim jobs that hold one; ``scene`` is then kept for
    them (it is ``None`` otherwise) and never read here.
    """

    def __init__(
        self,
        model: PlanningModel | Scene,
        occupancy: OccupancyMap | None = None,
        sphere_spacing_m: float = 0.03,
    ) -> None:
        if isinstance(model, PlanningModel):
            self.scene: Scene | None = None
            self.model = model
        else:
            self.scene = model
            self.model = PlanningModel.from_scene(model)
        self.collision = self.model.collision
        self.rgbd_T_tcp = np.linalg.inv(self.model.tcp_T_rgbd)
        self.occupancy = occupancy
        self.sphere_spacing_m = sphere_spacing_m
        self.checks = 0

    def is_valid(self, q: NDArray) -> bool:
        """True when ``q`` is inside the limits, free of self/static collision and clear of
        every observed occupied voxel."""
        self.checks += 1
        if self.collision.in_collision(q, include_plant=False):
            return False
        if self.occupancy is None or self.occupancy.n_occupied == 0:
            return True
        centres, radii = self.collision.arm_spheres(q, self.sphere_spacing_m)
        return not self.occupancy.any_collision(centres, radii)

    def states_valid(self, qs: NDArray) -> bool:
        """:meth:`is_valid` of every configuration of ``qs`` (S, 6) [rad], batched: the
        self/static collision configuration by configuration (stopping at the first
        collision) and the arm's spheres posed in one batch
        (:meth:`~twin.robot.collision.CollisionQuery.sweep_spheres`), then one occupancy test
        of all the spheres (each sphere's answer does not depend on the others), so the answer
        is ``all(is_valid(q) for q in qs)`` bit for bit (a test). What the planner's
        straight-motion checks ask (:class:`~algorithms.motion.JointSpacePlanner`'s
        ``states_valid``)."""
        qs = np.asarray(qs, dtype=np.float64).reshape(-1, 6)
        self.checks += qs.shape[0]
        if self.occupancy is None or self.occupancy.n_occupied == 0:
            return not any(self.collision.in_collision(q, include_plant=False) for q in qs)
        first, centres, radii = self.collision.sweep_spheres(qs, self.sphere_spacing_m)
        if first >= 0:
            return False
        return not bool(self.occupancy.spheres_in_collision(centres, radii).any())


@dataclass(frozen=True)
class ViewpointIK:
    """The collision-free IK configurations of one camera pose (rows, [rad]); may be empty."""

    base_T_cam: NDArray[np.float64]
    configurations: NDArray[np.float64]
    reason: str = ""

    @property
    def reachable(self) -> bool:
        return len(self.configurations) > 0


def _rolled(base_T_cam: NDArray, roll_deg: float) -> NDArray[np.float64]:
    """The same view turned about its optical axis (camera z) by ``roll_deg``."""
    from algorithms.geometry.transforms import homogeneous, rot_z

    return np.asarray(base_T_cam, dtype=np.float64) @ homogeneous(
        rot_z(np.radians(roll_deg)), np.zeros(3)
    )


def viewpoint_ik(
    world: PlanningWorld, base_T_cam: NDArray, rolls_deg: tuple[float, ...] = FALLBACK_ROLLS_DEG
) -> ViewpointIK:
    """All IK solutions placing the RGB-D camera at ``base_T_cam`` (eq. (2) inverted:
    ``base_T_tcp = base_T_cam @ cam_T_tcp``) that the planner's world deems valid.

    The seed fixes the camera's roll by its hemisphere rule; when no configuration reaches
    that pose, the same view turned about the optical axis by each of ``rolls_deg`` is tried
    in turn (it sees the same surfaces; the image is rotated). ``base_T_cam`` of the result
    is the pose actually used.
    """
    reasons = []
    for roll in (0.0, *rolls_deg):
        pose = _rolled(base_T_cam, roll)
        sols = ik_all(pose @ world.rgbd_T_tcp, limits=world.model.joint_limits_rad)
        if len(sols) == 0:
            reasons.append("out of the arm's reach")
            continue
        ok = np.array([world.is_valid(q) for q in sols], dtype=bool)
        if ok.any():
            return ViewpointIK(pose, sols[ok])
        reasons.append(f"all {len(sols)} IK solutions collide with known geometry")
    why = (
        reasons[0]
        if len(set(reasons)) == 1
        else "; ".join(
            f"roll {r:+.0f}°: {w}" for r, w in zip((0.0, *rolls_deg), reasons, strict=True)
        )
    )
    return ViewpointIK(np.asarray(base_T_cam), np.zeros((0, 6)), why)


def seed_planner_rng(seed: int) -> None:
    """Seed OMPL's process-global RNG for a run (quietly: OMPL logs an error on a re-seed,
    which is harmless here because every run builds its planners after seeding)."""
    set_ompl_log_level("none")
    seed_ompl(seed)
    set_ompl_log_level("warn")


def make_planner(world: PlanningWorld, cfg: AcquisitionConfig) -> JointSpacePlanner:
    """An OMPL planner over the arm's joint box checking motions every
    :data:`MOTION_CHECK_STEP_RAD`, its own straight-motion checks batched
    (:meth:`PlanningWorld.states_valid`: the same states, the same answers)."""
    lim = world.model.joint_limits_rad
    extent = float(np.linalg.norm(lim[:, 1] - lim[:, 0]))
    return JointSpacePlanner(
        world.is_valid,
        lim[:, 0],
        lim[:, 1],
        planner=cfg.planner,
        range_rad=PLANNER_RANGE_RAD,
        motion_check_resolution=MOTION_CHECK_STEP_RAD / extent,
        states_valid=world.states_valid,
    )


@dataclass(frozen=True)
class PathPlan:
    waypoints: NDArray[np.float64]
    planning_time_s: float
    planner: str


def plan_path(
    planner: JointSpacePlanner, start: NDArray, goal: NDArray, cfg: AcquisitionConfig
) -> PathPlan:
    """A collision-free joint path or :class:`PlanningError` (time-out, invalid endpoints)."""
    t0 = time.perf_counter()
    try:
        result = planner.plan(
            start,
            goal,
            time_limit_s=cfg.planner_time_s,
            simplify_time_s=min(SIMPLIFY_TIME_S, cfg.planner_time_s),
        )
    except PlanningFailure as exc:
        raise PlanningError(f"path planning failed ({exc.reason}): {exc}") from exc
    return PathPlan(np.asarray(result.waypoints), time.perf_counter() - t0, result.planner)
