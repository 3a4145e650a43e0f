"""`score` and `compare` on saved predictions, with the split's labels stubbed (no dataset needed)."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import torch
from omegaconf import OmegaConf

from benchmark.errors import BenchmarkError
from benchmark.eval import rescore
from benchmark.eval.rescore import COMPARE_METRICS, compare_command, format_metric, score_command
from benchmark.metrics import MetricValue
from benchmark.results.scoring import paired_bootstrap, score, write_predictions
from tests.results.test_result_scoring import labels, maps, predictions


class _Targets:
    """Stands in for the loader: every window's target equals the saved maps (KL 0), all valid; the
    unseen-scenes subset of a v1 split (so ``bootstrap.unit=auto`` resamples sequences)."""

    subset = "test_unseen_scenes"
    split = type("V1Split", (), {"version": 1})()

    def __len__(self) -> int:
        return len(labels())

    def heatmaps(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        target = torch.from_numpy(maps(1)[0]).float()
        return target, torch.ones(target.shape[:2], dtype=torch.bool)


@pytest.fixture(autouse=True)
def stub_labels(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rescore, "_labels_and_loader", lambda cfg, *, views=None: (labels(), _Targets()))


def _cfg(predictions_path: Path, *, replicates: int, other: Path | None = None, out: Path | None = None):
    return OmegaConf.create({
        "predictions": str(predictions_path), "other": None if other is None else str(other),
        "out": None if out is None else str(out), "split": {"name": "unseen_scenes"}, "data": {"name": "synth_tiny"},
        "bootstrap": {"replicates": replicates, "seed": 0},
    })


def _metric_lines(text: str) -> dict[str, str]:
    return {line.split()[0]: line.split(None, 1)[1] for line in text.splitlines()[1:]}


def test_score_without_replicates_prints_point_estimates_only(tmp_path: Path) -> None:
    """bootstrap.replicates=0 leaves every interval None: printed bare, stored as null (no TypeError)."""
    path = write_predictions(tmp_path / "run", predictions(), maps())
    text = score_command(_cfg(path, replicates=0, out=tmp_path / "score.json"))
    lines = _metric_lines(text)
    assert lines["col_acc"] == "0.5000" and lines["prec@4"] == "1.0000" and "[" not in text
    stored = json.loads((tmp_path / "score.json").read_text())["metrics"]
    assert stored["col_acc"] == {"value": 0.5, "ci_low": None, "ci_high": None}
    assert stored["kl"]["value"] == pytest.approx(0.0, abs=1e-6) and stored["kl"]["ci_low"] is None


def test_score_with_replicates_prints_intervals_and_stores_what_score_gives(tmp_path: Path) -> None:
    path = write_predictions(tmp_path / "run", predictions())
    text = score_command(_cfg(path, replicates=40, out=tmp_path / "score.json"))
    expected = score(labels(), predictions(), n_boot=40, seed=0).metrics
    stored = json.loads((tmp_path / "score.json").read_text())
    assert stored["metrics"] == {k: None if v is None else v.to_dict() for k, v in expected.items()}
    assert _metric_lines(text)["col_acc"] == format_metric(expected["col_acc"])
    assert "kl" not in stored["metrics"]  # no maps.npy, no KL


def test_format_metric() -> None:
    assert format_metric(None) == "absent"
    assert format_metric(MetricValue(value=0.5)) == "0.5000"
    assert format_metric(MetricValue(value=0.5, ci_low=0.25, ci_high=0.75)) == "0.5000 [0.2500, 0.7500]"


def test_compare_bootstraps_every_metric_at_once_and_ignores_maps(tmp_path: Path) -> None:
    """compare reads no maps: a broken maps.npy beside the predictions does not matter."""
    a = write_predictions(tmp_path / "a", predictions())
    worse = predictions().assign(col_prob=lambda f: 1 - f["col_prob"])
    b = write_predictions(tmp_path / "b", worse)
    (tmp_path / "b" / "maps.npy").write_bytes(b"not a numpy file")
    text = compare_command(_cfg(a, replicates=30, other=b))
    expected = paired_bootstrap(labels(), predictions(), worse, metrics=COMPARE_METRICS, n_boot=30, seed=0)
    lines = text.splitlines()
    assert lines[0] == f"paired bootstrap, {a} minus {b} (4 windows):"
    assert [line.split()[0] for line in lines[1:]] == list(COMPARE_METRICS)
    auroc = expected["col_auroc"]
    assert lines[-1].endswith(f"diff {auroc['diff']:+.4f} [{auroc['ci_low']:+.4f}, {auroc['ci_high']:+.4f}]  "
                              f"p={auroc['p_value']:.4f}")


def test_unreadable_predictions_name_the_file(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "predictions.parquet").write_bytes(b"this is not parquet")
    with pytest.raises(BenchmarkError, match=f"cannot read predictions file {garbage / 'predictions.parquet'}"):
        score_command(_cfg(garbage / "predictions.parquet", replicates=0))
    good = write_predictions(tmp_path / "good", predictions())
    with pytest.raises(BenchmarkError, match=f"cannot read predictions file {garbage / 'predictions.parquet'}"):
        compare_command(_cfg(good, replicates=10, other=garbage))
    truncated = tmp_path / "truncated"
    path = write_predictions(truncated, predictions(), maps())
    data = (truncated / "maps.npy").read_bytes()
    (truncated / "maps.npy").write_bytes(data[: len(data) - 8])
    with pytest.raises(BenchmarkError, match=f"cannot read maps file {truncated / 'maps.npy'}: .*"):
        score_command(_cfg(path, replicates=0))
    assert isinstance(pd.read_parquet(path), pd.DataFrame)  # the parquet itself is fine
    with pytest.raises(BenchmarkError, match=f"predictions file not found: {tmp_path / 'none.parquet'}"):
        score_command(_cfg(tmp_path / "none.parquet", replicates=0))


def _two_files_in_one_folder(tmp_path: Path) -> tuple[Path, Path]:
    """A run folder's predictions.parquet (+ maps.npy) and a second file, model_b.parquet, beside it."""
    run = write_predictions(tmp_path / "dir", predictions(), maps())
    other = tmp_path / "dir" / "model_b.parquet"
    predictions().assign(col_prob=lambda f: 1 - f["col_prob"]).to_parquet(other, index=False)
    return run, other


