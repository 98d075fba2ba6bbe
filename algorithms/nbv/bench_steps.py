"""The NBV benchmark's view steps (issue 14): baselines and alternatives to the seed's steps.

Every step proposes camera poses from what the robot sensed (:class:`SensedCloud`: the fused
cloud and, for steps with ``needs_robot_state = True``, the occupancy map, the joint state and
the candidate views with their IK reachability); only :class:`OracleStep` reads ground truth,
through its own constructor (an upper reference, never a method).

- :class:`RandomViewStep`: reachable candidates drawn at random from the view sphere;
- :class:`RingViewStep`: a fixed ring of views around the plant, equally spaced in azimuth;
- :class:`GreedyGainStep`: the next best candidate by a volumetric information gain
  (:mod:`algorithms.nbv.info_gain`), optionally minus λ times the eq. (1) joint distance from
  the arm's configuration (utility = gain / max gain − λ d, so λ is per radian of a gain
  normalised to 1);
- :class:`FrontierStep`: the candidate facing most boundary points of the fused cloud along
  their outward normals;
- :class:`SetCoverStep`: one-shot planning (SCVP-like): a greedy set cover of the estimated
  surface by candidate views, visited as one tour ordered by the acquisition;
- :class:`OracleStep`: greedy on the true coverage gain of the ground-truth surface.

Greedy steps propose one view; a strategy repeats them (one step per view) up to its budget.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from algorithms.fusion.voxel import voxel_keys
from algorithms.keys import find_keys
from algorithms.nbv.info_gain import RayGrid, view_gains
from algorithms.nbv.strategy import CandidateViews, SensedCloud, StepProposal
from algorithms.nbv.viewpoint import Viewpoint, viewpoint_on_hemisphere
from algorithms.ordering.cost import pairwise_joint_distance

VISITED_TOLERANCE_M = 0.02
"""A candidate closer than this to a visited camera position counts as visited [m]."""


def plant_centre(points: NDArray) -> NDArray[np.float64]:
    """Centre of the sensed cloud's axis-aligned box [m]."""
    return 0.5 * (points.min(axis=0) + points.max(axis=0))


def view_sphere_candidates(
    target: NDArray, radius_m: float, n: int, elevations_deg: tuple[float, float] = (5.0, 85.0)
) -> list[Viewpoint]:
    """``n`` views on the sphere of ``radius_m`` about ``target`` (3,) [m], looking at it,
    spread evenly (a Fibonacci lattice) over the elevation band ``elevations_deg``."""
    if n < 1:
        raise ValueError(f"n = {n}; allowed >= 1 candidate views")
    lo, hi = np.sin(np.radians(elevations_deg))
    k = np.arange(n) + 0.5
    z = lo + (hi - lo) * k / n
    az = np.pi * (3.0 - np.sqrt(5.0)) * k
    r = np.sqrt(1 - z**2)
    dirs = np.stack([r * np.cos(az), r * np.sin(az), z], axis=1)
    return [
        viewpoint_on_hemisphere(
            target, d, kind="nbv", sight_distance_m=radius_m, label=f"sphere {i}"
        )
        for i, d in enumerate(dirs)
    ]


def ring_viewpoints(
    target: NDArray, radius_m: float, n: int, elevation_deg: float
) -> list[Viewpoint]:
    """``n`` views at ``elevation_deg`` on a ring about ``target``, equally spaced in
    azimuth from the base's -x side (toward the robot) [m, deg]."""
    el = np.radians(elevation_deg)
    az = np.pi + 2 * np.pi * np.arange(n) / n
    dirs = np.stack(
        [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.full(n, np.sin(el))], axis=1
    )
    return [
        viewpoint_on_hemisphere(target, d, kind="nbv", sight_distance_m=radius_m, label=f"ring {i}")
        for i, d in enumerate(dirs)
    ]


def _candidates(sensed: SensedCloud, step: str) -> CandidateViews:
    if sensed.candidates is None:
        raise ValueError(
            f"step {step!r} needs the candidate views; the acquisition fills "
            "them for steps with needs_robot_state = True"
        )
    return sensed.candidates


def open_candidates(sensed: SensedCloud, step: str) -> NDArray[np.int64]:
    """Indices of the reachable candidates not yet visited."""
    cand = _candidates(sensed, step)
    ok = cand.reachable.copy()
    if sensed.visited_base_T_cam and ok.any():
        seen = np.array([t[:3, 3] for t in sensed.visited_base_T_cam])
        pos = np.array([v.position for v in cand.viewpoints])
        d, _ = cKDTree(seen).query(pos)
        ok &= d > VISITED_TOLERANCE_M
    return np.flatnonzero(ok)


