"""Reference-oriented NBV: viewpoints around the Teflon hemisphere and their ordering
(seed §2.2, last paragraph; §3.1.2, Fig. 6).

Seed, §2.2: "We selected viewpoints at an angular interval of 15° on a hemisphere located at
0.5 m from the reference. [...] We also used HPSO and RRT algorithms for sorting and path
planning among reachable viewpoints." §3.1.2: 79 viewpoints were reachable; HPSO lowered the
eq. (1) fitness from 191 to 100 rad in 93 s after 5000 iterations; the arm executed the sorted
tour in 184 s and the unsorted one in 215 s (1.55 rad/s).

The viewpoint grid (:func:`reference_directions`), in the *world* frame, about the
hemisphere's axis (world +z, the dome is up):

* elevation rings :data:`REFERENCE_ELEVATIONS_DEG` = 15°, 30°, 45°, 60°, 75° above the
  hemisphere's base plane, each with azimuths 0°, 15°, ..., 345° (24 views), azimuth measured
  counter-clockwise about world +z from world +x;
* the pole (elevation 90°) once, with azimuth 0 (121 viewpoints in all);
* elevation 0° (the base plane, the camera level with the hemisphere's rim) is not used by
  default: the dome is then seen edge-on above its stand. Pass ``elevations_deg`` to change
  the rings.

Every camera sits at ``sight_distance_m`` (0.5 m) from the centre of the hemisphere's flat base
(``layout.hemisphere_position_m``, world), which is the centre of its sphere, and is oriented by
the seed's rule (:func:`algorithms.nbv.viewpoint_on_hemisphere`, §2.1.2): z toward the centre,
x along the meridian (the base-plane radius at the viewpoint's longitude, made perpendicular
to z), y = z × x. At the pole x is world +x. Poses are ``base_T_cam`` (OpenCV camera frame),
converted from the world with ``scene.world_T_base``.

A viewpoint is *reachable* when the UR5 has an IK solution for it (through the hand-eye
transform, eq. (2)/(3)) that is inside the joint limits and free of self-collision and of the
known static geometry (:func:`twin.pipeline.planning.viewpoint_ik`).

The ordering experiment (:func:`run_reference_experiment`) orders the reachable views from
the arm's home configuration by HPSO (the scenario's iterations, and the seed's 5000), by the
generation order ("unsorted": ring by ring, azimuth ascending), nearest neighbour and 2-opt,
all on eq. (1) (:func:`twin.pipeline.tour.order_viewpoints`); then plans every leg with
RRT(-Connect) in a planning world of the static geometry only (no occupancy map: the reference
stand is known, there is no plant to observe) and drives a :class:`~twin.sim.arm.SimArm` along
it at the joint-speed limit (:func:`twin.pipeline.tour.execute_tour`), whose referee counts
collisions against everything in the scene.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from algorithms.motion import JointSpacePlanner, PlanningFailure
from algorithms.nbv import Viewpoint, viewpoint_on_hemisphere
from algorithms.ordering import (
    MAX_EXACT_VIEWPOINTS,
    OrderingProblem,
    OrderingResult,
    exact,
    two_opt,
)
from twin.errors import PlanningError
from twin.outputs import atomic_write
from twin.pipeline.planning import PlanningWorld, ViewpointIK, make_planner, viewpoint_ik
from twin.pipeline.tour import MAX_CANDIDATES, TourResult, execute_tour, order_viewpoints

if TYPE_CHECKING:
    from twin.config import AcquisitionConfig
    from twin.scene import Scene

FloatArray = NDArray[np.float64]

#: Elevation rings above the hemisphere's base plane [deg]; 90 is the pole (one view).
REFERENCE_ELEVATIONS_DEG: tuple[float, ...] = (15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
#: Azimuth step on every ring [deg] (seed §2.2: 15°).
REFERENCE_AZIMUTH_STEP_DEG = 15.0
#: Reachable reference viewpoints on the seed's rig (§3.1.2).
SEED_REACHABLE_VIEWS = 79
#: HPSO iterations the seed ran on the reference views (§3.1.2, Fig. 6b).
SEED_HPSO_ITERATIONS = 5000
#: The orderings the experiment compares: name -> :data:`twin.pipeline.tour.OrderingMethod`.
#: ``"hpso"`` runs ``cfg.hpso_iterations``; ``"hpso_seed"`` the seed's 5000 (figure).
EXPERIMENT_METHODS: tuple[str, ...] = ("unsorted", "nearest", "2opt", "hpso", "hpso_seed")
#: RRT time the connectivity check gives each unreached component [s].
CONNECT_TIME_S = 0.1
#: Time limit of the quick neighbour connections of the connectivity check [s].
CONNECT_QUICK_S = 0.005
#: Nearest configurations each configuration is tried against in the connectivity check.
CONNECT_NEIGHBOURS = 8
#: Largest joint distance of a quick neighbour connection in the connectivity check [rad].
CONNECT_RADIUS_RAD = 1.5
#: Random-start 2-opt runs that :func:`best_known_ordering` adds to the pool.
BEST_KNOWN_RESTARTS = 16
_ANGLE_TOL_DEG = 1e-9


def _label(elevation_deg: float, azimuth_deg: float) -> str:
    return f"ref el={elevation_deg:g} az={azimuth_deg:g}"


def reference_directions(elevations_deg: Sequence[float] = REFERENCE_ELEVATIONS_DEG,
                         azimuth_step_deg: float = REFERENCE_AZIMUTH_STEP_DEG
                         ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The viewpoint grid as unit directions from the hemisphere's centre, world frame.

    Returns ``(directions (N, 3), elevation_deg (N,), azimuth_deg (N,))`` in generation
    order: rings by the given (ascending) elevations, azimuths ``0, step, ...`` below 360°
    counter-clockwise about world +z from world +x; an elevation of 90° (the pole) gives one
    direction with azimuth 0. Elevations must be distinct, in ``[0, 90]`` [deg]; the step must
    divide 360° into whole steps, ``0 < step <= 180`` [deg].
    """
    els = np.asarray(elevations_deg, dtype=np.float64).reshape(-1)
    if els.size == 0 or not np.all(np.isfinite(els)) or np.any(els < 0) or np.any(els > 90):
        raise ValueError(f"elevations_deg must be 1+ finite angles in [0, 90] deg, got "
                         f"{list(elevations_deg)!r}")
    if np.unique(els).size != els.size or np.any(np.diff(els) <= 0):
        raise ValueError(f"elevations_deg must be strictly ascending and distinct, got "
                         f"{els.tolist()}")
    step = float(azimuth_step_deg)
    n_az = 360.0 / step if np.isfinite(step) and step > 0 else np.nan
    if not (0 < step <= 180) or abs(n_az - round(n_az)) > 1e-9:
        raise ValueError(f"azimuth_step_deg must divide 360 deg into whole steps and lie in "
                         f"(0, 180] deg, got {azimuth_step_deg!r}")
    el_out: list[float] = []
    az_out: list[float] = []
    for el in els:
        azs = [0.0] if abs(el - 90.0) < _ANGLE_TOL_DEG else [k * step for k in
                                                               range(round(n_az))]
        el_out += [float(el)] * len(azs)
        az_out += azs
    e, a = np.radians(el_out), np.radians(az_out)
    dirs = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=1)
    pole = np.isclose(np.asarray(el_out), 90.0, atol=_ANGLE_TOL_DEG)
    dirs[pole] = (0.0, 0.0, 1.0)
    return dirs, np.asarray(el_out), np.asarray(az_out)


