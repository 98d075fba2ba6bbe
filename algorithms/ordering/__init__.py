"""Viewpoint ordering (seed section 2.1.3): eq. (1) fitness, HPSO, and baselines.

Order N viewpoints, each with 1..8 candidate IK configurations, into an open joint-space path
of least eq. (1) length, optionally from a fixed start configuration.
"""

from algorithms.ordering.baselines import (
    MAX_EXACT_VIEWPOINTS,
    exact,
    nearest_neighbour,
    two_opt,
    unsorted,
)
from algorithms.ordering.cost import (
    METRICS,
    Metric,
    OrderingProblem,
    OrderingResult,
    pairwise_joint_distance,
    path_cost,
    wrap_to_2pi,
)
from algorithms.ordering.hpso import order_by_hpso

__all__ = [
    "MAX_EXACT_VIEWPOINTS",
    "METRICS",
    "Metric",
    "OrderingProblem",
    "OrderingResult",
    "exact",
    "nearest_neighbour",
    "order_by_hpso",
    "pairwise_joint_distance",
    "path_cost",
    "two_opt",
    "unsorted",
    "wrap_to_2pi",
]
