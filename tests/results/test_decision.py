"""The joint decision: per-joint thresholds fitted on val, kept beside the weights, applied to every
evaluation of that checkpoint, and refused when it belongs to another one."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmark.atomic import sha256_file
from benchmark.cli import main
from benchmark.errors import BenchmarkError
from benchmark.eval.decision import FIXED, JointDecision, decision_for_checkpoint, fit_decision, read_decision
from benchmark.metrics.decision import apply_thresholds, fit_thresholds, mean_f1
from benchmark.results.evaluation import load_evaluation
from benchmark.results.runs import ARTIFACT_NAMES, decision_beside
from tests.cli_helpers import cli_fails


def _joint_data(n: int = 400, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Joints that collide in a third of the windows; probabilities informative but all below 0.5."""
    rng = np.random.default_rng(seed)
    truth = rng.random((n, 10)) < 0.3
    prob = np.clip(0.1 + 0.25 * truth + rng.normal(0, 0.05, (n, 10)), 0.01, 0.49)
    return prob, truth


def test_fitted_thresholds_name_what_0_5_misses() -> None:
    prob, truth = _joint_data()
    thresholds = fit_thresholds(prob, truth)
    assert all(t < 0.5 for t in thresholds)
    assert mean_f1(truth, prob >= 0.5) == 0.0
    assert mean_f1(truth, prob >= np.asarray(thresholds)) > 0.8


def test_a_joint_the_fit_cannot_improve_keeps_0_5_and_no_window_fits_nothing() -> None:
    prob, truth = _joint_data()
    truth[:, 9] = False
    prob[:, 9] = 0.01          # never named at any candidate, never true: every threshold ties
    assert fit_thresholds(prob, truth)[9] == 0.5
    assert fit_thresholds(np.zeros((0, 10)), np.zeros((0, 10), dtype=bool)) == (0.5,) * 10
    with pytest.raises(BenchmarkError, match=r"needs \[W, 10\] probabilities .* got \(4, 3\)"):
        fit_thresholds(np.zeros((4, 3)), np.zeros((4, 3)))


def test_applying_moves_each_threshold_onto_0_5_and_keeps_rankings() -> None:
    prob, _ = _joint_data()
    thresholds = (0.2, 0.3, 0.5, 0.1, 0.45, 0.25, 0.35, 0.15, 0.4, 0.05)
    prob[0] = thresholds                         # exactly at each threshold: named
    moved = apply_thresholds(prob, thresholds)
    assert np.array_equal(moved >= 0.5, prob >= np.asarray(thresholds))
    for j in range(10):
        assert np.array_equal(np.argsort(moved[:, j], kind="stable"), np.argsort(prob[:, j], kind="stable"))
    with pytest.raises(BenchmarkError, match=r"10 values in \(0, 1\), got \[0.5, 1.0\]"):
        apply_thresholds(prob, [0.5, 1.0])


def test_fit_decision_reads_val_positives_and_records_what_it_saw() -> None:
    prob, truth = _joint_data(50)
    ids = [f"w{i}" for i in range(50)]
    col = np.r_[np.ones(40), np.zeros(10)]
    labels = pd.DataFrame({"sample_id": ids, "col": col, "joint": list(truth)})
    predictions = pd.DataFrame({"sample_id": ids, "col_prob": col, "joint_prob": list(prob)})
    decision = fit_decision(predictions, labels, checkpoint_sha256="a" * 64, fitted_on={"subset": "val"})
    assert decision.fitted_on == {"subset": "val", "windows": 50, "positives": 40}
    assert decision.val_mean_f1["fitted"] > decision.val_mean_f1["fixed"]
    with pytest.raises(BenchmarkError, match="not in the same window order"):
        fit_decision(predictions.iloc[::-1], labels, checkpoint_sha256="a" * 64, fitted_on={})


def test_a_decision_file_is_checked_against_its_checkpoint(tmp_path: Path) -> None:
    file = tmp_path / "decision.json"
    decision = JointDecision(rule="val", thresholds=(0.3,) * 10, checkpoint_sha256="b" * 64)
    file.write_text(json.dumps(decision.to_dict()))
    assert read_decision(file, checkpoint_sha256="b" * 64).thresholds == (0.3,) * 10
    with pytest.raises(BenchmarkError, match=r"fitted for checkpoint sha256 bbbbbbbbbbbb…, not this one \(cccc"):
        read_decision(file, checkpoint_sha256="c" * 64)
    file.write_text(json.dumps({**decision.to_dict(), "thresholds": [0.3] * 9}))
    with pytest.raises(BenchmarkError, match=r"thresholds must be 10 numbers in \(0, 1\)"):
        read_decision(file, checkpoint_sha256="b" * 64)
    file.write_text(json.dumps({"rule": "val", "thresholds": [0.3] * 10, "code": "x"}))
    with pytest.raises(BenchmarkError, match="is not a joint decision file"):
        read_decision(file, checkpoint_sha256="b" * 64)
    assert decision_for_checkpoint(tmp_path / "elsewhere" / "model.pt", checkpoint_sha256="b" * 64) is FIXED