def hemisphere_centre_base(scene: Scene) -> FloatArray:
    """Centre of the Teflon hemisphere's flat base (its sphere centre) in the base frame [m]."""
    c_world = np.asarray(scene.scenario.layout.hemisphere_position_m, dtype=np.float64)
    return scene.world_T_base.inverse().apply(c_world[None, :])[0]


def reference_viewpoints(scene: Scene, cfg: AcquisitionConfig, *,
                         elevations_deg: Sequence[float] = REFERENCE_ELEVATIONS_DEG,
                         azimuth_step_deg: float = REFERENCE_AZIMUTH_STEP_DEG
                         ) -> list[Viewpoint]:
    """The seed's reference viewpoints (§2.2) around the scene's Teflon hemisphere.

    One :class:`~algorithms.nbv.Viewpoint` per direction of :func:`reference_directions`,
    at ``cfg.sight_distance_m`` [m] from the hemisphere's centre, looking at it, oriented by the
    seed's rule about the hemisphere's axis (world +z) with longitude 0 along world +x; poses
    ``base_T_cam`` [m]. ``target`` is the centre, ``label`` ``"ref el=<deg> az=<deg>"``.
    ``kind`` is ``"fvp"``: the Viewpoint kinds have no reference kind yet, and these are
    fixed (not adaptive) viewpoints.
    """
    dirs_w, els, azs = reference_directions(elevations_deg, azimuth_step_deg)
    base_R_world = scene.world_T_base.inverse().rotation
    centre = hemisphere_centre_base(scene)
    axis = base_R_world @ np.array([0.0, 0.0, 1.0])
    lon0 = base_R_world @ np.array([1.0, 0.0, 0.0])
    return [viewpoint_on_hemisphere(centre, base_R_world @ u, kind="ref", axis=axis,
                                    sight_distance_m=cfg.sight_distance_m, reference=lon0,
                                    label=_label(el, az))
            for u, el, az in zip(dirs_w, els, azs, strict=True)]


