"""The robot's MuJoCo parts: the UR5 from its DH chain, the UGV, and the sensor head.

Importing this package does not import ``mujoco``; the builders import it when called.
"""

from twin.robot.sensor_head import (
    MS_CAM_SITE,
    MS_PREVIEW_CAMERA,
    RGBD_CAM_SITE,
    RGBD_PREVIEW_CAMERA,
    TCP_T_RGBD,
    add_sensor_head,
    rgbd_T_ms,
)
from twin.robot.ugv import ARM_MOUNT_SITE, CHASSIS_BODY, build_ugv
from twin.robot.ur5 import (
    BASE_BODY_NAME,
    FLANGE_BODY_NAME,
    HOME_KEY_NAME,
    JOINT_NAMES,
    LINK_NAMES,
    build_ur5,
    tcp_site_name,
)

__all__ = [
    "ARM_MOUNT_SITE",
    "BASE_BODY_NAME",
    "CHASSIS_BODY",
    "FLANGE_BODY_NAME",
    "HOME_KEY_NAME",
    "JOINT_NAMES",
    "LINK_NAMES",
    "MS_CAM_SITE",
    "MS_PREVIEW_CAMERA",
    "RGBD_CAM_SITE",
    "RGBD_PREVIEW_CAMERA",
    "TCP_T_RGBD",
    "add_sensor_head",
    "build_ugv",
    "build_ur5",
    "rgbd_T_ms",
    "tcp_site_name",
]
