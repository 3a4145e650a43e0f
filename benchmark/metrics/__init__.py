"""Metrics of docs/spec.md §3: Col, grouped P/R/F1, KL, calibration, bootstrap intervals."""
from benchmark.metrics.core import (
    MetricValue,
    Scores,
    WindowLabels,
    WindowPredictions,
    bootstrap_replicates,
    evaluate,
    paired_bootstrap,
    paired_summary,
)
from benchmark.metrics.kl import KL_EPS, KLTerms, kl_terms
from benchmark.metrics.table import (
    ECE_BINS,
    NATS,
    PERCENT,
    RESOLUTIONS,
    THRESHOLD,
    Metric,
    Statistic,
    group_any,
    metric_info,
    metric_names,
)

__all__ = [
    "ECE_BINS", "KL_EPS", "NATS", "PERCENT", "RESOLUTIONS", "THRESHOLD", "KLTerms", "Metric", "MetricValue",
    "Scores", "Statistic", "WindowLabels", "WindowPredictions", "bootstrap_replicates", "evaluate", "group_any",
    "kl_terms", "metric_info", "metric_names", "paired_bootstrap", "paired_summary",
]
