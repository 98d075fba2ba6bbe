"""The NBV benchmark's strategies, registered by name in :mod:`twin.strategies` (issue 14).

:data:`BENCH_STRATEGIES` is the one list: name → ``(cfg, budget) -> ViewStrategy``. Each is
also registered for ``twin acquire --views`` / ``acquisition.views`` with
:data:`DEFAULT_BUDGET` views. Names:

- ``seed_fvp``, ``seed_fvp_vvp``, ``seed_fvp_vvp_avp``: the seed's pipeline (its steps in one
  strategy, cut at the budget);
- ``random``, ``ring``: random reachable views on the view sphere; two fixed rings;
- ``ig_<family>`` and ``ig_<family>_mc`` for every family of
  :data:`algorithms.nbv.info_gain.GAIN_FAMILIES`: greedy information gain, without and with
  the motion-cost term (λ = :data:`MOTION_COST_PER_RAD`);
- ``frontier``: views facing the fused cloud's boundary;
- ``scvp``: one-shot set-cover planning, one tour.

The oracle (greedy on the true coverage, an upper reference) needs ground truth and so is not
registered: the benchmark job builds it (:func:`oracle_strategy`) from sim-only data.

Importing this module is light: the steps are imported when a strategy is built.
"""

from __future__ import annotations

from collections.abc import Callable, Collection
from typing import TYPE_CHECKING

from twin.strategies import register

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from algorithms.nbv.strategy import ViewStep, ViewStrategy
    from twin.config import AcquisitionConfig

DEFAULT_BUDGET = 20
"""Views a benchmark strategy adds when run by name outside the benchmark."""
MOTION_COST_PER_RAD = 0.1
"""λ of the ``_mc`` variants: utility = gain / max gain − λ · eq. (1) distance [1/rad]."""
ORACLE = "oracle"
"""The upper reference's name in the benchmark's tables (marked as such everywhere)."""
GAIN_FAMILY_NAMES = (
    "occlusion_aware",
    "unobserved_voxel",
    "rear_side_voxel",
    "rear_side_entropy",
    "proximity_count",
    "average_entropy",
    "area_factor",
)
"""Mirrors :data:`algorithms.nbv.info_gain.GAIN_FAMILIES` (checked by a test) so that the
names are known without importing numpy."""

BenchFactory = Callable[["AcquisitionConfig", int], "ViewStrategy"]


def _repeated(make_step: Callable[[str], ViewStep], prefix: str, budget: int) -> ViewStrategy:
    """One greedy step per view: ``prefix_1`` … ``prefix_budget``."""
    from algorithms.nbv.strategy import ViewStrategy

    return ViewStrategy(
        tuple(make_step(f"{prefix}_{i + 1}") for i in range(budget)), max_views=budget
    )


def _seed(names: tuple[str, ...]) -> BenchFactory:
    def make(cfg: AcquisitionConfig, budget: int) -> ViewStrategy:
        from algorithms.nbv.steps import AdaptiveViewStep, FixedViewStep, VerticalViewStep
        from algorithms.nbv.strategy import ViewStrategy

        steps = {s.name: s for s in (FixedViewStep(), VerticalViewStep(), AdaptiveViewStep())}
        return ViewStrategy(tuple(steps[n] for n in names), max_views=budget)

    return make


def _random(cfg: AcquisitionConfig, budget: int) -> ViewStrategy:
    from algorithms.nbv.bench_steps import RandomViewStep
    from algorithms.nbv.strategy import ViewStrategy

    return ViewStrategy((RandomViewStep(n_views=budget),), max_views=budget)


def _ring(cfg: AcquisitionConfig, budget: int) -> ViewStrategy:
    from algorithms.nbv.bench_steps import RingViewStep
    from algorithms.nbv.strategy import ViewStrategy

    return ViewStrategy((RingViewStep(n_views=budget),), max_views=budget)


def _gain(family: str, motion_cost: float) -> BenchFactory:
    def make(cfg: AcquisitionConfig, budget: int) -> ViewStrategy:
        from algorithms.nbv.bench_steps import GreedyGainStep

        return _repeated(
            lambda n: GreedyGainStep(n, family, motion_cost),
            f"ig_{family}" + ("_mc" if motion_cost else ""),
            budget,
        )

    return make


def _frontier(cfg: AcquisitionConfig, budget: int) -> ViewStrategy:
    from algorithms.nbv.bench_steps import FrontierStep

    return _repeated(lambda n: FrontierStep(n), "frontier", budget)


def _scvp(cfg: AcquisitionConfig, budget: int) -> ViewStrategy:
    from algorithms.nbv.bench_steps import SetCoverStep
    from algorithms.nbv.strategy import ViewStrategy

    return ViewStrategy((SetCoverStep(max_views=budget),), max_views=budget)


def oracle_strategy(
    gt_points_base_m: NDArray, coverage_voxel_m: float, budget: int
) -> ViewStrategy:
    """The oracle (UPPER REFERENCE): greedy on the true coverage gain of the ground-truth
    samples ``gt_points_base_m`` (base frame, from sim-only code)."""
    from algorithms.nbv.bench_steps import OracleStep, ground_truth_voxels

    voxels = ground_truth_voxels(gt_points_base_m, coverage_voxel_m)
    return _repeated(
        lambda n: OracleStep(gt_points_base_m, n, coverage_voxel_m, gt_voxels=voxels),
        ORACLE,
        budget,
    )


SEED_PIPELINES: dict[str, tuple[str, ...]] = {
    "seed_fvp": ("fvp",),
    "seed_fvp_vvp": ("fvp", "vvp"),
    "seed_fvp_vvp_avp": ("fvp", "vvp", "avp"),
}
"""The seed's pipelines by benchmark name: their steps, in order."""


def prefix_leader(name: str, among: Collection[str]) -> str | None:
    """The longest pipeline of :data:`SEED_PIPELINES` in ``among`` whose steps begin with
    (and go beyond) those of the pipeline ``name``, or None (``name`` is no seed pipeline, or
    none in ``among`` extends it). A pipeline's first steps run the same with or without the
    steps after them, so ``name``'s views are the leader's first views
    (:func:`twin.pipeline.bench_nbv.run_cells`)."""
    steps = SEED_PIPELINES.get(name)
    if steps is None:
        return None
    longer = [
        other
        for other, more in SEED_PIPELINES.items()
        if other in among and len(more) > len(steps) and more[: len(steps)] == steps
    ]
    return max(longer, key=lambda other: len(SEED_PIPELINES[other]), default=None)


BENCH_STRATEGIES: dict[str, BenchFactory] = {
    **{name: _seed(steps) for name, steps in SEED_PIPELINES.items()},
    "random": _random,
    "ring": _ring,
    **{f"ig_{f}": _gain(f, 0.0) for f in GAIN_FAMILY_NAMES},
    **{f"ig_{f}_mc": _gain(f, MOTION_COST_PER_RAD) for f in GAIN_FAMILY_NAMES},
    "frontier": _frontier,
    "scvp": _scvp,
}


def _by_name(factory: BenchFactory) -> Callable[[AcquisitionConfig], ViewStrategy]:
    return lambda cfg: factory(cfg, DEFAULT_BUDGET)


for _name, _factory in BENCH_STRATEGIES.items():
    register(_name, _by_name(_factory), replace=True)

# The trained view policy (issue 15) registers itself after the benchmark's strategies, here
# rather than in twin.strategies, so that the order does not depend on which module is
# imported first.
from twin.envs import policy_strategy as _ppo_policy  # noqa: E402,F401
