"""Collision queries of arm configurations against a compiled scene (MuJoCo narrow phase).

The robot's own collision model: the planner asks it without the plant (what a real robot
knows), the twin's referee (:mod:`twin.sim.arm`) with the plant's ground-truth hulls.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from twin.errors import KinematicsError

if TYPE_CHECKING:
    from algorithms.neref.shadow import Occluders
    from twin.scene import Scene


class CollisionQuery:
    """Answers "does configuration q collide?" on a private ``MjData``.

    Two views of the world: ``include_plant=False`` is what a planner may know (self-collision
    and the static geometry: UGV, ground, pot, stands, references); ``include_plant=True`` adds
    the plant's ground-truth hulls, which only the twin's referee may use.
    """

    def __init__(self, scene: Scene, plant_geometry: bool = True) -> None:
        """``plant_geometry=False`` builds the planner's query on a copy of the model whose
        plant hulls take no part in collision at all (cheaper than filtering their contacts:
        MuJoCo skips them in the broad phase); ``include_plant`` then has no effect."""
        import copy

        import mujoco

        self._mj = mujoco
        self.scene = scene
        model = scene.model
        if not plant_geometry:
            model = copy.copy(scene.model)
            model.geom_contype[scene.plant_collision_geoms] = 0
            model.geom_conaffinity[scene.plant_collision_geoms] = 0
        self._data = mujoco.MjData(model)
        self._plant = np.zeros(scene.model.ngeom, dtype=bool)
        self._plant[scene.plant_collision_geoms] = True
        self.limits = scene.joint_limits_rad
        self._mid = self.limits.mean(axis=1)
        self._half = 0.5 * (self.limits[:, 1] - self.limits[:, 0])
        self._adr = scene.arm_qpos_adr
        self._model = model
        self._kinematics = mujoco.mj_kinematics
        self._collision = mujoco.mj_collision
        self._base_T_world = scene.world_T_base.inverse()
        self._templates: dict[float, tuple[NDArray, NDArray, NDArray]] = {}
        self._posed: NDArray[np.float64] | None = None
        """The configuration ``_data`` holds kinematics of (set by :meth:`_set`)."""

    def _set(self, q: NDArray) -> None:
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (6,):
            raise KinematicsError(f"a configuration has 6 joint angles, got shape {q.shape}")
        self._data.qpos[self._adr] = q
        self._kinematics(self._model, self._data)
        self._collision(self._model, self._data)
        self._posed = q.copy()

    def contacts(self, q: NDArray, include_plant: bool = False) -> list[tuple[str, str, float]]:
        """Penetrating contacts at ``q`` as (geom name, geom name, distance [m])."""
        self._set(q)
        out = []
        for c in self._data.contact[: self._data.ncon]:
            if c.dist > 0:
                continue
            if not include_plant and (self._plant[c.geom1] or self._plant[c.geom2]):
                continue
            out.append(
                (
                    self.scene.geom_name(int(c.geom1)),
                    self.scene.geom_name(int(c.geom2)),
                    float(c.dist),
                )
            )
        return out

    def in_collision(
        self, q: NDArray, include_plant: bool = False, allowance_m: float = 0.0
    ) -> bool:
        """True if ``q`` is outside the joint limits or a contact penetrates deeper than
        ``allowance_m`` [m].

        The arm's collision geoms are inflated by ``arm.collision_margin_m``: the planner
        asks with no allowance (it keeps that margin free); the referee that counts real
        collisions allows the margin, since only a penetration beyond it touches the arm.
        """
        qa = np.asarray(q, dtype=np.float64)
        if (np.abs(qa - self._mid) > self._half).any():  # outside the joint limits
            return True
        self._set(qa)  # the hot path of every planner check: keep it lean
        d = self._data
        if d.ncon == 0:
            return False
        con = d.contact
        deep = con.dist <= -allowance_m
        if not include_plant:
            deep &= ~(self._plant[con.geom1] | self._plant[con.geom2])
        return bool(deep.any())

    def _pose_kinematics(self, q: NDArray) -> None:
        """Forward kinematics only (no collision detection) at ``q`` [rad], skipped when the
        model is already posed there."""
        qa = np.asarray(q, dtype=np.float64)
        if self._posed is None or not np.array_equal(self._posed, qa):
            self._data.qpos[self._adr] = qa
            self._kinematics(self._model, self._data)
            self._posed = qa.copy()

    def arm_spheres(
        self, q: NDArray, spacing_m: float = 0.02
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Spheres covering the arm's collision geoms at ``q``: centres (N, 3) and radii (N,)
        [m], in the arm's *base* frame (where the occupancy map lives).

        Capsules and cylinders become spheres of their radius along the axis every
        ``spacing_m``; boxes become spheres of their half-diagonal in the box's cross-section
        along the longest axis. Conservative: the union covers each geom. The spheres' places
        in their geom's frame are worked out once per spacing; a call poses them.
        """
        self._pose_kinematics(q)
        geom, local, radii = self._sphere_template(float(spacing_m))
        d = self._data
        rot = d.geom_xmat[geom].reshape(-1, 3, 3)
        world = d.geom_xpos[geom] + np.einsum("sij,sj->si", rot, local)
        return self._base_T_world.apply(world), radii

    def sweep_spheres(
        self, configurations: NDArray, spacing_m: float = 0.02
    ) -> tuple[int, NDArray[np.float64], NDArray[np.float64]]:
        """Along configurations (S, 6) [rad], in order: the index of the first that
        :meth:`in_collision` (no plant, no allowance), or -1 when none does, with the
        :meth:`arm_spheres` of every configuration (centres (S·N, 3), radii (S·N,) [m],
        base frame, configuration after configuration; empty when one collides). One
        kinematics pass per configuration serves both, and the spheres are posed in one
        batch (what a straight-move check asks)."""
        qs = np.array(configurations, dtype=np.float64).reshape(-1, 6)  # a private copy
        geom, local, radii = self._sphere_template(float(spacing_m))
        n = qs.shape[0]
        pos = np.empty((n, geom.shape[0], 3))
        rot = np.empty((n, geom.shape[0], 9))
        # :meth:`in_collision` (no plant, no allowance) of every sample, inlined: the joint
        # limits judged for all samples at once, then one kinematics + collision pass each
        outside = (np.abs(qs - self._mid) > self._half).any(axis=1)
        d, model, adr, plant = self._data, self._model, self._adr, self._plant
        kinematics, collision = self._kinematics, self._collision
        for i in range(n):
            if outside[i]:
                return i, np.zeros((0, 3)), np.zeros(0)
            d.qpos[adr] = qs[i]
            kinematics(model, d)
            collision(model, d)
            self._posed = qs[i]  # a row of the private copy: never written again
            if d.ncon:
                con = d.contact
                if ((con.dist <= -0.0) & ~(plant[con.geom1] | plant[con.geom2])).any():
                    return i, np.zeros((0, 3)), np.zeros(0)
            pos[i] = d.geom_xpos[geom]
            rot[i] = d.geom_xmat[geom]
        world = pos + np.einsum("snij,nj->sni", rot.reshape(*rot.shape[:2], 3, 3), local)
        return -1, self._base_T_world.apply(world.reshape(-1, 3)), np.tile(radii, n)

    def arm_primitives(self, q: NDArray) -> Occluders:
        """The arm's collision geoms at ``q`` [rad] as convex primitives in the arm's *base*
        frame [m] (:class:`algorithms.neref.shadow.Occluders`): capsules as they are,
        cylinders as the capsule of their axis (which covers them), boxes as oriented boxes,
        anything else as its bounding sphere. Sizes are the collision model's (grown by
        ``arm.collision_margin_m``)."""
        from algorithms.neref.shadow import Occluders

        self._pose_kinematics(q)
        mj, m, d = self._mj, self._model, self._data
        capsule, cylinder = int(mj.mjtGeom.mjGEOM_CAPSULE), int(mj.mjtGeom.mjGEOM_CYLINDER)
        box = int(mj.mjtGeom.mjGEOM_BOX)
        b_T_w = self._base_T_world.matrix
        rot_b, off_b = b_T_w[:3, :3], b_T_w[:3, 3]
        cap_a, cap_b, cap_r, box_c, box_r, box_h, sph_c, sph_r = ([] for _ in range(8))
        for g in self.scene.arm_collision_geoms:
            gtype = int(m.geom_type[g])
            pos = rot_b @ d.geom_xpos[g] + off_b
            rot = rot_b @ d.geom_xmat[g].reshape(3, 3)
            size = m.geom_size[g]
            if gtype in (capsule, cylinder):
                half = rot[:, 2] * float(size[1])
                cap_a.append(pos - half)
                cap_b.append(pos + half)
                cap_r.append(float(size[0]))
            elif gtype == box:
                box_c.append(pos)
                box_r.append(rot)
                box_h.append(np.asarray(size[:3], np.float64))
            else:
                sph_c.append(pos)
                sph_r.append(float(m.geom_rbound[g]))
        return Occluders(
            capsule_a=np.reshape(cap_a, (-1, 3)),
            capsule_b=np.reshape(cap_b, (-1, 3)),
            capsule_r=np.asarray(cap_r, np.float64),
            box_centre=np.reshape(box_c, (-1, 3)),
            box_rot=np.reshape(box_r, (-1, 3, 3)),
            box_half=np.reshape(box_h, (-1, 3)),
            sphere_c=np.reshape(sph_c, (-1, 3)),
            sphere_r=np.asarray(sph_r, np.float64),
        )

    def _sphere_template(
        self, spacing_m: float
    ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """(geom id, centre in the geom's frame [m], radius [m]) of every covering sphere."""
        cached = self._templates.get(spacing_m)
        if cached is not None:
            return cached
        mj, m = self._mj, self._model
        capsule, cylinder = int(mj.mjtGeom.mjGEOM_CAPSULE), int(mj.mjtGeom.mjGEOM_CYLINDER)
        geoms, local, radii = [], [], []
        for g in self.scene.arm_collision_geoms:
            size = m.geom_size[g]
            gtype = int(m.geom_type[g])  # a numpy int never equals a pybind enum member
            if gtype in (capsule, cylinder):
                k, half = 2, float(size[1])
                # cylinders: spheres of radius √(r²+s²) so the flat ends are covered too
                rad = float(size[0]) if gtype == capsule else float(np.hypot(size[0], spacing_m))
            elif gtype == int(mj.mjtGeom.mjGEOM_BOX):
                k = int(np.argmax(size[:3]))
                half = float(size[k])
                rad = float(
                    np.hypot(float(np.hypot(*[size[i] for i in range(3) if i != k])), spacing_m / 2)
                )
            else:  # spheres and anything else: its bounding sphere
                geoms.append(int(g))
                local.append(np.zeros(3))
                radii.append(float(m.geom_rbound[g]))
                continue
            n = max(2, int(np.ceil(2 * half / spacing_m)) + 1)
            for t in np.linspace(-half, half, n):
                offset = np.zeros(3)
                offset[k] = t
                geoms.append(int(g))
                local.append(offset)
                radii.append(rad)
        out = (np.asarray(geoms, dtype=np.int64), np.asarray(local), np.asarray(radii))
        self._templates[spacing_m] = out
        return out

    def path_collisions(
        self,
        waypoints: NDArray,
        resolution_rad: float = 0.001,
        include_plant: bool = True,
        allowance_m: float = 0.0,
    ) -> int:
        """Number of colliding samples along a piecewise-linear joint path.

        Segments are sampled so consecutive samples differ by at most ``resolution_rad`` in
        every joint (the architecture notes: 0.002 rad let brief collisions through). Each
        sample is judged as :meth:`in_collision` judges it (the joint limits for all samples
        at once, then one kinematics and collision pass each, in a lean loop: the referee's
        hot path); a test compares the count with :meth:`in_collision` sample by sample.
        """
        w = np.asarray(waypoints, dtype=np.float64)
        parts = [w[:1]] if len(w) == 1 else []
        for a, b in itertools.pairwise(w):
            n = max(1, int(np.ceil(np.max(np.abs(b - a)) / resolution_rad)))
            t = np.linspace(0.0, 1.0, n + 1)[1:]
            parts.append(a + t[:, None] * (b - a))
        if not parts:
            return 0
        qs = np.concatenate(parts)
        outside = (np.abs(qs - self._mid) > self._half).any(axis=1)  # colliding, as in_collision
        hits = int(np.count_nonzero(outside))
        inside = np.flatnonzero(~outside)
        d, model, adr, plant = self._data, self._model, self._adr, self._plant
        kinematics, collision = self._kinematics, self._collision
        for i in inside:
            d.qpos[adr] = qs[i]
            kinematics(model, d)
            collision(model, d)
            if d.ncon:
                con = d.contact
                deep = con.dist <= -allowance_m
                if not include_plant:
                    deep &= ~(plant[con.geom1] | plant[con.geom2])
                hits += bool(deep.any())
        if inside.size:
            self._posed = qs[inside[-1]].copy()
        return hits
