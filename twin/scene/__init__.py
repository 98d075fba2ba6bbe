"""Scene assembly with ``mujoco.MjSpec`` from a scenario: UGV, UR5, sensor head, pot, plant,
Teflon hemisphere, flat reference panel and ground."""

from twin.scene.builder import Scene, build_scene

__all__ = ["Scene", "build_scene"]