def test_a_published_model_finds_its_published_decision() -> None:
    row = "copilot_3d_st-root-rgb-map"
    published = Path("board") / ARTIFACT_NAMES["model"].format(row=row)
    assert decision_beside(published) == Path("board") / f"{row}.decision.json"
    assert decision_beside(Path("run") / "model.pt") == Path("run") / "decision.json"


def _run(capsys, tiny_data_root: Path, runs: Path, *extra: str) -> Path:
    main(["run", "model=copilot_3d_st", "model.views=root", "data=synth_tiny", "protocol=smoke",
          f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=20", *extra])
    return Path(capsys.readouterr().out.strip().splitlines()[-1])


def test_run_fits_the_decision_once_and_every_evaluation_applies_it(capsys, tiny_data_root: Path,
                                                                    tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    folder = _run(capsys, tiny_data_root, runs)
    training = folder.parent
    decision = json.loads((training / "decision.json").read_text())
    assert decision["checkpoint_sha256"] == sha256_file(training / "model.pt")
    assert decision["fitted_on"]["subset"] == "val" and decision["fitted_on"]["dataset"] == "synth_tiny"
    result = json.loads((folder / "result.json").read_text())
    assert result["decision"] == decision and result["settings"]["joint_decision"] == "val"
    assert result["artifacts"]["decision"] == {"file": "../decision.json",
                                               "sha256": sha256_file(training / "decision.json")}
    cli_fails(capsys, ["run", "model=copilot_3d_st", "model.views=root", "data=synth_tiny", "protocol=smoke",
                       f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=20",
                       "joint_decision=fixed"], "joint_decision ('val' there, 'fixed' now)")
    cli_fails(capsys, ["run", "model=copilot_3d_st", "data=synth_tiny", "joint_decision=best"],
              "joint_decision='best'", "val, fixed")

    # The board publishes the decision beside the model, and `evaluate` of the published model applies it.
    main(["tables", f"paths.runs={runs}", f"out={tmp_path / 'board'}"])
    capsys.readouterr()
    published = tmp_path / "board" / "synth_tiny" / "smoke" / "results"
    assert json.loads((published / "copilot_3d_st-root-rgb-map.decision.json").read_text()) == decision
    main(["evaluate", str(published / "copilot_3d_st-root-rgb-map.model.pt"), "data=synth_tiny", "subset=all",
          f"paths.data={tiny_data_root}", f"out={tmp_path / 'shipped'}", "bootstrap.replicates=20"])
    capsys.readouterr()
    assert load_evaluation(tmp_path / "shipped" / "evaluation.json").decision == decision

    # A decision that names every joint is applied by `evaluate` to the predictions it writes.
    low = JointDecision(rule="val", thresholds=(0.02,) * 10, checkpoint_sha256=decision["checkpoint_sha256"])
    (training / "decision.json").write_text(json.dumps(low.to_dict()))
    main(["evaluate", str(training), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
          f"paths.runs={runs}", "bootstrap.replicates=20"])
    out = Path(capsys.readouterr().out.strip().splitlines()[-1])
    assert load_evaluation(out / "evaluation.json").decision["thresholds"] == [0.02] * 10
    named = np.stack(pd.read_parquet(out / "predictions.parquet")["joint_prob"].to_numpy()) >= 0.5
    assert named.all()
    main(["evaluate", str(training), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
          f"out={tmp_path / 'plain'}", "bootstrap.replicates=20", "joint_decision=fixed"])
    capsys.readouterr()
    assert load_evaluation(tmp_path / "plain" / "evaluation.json").decision["rule"] == "fixed"
    cli_fails(capsys, ["evaluate", str(training), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                       f"out={tmp_path / 'plain'}", "bootstrap.replicates=20"], "it differs in decision")

    # Fitted for another checkpoint: refused, never applied to this one.
    (training / "decision.json").write_text(json.dumps({**low.to_dict(), "checkpoint_sha256": "d" * 64}))
    cli_fails(capsys, ["evaluate", str(training), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                       f"out={tmp_path / 'other'}"], "was fitted for checkpoint sha256 dddddddddddd…")