@dataclass(frozen=True)
class ReferenceView:
    """A reference viewpoint and its IK result (collision-free configurations, or why none)."""

    viewpoint: Viewpoint
    ik: ViewpointIK

    @property
    def reachable(self) -> bool:
        return self.ik.reachable

    @property
    def configurations(self) -> FloatArray:
        """Collision-free IK configurations (K, 6) [rad], K = 0 when unreachable."""
        return self.ik.configurations

    @property
    def reason(self) -> str:
        return self.ik.reason


def reachable_reference_views(world: PlanningWorld, viewpoints: Sequence[Viewpoint]
                              ) -> tuple[list[ReferenceView], list[ReferenceView]]:
    """Split ``viewpoints`` into (reachable, unreachable), each in the given order.

    A reachable view carries its collision-free IK configurations (through the hand-eye
    transform, :func:`~twin.pipeline.planning.viewpoint_ik`); an unreachable one the reason
    (out of reach / every IK solution collides with known geometry).
    """
    reachable: list[ReferenceView] = []
    unreachable: list[ReferenceView] = []
    for vp in viewpoints:
        view = ReferenceView(vp, viewpoint_ik(world, vp.pose))
        (reachable if view.reachable else unreachable).append(view)
    return reachable, unreachable


def connected_reference_views(planner: JointSpacePlanner, views: Sequence[ReferenceView],
                              start_q: NDArray, *, time_limit_s: float = CONNECT_TIME_S,
                              neighbours: int = CONNECT_NEIGHBOURS, progress: bool = False
                              ) -> tuple[list[ReferenceView], list[ReferenceView]]:
    """Keep the IK configurations the planner can reach from ``start_q`` [rad].

    A collision-free IK configuration can lie in a pocket of free joint space that no
    collision-free path reaches (on the default scene about a quarter of the reference views'
    configurations, e.g. the shoulder turned to ±3 rad with the forearm folded against the
    deck); a tour leg to it fails and is skipped. Connectivity is decided on a graph whose
    nodes are ``start_q`` and every configuration:

    1. each configuration is joined to those of its ``neighbours`` nearest nodes within
       :data:`CONNECT_RADIUS_RAD` (joint distance) that the planner connects at once (a
       straight motion, or RRT within :data:`CONNECT_QUICK_S`); the components are those of
       a union-find;
    2. every component without ``start_q`` gets one RRT(-Connect) attempt of ``time_limit_s``
       [s] (no simplification) from the nearest node of the start's component to its own
       nearest member, nearest components first; success merges it into the start's.

    A path found once joins the whole component, so the cost is one RRT attempt per
    unreachable pocket, not per configuration. A component not reached within the limit
    counts as unreachable (conservative: a hard but connected pocket may be dropped).

    Returns ``(kept, dropped)`` in the given order: ``kept`` views carry only their connected
    configurations; ``dropped`` views had none (``reason`` says so). OMPL's RNG is global: the
    caller seeds it (:func:`algorithms.motion.seed_ompl`).
    """
    from scipy.spatial import cKDTree
    from tqdm import tqdm

    if not (np.isfinite(time_limit_s) and time_limit_s > 0):
        raise ValueError(f"time_limit_s = {time_limit_s}; allowed: a finite value > 0 s")
    if neighbours < 1:
        raise ValueError(f"neighbours = {neighbours}; allowed: >= 1")
    owner = [(i, k) for i, v in enumerate(views) for k in range(len(v.configurations))]
    nodes = np.vstack([np.asarray(start_q, dtype=np.float64).reshape(1, -1)]
                      + [np.asarray(v.configurations, dtype=np.float64).reshape(-1, 6)
                         for v in views])
    parent = list(range(len(nodes)))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def joins(a: int, b: int, limit_s: float) -> bool:
        try:
            planner.plan(nodes[a], nodes[b], time_limit_s=limit_s, simplify=False)
        except PlanningFailure:
            return False
        return True

    tree = cKDTree(nodes)
    k = min(neighbours + 1, len(nodes))
    _, near = tree.query(nodes, k=k, distance_upper_bound=CONNECT_RADIUS_RAD)
    near = np.asarray(near).reshape(len(nodes), k)
    for a in tqdm(range(1, len(nodes)), desc="connectivity: neighbours", unit="config",
                  disable=not progress):
        for b in near[a, 1:]:
            b = int(b)
            if b < len(nodes) and find(a) != find(b) and joins(b, a, CONNECT_QUICK_S):
                parent[find(a)] = find(b)
    while True:
        root = find(0)
        reached = np.array([find(a) == root for a in range(len(nodes))])
        if reached.all():
            break
        seen = np.flatnonzero(reached)
        todo = np.flatnonzero(~reached)
        d, idx = cKDTree(nodes[seen]).query(nodes[todo])
        merged = False
        tried: set[int] = set()
        for j in np.argsort(d, kind="stable"):
            target = int(todo[j])
            comp = find(target)
            if comp in tried:
                continue
            tried.add(comp)
            if joins(int(seen[idx[j]]), target, time_limit_s):
                parent[comp] = find(0)
                merged = True
                break
        if not merged:
            break
    root = find(0)
    ok = [np.zeros(len(v.configurations), dtype=bool) for v in views]
    for node, (i, c) in enumerate(owner, start=1):
        ok[i][c] = find(node) == root
    kept: list[ReferenceView] = []
    dropped: list[ReferenceView] = []
    for v, mask in zip(views, ok, strict=True):
        if mask.any():
            kept.append(ReferenceView(v.viewpoint, dataclasses.replace(
                v.ik, configurations=v.configurations[mask])))
        else:
            reason = (f"none of its {len(mask)} IK configurations is connected to the start "
                      f"by the planner within {time_limit_s:g} s")
            dropped.append(ReferenceView(v.viewpoint, dataclasses.replace(
                v.ik, configurations=v.configurations[:0], reason=reason)))
    return kept, dropped


