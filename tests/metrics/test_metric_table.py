"""The metric table is the one place a metric is defined: a new entry flows through scoring, the
result schema, the tables and `compare`; the table's own facts and error paths."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from omegaconf import OmegaConf

from benchmark.errors import BenchmarkError
from benchmark.eval import rescore
from benchmark.metrics import PERCENT, Metric, Statistic, evaluate, metric_info, metric_names, paired_bootstrap, table
from benchmark.results import tables
from benchmark.results.schema import validate_result
from benchmark.results.scoring import write_predictions
from tests.metrics.test_metrics_core import tiny
from tests.results.result_factory import result_dict
from tests.results.test_result_scoring import labels, predictions

#: A new metric with its own per-window statistics: the share of predicted collisions that are
#: false alarms. On tiny(): predicted w0 (.9, true) and w3 (.7, false) -> 1/2.
FALSE_ALARMS = (
    Statistic(name="fired", per_window=lambda w: (w.prob >= table.THRESHOLD).astype(np.float64)),
    Statistic(name="false_alarm", per_window=lambda w: ((w.prob >= table.THRESHOLD) & ~w.col).astype(np.float64)),
)
COL_FA = Metric(name="col_fa", title="col FA", unit=PERCENT, higher_is_better=False,
                statistics=("false_alarm", "fired"), function=lambda v: table._div(v("false_alarm"), v("fired")))


@pytest.fixture
def with_false_alarms(monkeypatch: pytest.MonkeyPatch) -> None:
    """The table with one more entry, exactly as a contributor would add it."""
    monkeypatch.setattr(table, "STATISTICS", (*table.STATISTICS, *FALSE_ALARMS))
    monkeypatch.setattr(table, "METRICS", (*table.METRICS, COL_FA))


def test_a_new_entry_is_scored_with_an_interval(with_false_alarms: None) -> None:
    labels_, preds = tiny()
    assert metric_names(kl=False)[-1] == "col_fa"
    scores = evaluate(labels_, preds, n_boot=200, seed=0)
    value = scores.metrics["col_fa"]
    assert value is not None and value.value == 0.5
    assert value.ci_low is not None and value.ci_high is not None and 0.0 <= value.ci_low <= 0.5 <= value.ci_high <= 1.0
    assert len(scores.replicates["col_fa"]) == 200
    # the headline metrics are untouched by the extra columns
    assert scores.metrics["col_acc"].value == 0.5


def test_a_new_entry_passes_the_schema_and_its_unit_sets_the_range(with_false_alarms: None) -> None:
    d = result_dict()
    assert "col_fa" in d["metrics"]  # the factory writes every metric the table names
    validate_result(d)
    d["metrics"]["col_fa"]["value"] = 1.5
    with pytest.raises(BenchmarkError, match=r"field 'metrics.col_fa.value' is 1.5; must lie in \[0, 1.0\]"):
        validate_result(d)


def test_without_the_entry_the_schema_refuses_the_metric() -> None:
    d = result_dict()
    d["metrics"]["col_fa"] = {"value": 0.5, "ci_low": None, "ci_high": None}
    with pytest.raises(BenchmarkError, match=r"field 'metrics.col_fa': unknown metric 'col_fa'"):
        validate_result(d)


def test_a_new_entry_gets_its_table_title_and_percent_cells(with_false_alarms: None) -> None:
    spec = tables.TableSpec(name="t", caption="t", label_headers=("Method",), rows=(), metrics=("col_fa",))
    assert tables._headers(spec) == ["Method", "Source", "col FA (M)", "Wall s (M)", "col FA (M&S)", "Wall s (M&S)"]
    d = result_dict()
    d["metrics"]["col_fa"] = {"value": 0.25, "ci_low": 0.125, "ci_high": 0.5}
    assert tables._cell(validate_result(d), "col_fa") == "25.0 [12.5, 50.0]"


def test_compare_reads_the_direction_from_the_table(with_false_alarms: None, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    v1_unseen_scenes = SimpleNamespace(subset="test_unseen_scenes", split=SimpleNamespace(version=1))
    monkeypatch.setattr(rescore, "_labels_and_loader", lambda cfg, *, views=None: (labels(), v1_unseen_scenes))
    monkeypatch.setattr(rescore, "COMPARE_METRICS", ("col_acc", "col_fa"))
    a = write_predictions(tmp_path / "a", predictions())
    b = write_predictions(tmp_path / "b", predictions().assign(col_prob=lambda f: 1 - f["col_prob"]))
    cfg = OmegaConf.create({"predictions": str(a), "other": str(b), "bootstrap": {"replicates": 20, "seed": 0}})
    lines = rescore.compare_command(cfg).splitlines()
    assert lines[1].startswith("  col_acc    higher is better  diff ")
    assert lines[2].startswith("  col_fa     lower is better  diff ")
    assert paired_bootstrap(*tiny(), tiny()[1], metrics="col_fa", n_boot=20)["col_fa"]["diff"] == 0.0


def test_directions_units_and_titles_of_the_shipped_metrics() -> None:
    metrics = table.METRICS
    assert len({m.name for m in metrics}) == len({m.title for m in metrics}) == len(metrics)
    assert {m.name for m in metrics if not m.higher_is_better} == {"col_ece", "col_brier", "kl", "gated_kl"}
    assert {m.name for m in metrics if m.unit != PERCENT} == {m.name for m in metrics if m.maps} == {"kl", "gated_kl"}
    assert [metric_info(m).title for m in ("col_acc", "f1@4", "gated_rec@10", "prec@6_micro", "kl", "gated_kl")] == [
        "Col", "F1@4", "gRec@10", "Prec@6 micro", "KL", "gKL"]


def test_unknown_metric_suggests_the_closest() -> None:
    with pytest.raises(BenchmarkError, match=r"unknown metric 'f1@5'\. Did you mean 'f1@6'\? Valid: .*col_acc"):
        metric_info("f1@5")


def test_unknown_unit_names_the_valid_ones() -> None:
    with pytest.raises(BenchmarkError, match=r"metric 'x' has unit 'percent'; valid: %, nats"):
        Metric(name="x", title="X", unit="percent", higher_is_better=True, statistics=("n",), function=lambda v: v("n"))


def test_an_entry_reading_an_unknown_statistic_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    bad = Metric(name="x", title="X", unit=PERCENT, higher_is_better=True, statistics=("corect",),
                 function=lambda v: v("corect"))
    monkeypatch.setattr(table, "METRICS", (*table.METRICS, bad))
    with pytest.raises(BenchmarkError, match=r"metric 'x' reads unknown statistic 'corect'\. Did you mean 'correct'\?"):
        evaluate(*tiny(), n_boot=0)


def test_a_map_statistic_needs_a_map_metric(monkeypatch: pytest.MonkeyPatch) -> None:
    bad = Metric(name="x", title="X", unit=PERCENT, higher_is_better=True, statistics=("kl_count", "n"),
                 function=lambda v: v("kl_count") / v("n"))
    monkeypatch.setattr(table, "METRICS", (*table.METRICS, bad))
    with pytest.raises(BenchmarkError, match=r"metric 'x' reads map statistic 'kl_count' but is not marked maps=True"):
        evaluate(*tiny(), n_boot=0)
