"""The few numbers a user reads first, as the tables print them (percent metrics in %)."""
from __future__ import annotations

from collections.abc import Mapping, Sequence

from benchmark.metrics import PERCENT, MetricValue, metric_info

#: The headline metrics ``run`` and ``evaluate`` print before their folder line.
HEADLINE: tuple[str, ...] = ("col_acc", "col_auroc", "f1@4", "kl")


def _number(value: float, name: str) -> str:
    return f"{100 * value:.1f}" if metric_info(name).unit == PERCENT else f"{value:.2f}"


def metric_line(name: str, metric: MetricValue | None) -> str:
    """``Col 84.2 % [81.0, 87.1]``; ``absent`` for a metric the model does not predict (KL without maps)."""
    info = metric_info(name)
    unit = " %" if info.unit == PERCENT else f" {info.unit}"
    if metric is None:
        return f"{info.title:<10} absent"
    interval = ("" if metric.ci_low is None or metric.ci_high is None
                else f" [{_number(metric.ci_low, name)}, {_number(metric.ci_high, name)}]")
    return f"{info.title:<10} {_number(metric.value, name)}{unit}{interval}"


def summary_lines(metrics: Mapping[str, MetricValue | None], names: Sequence[str] = HEADLINE) -> list[str]:
    """One line per headline metric (95 % bootstrap intervals in brackets)."""
    return [metric_line(name, metrics.get(name)) for name in names]