def ordering_problem(views: Sequence[ReferenceView], start_q: NDArray,
                     cfg: AcquisitionConfig) -> OrderingProblem:
    """The eq. (1) problem :func:`~twin.pipeline.tour.order_viewpoints` solves for ``views``
    (the same candidate cap and metric), for the baselines it does not offer (exact, 2-opt
    polish of a given order)."""
    if not views:
        raise PlanningError("no reachable viewpoints to order")
    cands = [np.asarray(v.configurations, dtype=np.float64)[:MAX_CANDIDATES] for v in views]
    return OrderingProblem.build(cands, start=np.asarray(start_q, dtype=np.float64),
                                 metric=cfg.ordering_metric)


def best_known_ordering(problem: OrderingProblem, results: Sequence[OrderingResult], *,
                        rng: np.random.Generator | int = 0,
                        restarts: int = BEST_KNOWN_RESTARTS) -> OrderingResult:
    """The optimum (Held-Karp, ``method="exact"``) when ``N <= 12`` viewpoints; otherwise the
    cheapest of ``results``, the 2-opt polish of each (2-opt never makes an order worse) and
    2-opt from ``restarts`` random orders drawn from ``rng``
    (``method="best_known(<where it came from>)"``)."""
    if problem.n_viewpoints <= MAX_EXACT_VIEWPOINTS:
        return exact(problem)
    if restarts < 0:
        raise ValueError(f"restarts = {restarts}; allowed: >= 0")
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    pool = list(results) + [two_opt(problem, initial_order=r.order) for r in results]
    for _ in range(restarts):
        res = two_opt(problem, initial_order=gen.permutation(problem.n_viewpoints))
        pool.append(dataclasses.replace(res, method="two_opt_random_start"))
    best = min(pool, key=lambda r: r.cost)
    return dataclasses.replace(best, method=f"best_known({best.method})")