def joint_distances(sensed: SensedCloud, indices: NDArray[np.int64]) -> NDArray[np.float64]:
    """eq. (1) joint distance [rad] from the arm's configuration to each candidate's nearest
    IK configuration (unwrapped: what the arm travels)."""
    if sensed.joint_state_rad is None:
        raise ValueError("the motion-cost term needs the joint state in SensedCloud")
    cand = _candidates(sensed, "motion cost")
    return np.array(
        [
            pairwise_joint_distance(
                sensed.joint_state_rad, cand.configurations[i], "unwrapped"
            ).min()
            for i in indices
        ]
    )


@dataclass(frozen=True)
class RandomViewStep:
    """``n_views`` reachable, unvisited candidates drawn uniformly from the view sphere."""

    name: str = "random"
    n_views: int = 20
    needs_robot_state: bool = True

    def propose(self, sensed: SensedCloud, rng: np.random.Generator) -> StepProposal:
        idx = open_candidates(sensed, self.name)
        pick = rng.choice(idx, size=min(self.n_views, len(idx)), replace=False)
        cand = _candidates(sensed, self.name)
        return StepProposal([cand.viewpoints[i] for i in pick])


@dataclass(frozen=True)
class RingViewStep:
    """``n_views`` views on rings about the sensed plant's box centre: alternately at the two
    ``elevations_deg``, equally spaced in azimuth (a fixed pattern, no sensing beyond the
    centre)."""

    name: str = "ring"
    n_views: int = 20
    elevations_deg: tuple[float, float] = (30.0, 60.0)

    def propose(self, sensed: SensedCloud, rng: np.random.Generator) -> StepProposal:
        centre = plant_centre(sensed.points_m)
        n_low = (self.n_views + 1) // 2
        views = ring_viewpoints(centre, sensed.sight_distance_m, n_low, self.elevations_deg[0])
        if self.n_views - n_low:
            views += ring_viewpoints(
                centre, sensed.sight_distance_m, self.n_views - n_low, self.elevations_deg[1]
            )
        return StepProposal(views)


def _best(
    sensed: SensedCloud,
    idx: NDArray[np.int64],
    gain: NDArray[np.float64],
    motion_cost_per_rad: float,
    step: str,
) -> StepProposal:
    """The candidate of highest utility: gain / max(gain) − λ · eq. (1) distance."""
    cand = _candidates(sensed, step)
    if idx.size == 0:
        return StepProposal([], ["no reachable unvisited candidate view left"])
    utility = gain / gain.max() if gain.max() > 0 else np.zeros_like(gain)
    if motion_cost_per_rad > 0:
        utility = utility - motion_cost_per_rad * joint_distances(sensed, idx)
    best = int(idx[int(np.argmax(utility))])
    return StepProposal([cand.viewpoints[best]])


@dataclass(frozen=True)
class GreedyGainStep:
    """The next best view by the information gain ``family`` over the occupancy map,
    counted inside the sensed cloud's box grown by ``roi_margin_m`` [m]."""

    name: str
    family: str
    motion_cost_per_rad: float = 0.0
    rays: RayGrid = field(default_factory=RayGrid)
    proximity_m: float = 0.06
    roi_margin_m: float = 0.05
    needs_robot_state: bool = True

    def propose(self, sensed: SensedCloud, rng: np.random.Generator) -> StepProposal:
        if sensed.occupancy is None:
            raise ValueError(f"step {self.name!r} needs the occupancy map in SensedCloud")
        idx = open_candidates(sensed, self.name)
        cand = _candidates(sensed, self.name)
        lo = sensed.points_m.min(axis=0) - self.roi_margin_m
        hi = sensed.points_m.max(axis=0) + self.roi_margin_m
        gain = view_gains(
            self.family,
            sensed.occupancy,
            np.array([cand.viewpoints[i].pose for i in idx]).reshape(-1, 4, 4),
            self.rays,
            lo,
            hi,
            self.proximity_m,
        )
        return _best(sensed, idx, gain, self.motion_cost_per_rad, self.name)


