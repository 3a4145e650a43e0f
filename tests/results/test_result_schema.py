"""result.json schema: round-trip, version errors, missing/bad/unknown fields."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmark.errors import BenchmarkError
from benchmark.metrics import MetricValue
from benchmark.results.schema import ResultRecord, load_result, validate_result, write_result
from tests.results.result_factory import result_dict


def test_round_trip(tmp_path: Path) -> None:
    record = validate_result(result_dict(), source="r.json")
    assert record.metrics["f1@10"] == MetricValue(value=0.5, ci_low=0.45, ci_high=0.55)
    assert record.model.views_key == "all"
    path = write_result(record, tmp_path / "result.json")
    again = load_result(path)
    assert again == record and again.source == str(path)
    assert json.loads(path.read_text()) == {**result_dict(), "training": {}, "artifacts": {}, "settings": {},
                                            "decision": {}}
    assert path.read_text() == again.to_json()


def test_listed_views_and_null_metric() -> None:
    record = validate_result(result_dict(views=["pelvis", "head"], kl=None))
    assert record.model.views_key == "pelvis+head"
    assert record.metrics["kl"] is None


def test_unknown_version_names_both_versions() -> None:
    with pytest.raises(BenchmarkError, match="r.json: schema_version 2 is not supported; "
                                             "this copilot-bench reads version 1"):
        validate_result({**result_dict(), "schema_version": 2}, source="r.json")


def _broken(path: str, value: object = None, *, delete: bool = False) -> dict:
    d = result_dict()
    *parents, leaf = path.split(".")
    node = d
    for key in parents:
        node = node[key]
    if delete:
        del node[leaf]
    else:
        node[leaf] = value
    return d


@pytest.mark.parametrize(
    ("d", "pattern"),
    [
        (_broken("run_id", delete=True), "r.json: missing field\\(s\\) run_id"),
        (_broken("model.modality", delete=True), "missing field\\(s\\) model.modality"),
        (_broken("model.extra", 1), "unknown field\\(s\\) model.extra; valid: name, views"),
        (_broken("model.num_parameters", "many"), "field 'model.num_parameters' must be an integer, got 'many'"),
        (_broken("model.map", 1), "field 'model.map' must be true/false, got 1"),
        (_broken("model", "x"), "field 'model' must be an object, got str"),
        (_broken("counts", [1]), "field 'counts' must be a dict, got list"),
        (_broken("timing.eval_wall_s", float("nan")), "field 'timing.eval_wall_s' must be a finite number, got nan"),
        (_broken("metrics.f1@4.value", "high"), "field 'metrics.f1@4.value' must be a finite number, got 'high'"),
        (_broken("metrics.f1@4.value", 57.1), "field 'metrics.f1@4.value' is 57.1; must lie in \\[0, 1.0\\]"),
        (_broken("metrics.f1@44", None), "field 'metrics.f1@44': unknown metric 'f1@44'"),
        (_broken("metrics.gated_f1@4.value", 1.5), "field 'metrics.gated_f1@4.value' is 1.5; must lie in \\[0, 1.0\\]"),
        (_broken("metrics.gated_kl", {"value": -0.1}),
         "field 'metrics.gated_kl.value' is -0.1; must lie in \\[0, inf\\]"),
        (_broken("status", "running"), "field 'status' is 'running'; valid: complete"),
        (_broken("split.name", "val"), "field 'split.name' is 'val'; valid: unseen_motions, unseen_scenes"),
        (_broken("model.modality", "ir"), "field 'model.modality' is 'ir'; valid: rgb, depth"),
        (_broken("model.views", "some"), "field 'model.views' is 'some'; valid: root, all"),
        (_broken("model.views", ["pelvis", "tail"]), "lists unknown view\\(s\\) \\['tail'\\]; valid: pelvis, head"),
        (_broken("model.views", [1]),
         "field 'model.views' must be a string or a list \\(a string each\\), got \\[1\\]"),
        (_broken("model.views", []), "lists unknown view\\(s\\) \\(empty\\)"),
        (_broken("created", "yesterday"), "field 'created' is 'yesterday', not an ISO 8601 time"),
        (_broken("metrics.col_acc", {"value": 0.3, "ci_low": 0.5, "ci_high": 0.25}),
         "field 'metrics.col_acc' has ci_low 0.5 above ci_high 0.25"),
        (_broken("counts.windows", -5), "field 'counts.windows' is -5; a count is 0 or more"),
    ],
)
def test_field_errors(d: dict, pattern: str) -> None:
    with pytest.raises(BenchmarkError, match=pattern):
        validate_result(d, source="r.json")


def test_top_level_and_file_errors(tmp_path: Path) -> None:
    with pytest.raises(BenchmarkError, match="r.json: a result must be a JSON object, got list"):
        validate_result([], source="r.json")  # type: ignore[arg-type]
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(BenchmarkError, match="bad.json: not valid JSON"):
        load_result(bad)
    with pytest.raises(BenchmarkError, match="cannot read result file .*missing.json"):
        load_result(tmp_path / "missing.json")
    with pytest.raises(BenchmarkError, match="<string>: not valid JSON"):
        ResultRecord.from_json("")


def test_scores_fit_the_schema() -> None:
    """What score() returns (metrics, counts, curves) is what result.json stores."""
    import numpy as np

    from benchmark.metrics import WindowLabels, WindowPredictions, evaluate

    rng = np.random.default_rng(0)
    col = np.array([1, 0, 1, 0, 1, 0])
    labels = WindowLabels(col=col, joint=np.eye(6, 10, dtype=int) * col[:, None], sequence=np.array(list("aabbcc")))
    preds = WindowPredictions(col_prob=rng.random(6), joint_prob=rng.random((6, 10)))
    scores = evaluate(labels, preds, n_boot=20)
    d = result_dict()
    d["metrics"] = {k: None if v is None else v.to_dict() for k, v in scores.metrics.items()}
    d["counts"], d["curves"] = scores.counts, scores.curves
    record = validate_result(json.loads(json.dumps(d)))
    assert record.metrics == scores.metrics and record.curves == scores.curves


def test_gated_metrics_are_optional_and_gated_kl_is_in_nats() -> None:
    """Result files written before the gated metrics lack them; gated_kl, like kl, is not a fraction."""
    old = result_dict()
    old["metrics"] = {k: v for k, v in old["metrics"].items() if not k.startswith("gated_")}
    assert "gated_f1@4" not in validate_result(old).metrics
    new = result_dict()
    new["metrics"]["gated_kl"] = {"value": 3.5, "ci_low": 3.4, "ci_high": 3.6}
    assert validate_result(new).metrics["gated_kl"].value == 3.5


def test_optional_training_summary_and_integer_version() -> None:
    d = result_dict()
    d["data"]["version"] = 1
    d["training"] = {"best_epoch": 3, "best_val_loss": 0.25}
    record = validate_result(d)
    assert record.training == {"best_epoch": 3, "best_val_loss": 0.25} and record.data.version == 1
    assert validate_result(result_dict()).training == {}


def test_optional_settings_and_kl() -> None:
    """Older results have no settings and results without maps no kl: both load."""
    d = result_dict(kl=None)
    del d["metrics"]["kl"]
    assert validate_result(d).settings == {}
    d["settings"] = {"protocol": {"name": "cpu"}, "seed": 0}
    assert validate_result(d).settings["seed"] == 0


def test_committed_leaderboard_results_still_load() -> None:
    from benchmark.results.publish import collect_results

    files = collect_results([Path(__file__).resolve().parents[2] / "leaderboards"])
    records = [load_result(f) for f in files]  # results made before `settings` existed load too
    assert records and all(r.settings == {} or r.settings["protocol"]["name"] == r.protocol for r in records)


def test_write_result_never_replaces_a_finished_file(tmp_path: Path) -> None:
    path = write_result(validate_result(result_dict()), tmp_path / "result.json")
    before = path.read_bytes()
    with pytest.raises(BenchmarkError, match="refusing to overwrite finished file .*result.json"):
        write_result(validate_result(result_dict(value=0.9)), path)
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["result.json"]