@dataclass
class ReferenceExperiment:
    """Orderings, tours and the best-known eq. (1) cost of the reference views.

    ``clock_s[m]``: the sim clock of method ``m``'s arm after its tour [s] (it starts at 0
    at home), which equals ``tours[m].execution_time_s``.
    """

    views: list[ReferenceView]
    start_q: FloatArray
    orderings: dict[str, OrderingResult]
    best: OrderingResult
    tours: dict[str, TourResult] = field(default_factory=dict)
    clock_s: dict[str, float] = field(default_factory=dict)

    def gap_to_best(self, method: str) -> float:
        """``cost(method) / cost(best known) - 1`` (0 = optimal or best known)."""
        return float(self.orderings[method].cost / self.best.cost - 1.0)

    def metrics(self) -> dict[str, float | int]:
        """Flat metrics: per method ``<m>_fitness_rad``, ``<m>_solve_s``, and for executed
        tours ``<m>_exec_time_s`` (sim clock), ``<m>_planning_s_max``/``_mean`` (per leg, wall),
        ``<m>_joint_path_rad``, ``<m>_collisions``, ``<m>_skipped_legs``."""
        out: dict[str, float | int] = {"views": len(self.views),
                                       "best_fitness_rad": self.best.cost}
        for name, res in self.orderings.items():
            out[f"{name}_fitness_rad"] = res.cost
            out[f"{name}_solve_s"] = res.solve_time_s
            out[f"{name}_gap_to_best"] = self.gap_to_best(name)
        for name, tour in self.tours.items():
            plan = np.array([leg.planning_time_s for leg in tour.legs]) if tour.legs else \
                np.zeros(1)
            out[f"{name}_exec_time_s"] = tour.execution_time_s
            out[f"{name}_planning_s_max"] = float(plan.max())
            out[f"{name}_planning_s_mean"] = float(plan.mean())
            out[f"{name}_joint_path_rad"] = tour.joint_path_rad
            out[f"{name}_collisions"] = tour.collisions
            out[f"{name}_skipped_legs"] = len(tour.skipped)
        return out


