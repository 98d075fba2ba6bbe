"""Names, prefixes and geom groups shared by the scene, the simulator and the sensors."""

from __future__ import annotations

VISUAL_GROUP = 2
"""MuJoCo geom group of visual geometry (what cameras see)."""
COLLISION_GROUP = 3
"""MuJoCo geom group of collision geometry (capsules, boxes, convex hulls)."""

ARM_PREFIX = "ur5/"
UGV_PREFIX = "ugv/"
PLANT_PREFIX = "plant/"
POT_PREFIX = "pot/"
REF_PREFIX = "ref/"

PLANT_SURFACE_GEOM = "plant/surface"
"""The plant's render mesh: its faces are ``Plant.mesh.triangles`` in order."""
PLANT_BACKFACE_GEOM = "plant/backface"
"""The same faces with reversed winding, so MuJoCo's OpenGL preview shows leaf undersides.
Sensors skip it (ray casting is double-sided already)."""
HEMISPHERE_GEOM = "ref/hemisphere"
PANEL_GEOM = "ref/panel"
GROUND_GEOM = "ground"

TCP_SITE = ARM_PREFIX + "flange"
RGBD_SITE = ARM_PREFIX + "rgbd_cam"
MS_SITE = ARM_PREFIX + "ms_cam"
ARM_BASE_BODY = ARM_PREFIX + "base"

# contype / conaffinity bits: the arm collides with itself and with everything else; static
# scene geometry and the plant do not collide with one another (they are all static anyway).
ARM_CONTYPE, ARM_CONAFFINITY = 1, 1 | 2
ENV_CONTYPE, ENV_CONAFFINITY = 2, 1
