"""UR arm kinematics: standard-DH forward kinematics and the closed-form inverse (pure numpy)."""

from algorithms.kinematics.ur_dh import (
    JOINT_NAMES,
    UR3_DH,
    UR5_DH,
    UR5_JOINT_LIMITS_RAD,
    UR10_DH,
    DHParams,
    check_joint_limits,
    fk,
    fk_all,
    fk_batch,
)
from algorithms.kinematics.ur_ik import (
    ik_all,
    ik_batch,
    ik_nearest,
    ik_nearest_batch,
    is_reachable,
)

__all__ = [
    "JOINT_NAMES",
    "UR3_DH",
    "UR5_DH",
    "UR5_JOINT_LIMITS_RAD",
    "UR10_DH",
    "DHParams",
    "check_joint_limits",
    "fk",
    "fk_all",
    "fk_batch",
    "ik_all",
    "ik_batch",
    "ik_nearest",
    "ik_nearest_batch",
    "is_reachable",
]