def _order(name: str, views: Sequence[ReferenceView], start_q: NDArray,
           cfg: AcquisitionConfig, seed: int, seed_iterations: int) -> OrderingResult:
    cands = [v.configurations for v in views]
    if name == "hpso_seed":
        long_cfg = dataclasses.replace(cfg, hpso_iterations=int(seed_iterations))
        return order_viewpoints(cands, start_q, long_cfg, np.random.default_rng(seed), "hpso")
    if name not in EXPERIMENT_METHODS:
        raise PlanningError(f"ordering method {name!r} is unknown; allowed: "
                            f"{', '.join(EXPERIMENT_METHODS)}")
    return order_viewpoints(cands, start_q, cfg, np.random.default_rng(seed),
                            name)  # type: ignore[arg-type]


def run_reference_experiment(scene: Scene, views: Sequence[ReferenceView],
                             cfg: AcquisitionConfig, *, seed: int,
                             methods: Sequence[str] = EXPERIMENT_METHODS,
                             execute: Sequence[str] | None = None,
                             seed_iterations: int = SEED_HPSO_ITERATIONS,
                             progress: bool = False) -> ReferenceExperiment:
    """The seed's reference-acquisition ordering experiment (§3.1.2) on ``views``.

    Orders the reachable ``views`` from the scenario's home configuration with every method of
    ``methods`` (:data:`EXPERIMENT_METHODS`; HPSO seeded with ``seed``, ``"hpso"`` with
    ``cfg.hpso_iterations``, ``"hpso_seed"`` with ``seed_iterations``), computes the best-known
    cost (:func:`best_known_ordering`), then for every method in ``execute`` (default: all of
    ``methods``) plans each leg with ``cfg.planner`` (RRTConnect/RRT, time limit
    ``cfg.planner_time_s``) in a :class:`~twin.pipeline.planning.PlanningWorld` without
    occupancy and drives a fresh :class:`~twin.sim.arm.SimArm` from home at the scenario's
    joint-speed limit (1.55 rad/s). Execution times are on the sim clock [s]; planning times
    are wall time [s]. OMPL's process-global RNG is left to the caller
    (:func:`algorithms.motion.seed_ompl`). ``progress`` shows tqdm bars. Pass views filtered
    by :func:`connected_reference_views`: a configuration the planner cannot reach from home
    makes a leg that is skipped (``TourResult.skipped``).
    """
    from tqdm import tqdm

    from twin.sim.arm import SimArm
    from twin.sim.clock import SimClock
    from twin.sim.collision import CollisionQuery

    views = list(views)
    unreachable = [v.viewpoint.label for v in views if not v.reachable]
    if unreachable:
        raise PlanningError(f"{len(unreachable)} views are unreachable (first: "
                            f"{unreachable[0]}); pass the reachable list of "
                            f"reachable_reference_views")
    bad = [m for m in methods if m not in EXPERIMENT_METHODS]
    if bad or not methods:
        raise PlanningError(f"methods must be 1+ of {', '.join(EXPERIMENT_METHODS)}, got "
                            f"{list(methods)!r}")
    run_methods = list(methods) if execute is None else list(execute)
    bad = [m for m in run_methods if m not in methods]
    if bad:
        raise PlanningError(f"execute has {bad[0]!r}, which is not in methods {list(methods)}")
    start_q = np.asarray(scene.scenario.arm.home_rad, dtype=np.float64)
    orderings: dict[str, OrderingResult] = {}
    for name in tqdm(methods, desc="reference ordering", unit="method", disable=not progress):
        orderings[name] = _order(name, views, start_q, cfg, seed, seed_iterations)
    best = best_known_ordering(ordering_problem(views, start_q, cfg), list(orderings.values()),
                               rng=seed)
    exp = ReferenceExperiment(views, start_q, orderings, best)
    if not run_methods:
        return exp
    world = PlanningWorld(scene)
    planner = make_planner(world, cfg)
    for name in run_methods:
        arm = SimArm(scene, scene.make_data(), SimClock(), CollisionQuery(scene))
        arm.teleport(start_q)
        with tqdm(total=len(views), desc=f"reference tour {name}", unit="leg",
                  disable=not progress) as bar:
            exp.tours[name] = execute_tour(arm, planner, orderings[name], cfg,
                                           progress=bar.update)
        exp.clock_s[name] = arm.clock.now_s()
    return exp


