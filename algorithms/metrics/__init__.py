"""Evaluation metrics of the seed: coverage eq. (5), spectral RMSE eq. (6), ED range eq. (7),
Pearson eq. (4), and per-step timing."""

from algorithms.metrics.coverage import CoverageResult, LabelCoverage, coverage, per_label_coverage
from algorithms.metrics.spectral import (
    ed_range,
    pearson,
    pearson_per_band,
    per_view_rmse,
    rms_distance,
    spectral_rmse,
)
from algorithms.metrics.timing import Stopwatch, TimingAccumulator, TimingStats

__all__ = [
    "CoverageResult",
    "LabelCoverage",
    "Stopwatch",
    "TimingAccumulator",
    "TimingStats",
    "coverage",
    "ed_range",
    "pearson",
    "pearson_per_band",
    "per_label_coverage",
    "per_view_rmse",
    "rms_distance",
    "spectral_rmse",
]