def boundary_points(
    points: NDArray, k: int = 16, ratio: float = 0.35
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Boundary points of a surface cloud and their outward in-surface directions.

    A point is on the boundary when the centroid of its ``k`` neighbours lies farther than
    ``ratio`` × their mean distance from it (a one-sided neighbourhood); the direction from
    that centroid to the point points off the surface's edge. Returns the indices and the
    (B, 3) unit directions.
    """
    tree = cKDTree(points)
    dist, nn = tree.query(points, k=min(k, len(points)))
    offset = points - points[nn].mean(axis=1)
    norm = np.linalg.norm(offset, axis=1)
    edge = norm > ratio * dist[:, 1:].mean(axis=1)
    return np.flatnonzero(edge), offset[edge] / np.maximum(norm[edge], 1e-12)[:, None]


@dataclass(frozen=True)
class FrontierStep:
    """The candidate that faces most boundary points of the fused cloud: a boundary point
    counts for a view when the view lies within ``cone_deg`` of the point's frontier
    direction (its outward edge direction tilted up to the surface normal's side of the
    plant, here their mean), i.e. where the unseen continuation of the surface would be."""

    name: str = "frontier"
    cone_deg: float = 60.0
    needs_robot_state: bool = True

    def propose(self, sensed: SensedCloud, rng: np.random.Generator) -> StepProposal:
        idx = open_candidates(sensed, self.name)
        cand = _candidates(sensed, self.name)
        pts = sensed.points_m
        edge, outward = boundary_points(pts)
        centre = plant_centre(pts)
        radial = pts[edge] - centre
        radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-12)
        frontier = outward + radial
        frontier /= np.maximum(np.linalg.norm(frontier, axis=1, keepdims=True), 1e-12)
        cos_cone = np.cos(np.radians(self.cone_deg))
        gain = np.zeros(len(idx))
        for n, i in enumerate(idx):
            to_cam = cand.viewpoints[i].position - pts[edge]
            to_cam /= np.maximum(np.linalg.norm(to_cam, axis=1, keepdims=True), 1e-12)
            gain[n] = np.count_nonzero(np.einsum("ij,ij->i", to_cam, frontier) > cos_cone)
        return _best(sensed, idx, gain, 0.0, self.name)


def estimated_surface(points: NDArray, axis_xy: NDArray) -> NDArray[np.float64]:
    """The surface as estimated from a first observation: the sensed points and their copy
    turned 180° about the vertical axis through ``axis_xy`` (2,) [m] (a plant is roughly
    symmetric about its stem), so the unseen far side is part of what to cover."""
    turned = points.copy()
    turned[:, :2] = 2 * np.asarray(axis_xy)[None, :] - points[:, :2]
    return np.concatenate([points, turned])


@dataclass(frozen=True)
class SetCoverStep:
    """One-shot view planning (SCVP-like, after Pan et al.): the estimated surface
    (:func:`estimated_surface`) voxelised at ``voxel_m``; a candidate covers a voxel when the
    voxel lies within ``cone_deg`` of its optical axis and faces it (the voxel's direction
    from the plant centre is within 90° of the view's); a greedy set cover picks views until
    ``cover_share`` of the voxels are covered or ``max_views`` are chosen. The acquisition
    orders them into one tour (HPSO, eq. (1))."""

    name: str = "scvp"
    max_views: int = 20
    voxel_m: float = 0.01
    cone_deg: float = 29.5
    cover_share: float = 0.99
    needs_robot_state: bool = True

    def propose(self, sensed: SensedCloud, rng: np.random.Generator) -> StepProposal:
        idx = open_candidates(sensed, self.name)
        cand = _candidates(sensed, self.name)
        centre = plant_centre(sensed.points_m)
        surface = estimated_surface(sensed.points_m, centre[:2])
        vox = np.unique(np.floor(surface / self.voxel_m).astype(np.int64), axis=0)
        pts = (vox + 0.5) * self.voxel_m
        out = pts - centre
        out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)
        cos_cone = np.cos(np.radians(self.cone_deg))
        covers = np.zeros((len(idx), len(pts)), dtype=bool)
        for n, i in enumerate(idx):
            vp = cand.viewpoints[i]
            ray = pts - vp.position
            ray /= np.linalg.norm(ray, axis=1, keepdims=True)
            covers[n] = (ray @ vp.optical_axis > cos_cone) & (
                np.einsum("ij,ij->i", -ray, out) > 0.0
            )
        chosen: list[int] = []
        covered = np.zeros(len(pts), dtype=bool)
        while len(chosen) < min(self.max_views, len(idx)):
            new = (covers & ~covered).sum(axis=1)
            new[chosen] = -1
            best = int(np.argmax(new))
            if new[best] <= 0:
                break
            chosen.append(best)
            covered |= covers[best]
            if covered.mean() >= self.cover_share:
                break
        return StepProposal(
            [cand.viewpoints[idx[c]] for c in chosen],
            [
                f"set cover: {len(chosen)} views cover {covered.mean():.3f} of "
                f"{len(pts)} estimated surface voxels"
            ],
        )


def visible_points(
    points_base: NDArray,
    base_T_cam: NDArray,
    rays: RayGrid,
    depth_range_m: tuple[float, float],
    pixels: tuple[int, int] = (160, 104),
    tolerance_m: float = 0.005,
) -> NDArray[np.bool_]:
    """Which of ``points_base`` (N, 3) a pinhole camera at ``base_T_cam`` sees: inside its
    field of view and depth range, and within ``tolerance_m`` of the nearest point in their
    pixel of a ``pixels`` z-buffer (a point-splat occlusion test)."""
    t = np.asarray(base_T_cam)
    p = (points_base - t[:3, 3]) @ t[:3, :3]
    z = p[:, 2]
    w, h = pixels
    fx = (w / 2) / np.tan(np.radians(rays.hfov_deg) / 2)
    fy = (h / 2) / np.tan(np.radians(rays.vfov_deg) / 2)
    ok = (z > depth_range_m[0]) & (z < depth_range_m[1])
    u = np.full(len(p), -1, dtype=np.int64)
    v = np.full(len(p), -1, dtype=np.int64)
    u[ok] = np.floor(fx * p[ok, 0] / z[ok] + w / 2).astype(np.int64)
    v[ok] = np.floor(fy * p[ok, 1] / z[ok] + h / 2).astype(np.int64)
    ok &= (u >= 0) & (u < w) & (v >= 0) & (v < h)
    flat = v[ok] * w + u[ok]
    zbuf = np.full(w * h, np.inf)
    np.minimum.at(zbuf, flat, z[ok])
    seen = np.zeros(len(p), dtype=bool)
    seen[np.flatnonzero(ok)] = z[ok] <= zbuf[flat] + tolerance_m
    return seen


def ground_truth_voxels(
    gt_points_m: NDArray, voxel_m: float
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The distinct (sorted) packed voxel keys of the (N, 3) samples ``gt_points_m`` [m] on
    the grid of edge ``voxel_m`` [m] at the frame origin, and each sample's index into them."""
    keys, index = np.unique(voxel_keys(gt_points_m, voxel_m), return_inverse=True)
    return keys, index.ravel()


@dataclass(frozen=True)
class OracleStep:
    """UPPER REFERENCE, not a method: the candidate that adds the most ground-truth coverage
    voxels (``voxel_m``) not yet covered by the sensed cloud, by :func:`visible_points` on the
    true surface samples ``gt_points_m`` (base frame), handed over by sim-only code."""

    gt_points_m: NDArray[np.float64]
    name: str = "oracle"
    voxel_m: float = 0.005
    depth_range_m: tuple[float, float] = (0.45, 3.86)
    rays: RayGrid = field(default_factory=RayGrid)
    needs_robot_state: bool = True

    gt_voxels: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None
    """:func:`ground_truth_voxels` of ``gt_points_m`` at ``voxel_m`` (worked out here when
    None; the steps of one oracle run share it)."""

    def __post_init__(self) -> None:
        if self.gt_voxels is None:
            object.__setattr__(
                self, "gt_voxels", ground_truth_voxels(self.gt_points_m, self.voxel_m)
            )

    def gains(self, sensed: SensedCloud, idx: NDArray[np.int64]) -> NDArray[np.float64]:
        """New ground-truth coverage voxels of each candidate in ``idx``: the distinct voxels
        of the samples :func:`visible_points` finds from it that hold no sensed point."""
        cand = _candidates(sensed, self.name)
        assert self.gt_voxels is not None  # set in __post_init__
        gt_keys, gt_index = self.gt_voxels
        covered = np.zeros(len(gt_keys), dtype=bool)
        if len(sensed.points_m):
            at, found = find_keys(gt_keys, voxel_keys(sensed.points_m, self.voxel_m))
            covered[at[found]] = True
        out = np.zeros(len(idx))
        seen = np.zeros_like(covered)
        for n, i in enumerate(idx):
            vis = visible_points(
                self.gt_points_m, cand.viewpoints[i].pose, self.rays, self.depth_range_m
            )
            # the distinct voxels of the visible samples, marked rather than sorted
            seen[:] = False
            seen[gt_index[vis]] = True
            out[n] = np.count_nonzero(seen & ~covered)
        return out

    def propose(self, sensed: SensedCloud, rng: np.random.Generator) -> StepProposal:
        idx = open_candidates(sensed, self.name)
        return _best(sensed, idx, self.gains(sensed, idx), 0.0, self.name)