def plot_fitness_curves(path: str | Path, curves: Mapping[str, NDArray],
                        baselines: Mapping[str, float] | None = None,
                        title: str = "HPSO on the reference viewpoints") -> Path:
    """A PNG like the seed's Fig. 6b: best eq. (1) fitness [rad] against HPSO iteration.

    ``curves``: label -> fitness per iteration (entry 0 = the initial swarm);
    ``baselines``: label -> cost [rad] drawn as horizontal lines (2-opt, nearest, ...).
    Written atomically.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not curves:
        raise ValueError("plot_fitness_curves needs at least one curve")
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    for label, curve in curves.items():
        c = np.asarray(curve, dtype=np.float64)
        ax.plot(np.arange(c.size), c, lw=1.6, label=f"{label} ({c[0]:.1f} -> {c[-1]:.1f} rad)")
    styles = ("--", ":", "-.")
    for k, (label, cost) in enumerate((baselines or {}).items()):
        ax.axhline(cost, ls=styles[k % len(styles)], lw=1.0, color="0.35",
                   label=f"{label} ({cost:.1f} rad)")
    ax.set_xlabel("iteration")
    ax.set_ylabel("fitness, eq. (1) [rad]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(path)
    atomic_write(out, lambda p: fig.savefig(p, format="png"))
    plt.close(fig)
    return out


def plot_reference_views(path: str | Path, reachable: Sequence[ReferenceView],
                         unreachable: Sequence[ReferenceView], centre_m: NDArray,
                         title: str = "reference viewpoints") -> Path:
    """A PNG like the seed's Fig. 6a: camera centres and optical axes around the hemisphere
    (base frame [m]); reachable views coloured by elevation, unreachable ones in white."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6, 5.5), dpi=120)
    ax = fig.add_subplot(projection="3d")
    c = np.asarray(centre_m, dtype=np.float64)
    everything = [v.viewpoint.position for v in [*reachable, *unreachable]]
    z_all = np.array(everything)[:, 2] if everything else np.zeros(1)
    z_lo, z_span = float(z_all.min()), max(float(np.ptp(z_all)), 1e-9)
    for views, colour in ((reachable, None), (unreachable, "white")):
        if not views:
            continue
        p = np.array([v.viewpoint.position for v in views])
        z = np.array([v.viewpoint.optical_axis for v in views])
        colours = plt.cm.viridis((p[:, 2] - z_lo) / z_span) if colour is None else colour
        ax.quiver(p[:, 0], p[:, 1], p[:, 2], z[:, 0], z[:, 1], z[:, 2], length=0.06,
                  color="0.3", lw=0.6)
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=colours, edgecolors="k", linewidths=0.4, s=22,
                   label=f"{'reachable' if colour is None else 'unreachable'} ({len(views)})")
    ax.scatter([c[0]], [c[1]], [c[2]], c="red", marker="*", s=60, label="hemisphere centre")
    ax.scatter([0.0], [0.0], [0.0], c="black", marker="^", s=40, label="arm base")
    pts = np.vstack([np.array(everything).reshape(-1, 3), c[None], np.zeros((1, 3))])
    ax.set_box_aspect(tuple(np.maximum(np.ptp(pts, axis=0), 1e-3)))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    out = Path(path)
    atomic_write(out, lambda p: fig.savefig(p, format="png"))
    plt.close(fig)
    return out
