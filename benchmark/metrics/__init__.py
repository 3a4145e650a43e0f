"""Metrics of docs/spec.md §3: Col, grouped P/R/F1, KL, calibration, bootstrap intervals."""
from benchmark.metrics.core import (
    ECE_BINS,
    RESOLUTIONS,
    THRESHOLD,
    MetricValue,
    Scores,
    WindowLabels,
    WindowPredictions,
    bootstrap_replicates,
    evaluate,
    group_any,
    metric_names,
    paired_bootstrap,
    paired_summary,
)
from benchmark.metrics.kl import KL_EPS, KLTerms, kl_terms

__all__ = [
    "ECE_BINS", "KL_EPS", "RESOLUTIONS", "THRESHOLD", "KLTerms", "MetricValue", "Scores",
    "WindowLabels", "WindowPredictions", "bootstrap_replicates", "evaluate", "group_any", "kl_terms", "metric_names",
    "paired_bootstrap", "paired_summary",
]