def test_score_reads_the_named_file_not_its_folders_predictions(tmp_path: Path) -> None:
    """Issue 11.2: `score DIR/model_b.parquet` scored DIR/predictions.parquet and reported model_b."""
    run, other = _two_files_in_one_folder(tmp_path)
    text = score_command(_cfg(other, replicates=0))
    expected = score(labels(), pd.read_parquet(other), n_boot=0).metrics
    assert text.splitlines()[0].startswith(f"scored {other} ")
    assert _metric_lines(text)["col_auroc"] == format_metric(expected["col_auroc"])
    assert expected["col_auroc"] != score(labels(), predictions(), n_boot=0).metrics["col_auroc"]
    assert "kl" not in _metric_lines(text)  # maps.npy belongs to predictions.parquet, not to model_b
    assert "kl" in _metric_lines(score_command(_cfg(run, replicates=0)))


def test_named_file_has_its_own_maps(tmp_path: Path) -> None:
    import numpy as np

    _, other = _two_files_in_one_folder(tmp_path)
    np.save(tmp_path / "dir" / "model_b.maps.npy", maps().astype(np.float16))
    assert "kl" in _metric_lines(score_command(_cfg(other, replicates=0)))


def test_validate_checks_the_named_file(tmp_path: Path) -> None:
    """Issue 11.2: `validate predictions=DIR/model_c.parquet` said ok for 9-long joint vectors."""
    from benchmark.validation import validate_command

    run, _ = _two_files_in_one_folder(tmp_path)
    bad = tmp_path / "dir" / "model_c.parquet"
    predictions().assign(joint_prob=[[0.5] * 9] * 4).to_parquet(bad, index=False)
    assert validate_command(_cfg(run, replicates=0)).startswith(f"ok: {run} has valid predictions")
    with pytest.raises(BenchmarkError, match="joint_prob must hold 10 values per row; 4 row"):
        validate_command(_cfg(bad, replicates=0))


def test_compare_positional_is_the_first_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 11.5: the documented `compare A other=B` sent A to `other` and always failed."""
    from benchmark.cli import main

    run, other = _two_files_in_one_folder(tmp_path)
    main(["compare", str(run), f"other={other}", "split=unseen_scenes", "bootstrap.replicates=10"])
    assert capsys.readouterr().out.startswith(f"paired bootstrap, {run} minus {other} (4 windows):")


def test_compare_with_one_file_says_which_it_got(tmp_path: Path) -> None:
    with pytest.raises(BenchmarkError, match=r"compare needs two prediction files \(got only .*a.parquet\): "
                                             r"compare PREDICTIONS_A other=PREDICTIONS_B split=..."):
        compare_command(_cfg(tmp_path / "a.parquet", replicates=0))
