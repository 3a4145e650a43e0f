"""validate_predictions error paths, score() alignment and the predictions file round-trip."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmark.errors import BenchmarkError
from benchmark.metrics import evaluate, kl_terms
from benchmark.results.scoring import (
    label_arrays,
    paired_bootstrap,
    prediction_arrays,
    read_predictions,
    score,
    validate_predictions,
    write_predictions,
)

IDS = ["w0", "w1", "w2", "w3"]


def labels() -> pd.DataFrame:
    joint = [[0] * 10 for _ in IDS]
    joint[0][5] = joint[1][0] = 1
    return pd.DataFrame({"sample_id": IDS, "sequence_id": ["A", "A", "B", "C"], "col": [1, 1, 0, 0], "joint": joint})


def predictions() -> pd.DataFrame:
    """Rows in reverse order, so alignment is exercised."""
    return pd.DataFrame(
        {
            "sample_id": IDS[::-1],
            "col_prob": [0.7, 0.2, 0.4, 0.9],
            "joint_prob": [[0.0] * 10, [0.9] * 10, [0.6] + [0.1] * 9, [0.1] * 5 + [0.8] + [0.1] * 4],
        }
    )


def maps(n: int = 4) -> np.ndarray:
    return np.full((n, 1, 2, 2, 2), 0.25)


def test_validate_reorders_to_the_labels() -> None:
    out = validate_predictions(predictions(), labels(), maps=maps(), map_shape=(1, 2, 2, 2))
    assert out["sample_id"].tolist() == IDS
    assert out.index.tolist() == [3, 2, 1, 0]
    assert out["col_prob"].tolist() == [0.9, 0.4, 0.2, 0.7]


def _with(column: str, values: list) -> pd.DataFrame:
    return predictions().assign(**{column: values})


@pytest.mark.parametrize(
    ("preds", "pattern"),
    [
        (predictions().drop(columns="joint_prob"),
         "predictions lack column\\(s\\) joint_prob; required: sample_id, col_prob, joint_prob"),
        (predictions().iloc[:3], "predictions miss 1 of 4 labelled window\\(s\\): 'w0'"),
        (pd.concat([predictions(), predictions().iloc[:1].assign(sample_id="zz")]),
         "1 sample_id\\(s\\) not in the labels: 'zz'"),
        (pd.concat([predictions(), predictions().iloc[:1]]), "predictions have 1 duplicate sample_id\\(s\\): 'w3'"),
        (_with("joint_prob", [[0.1] * 9] + [[0.1] * 10] * 3),
         "joint_prob must hold 10 values per row; 1 row\\(s\\) do not \\(lengths \\[9\\]\\): 'w3'"),
        (_with("joint_prob", [["a"] * 10] * 4), "joint_prob holds non-numeric values"),
        (_with("col_prob", [np.nan, 0.1, np.inf, 0.2]), "col_prob has NaN/inf in 2 row\\(s\\): 'w3', 'w1'"),
        (_with("col_prob", [1.5, 0.1, 0.1, -0.2]),
         "col_prob must lie in \\[0, 1\\]; 2 row\\(s\\) do not \\(min -0.2, max 1.5\\)"),
        (_with("col_prob", ["x", "y", "z", "w"]), "col_prob must be numeric"),
        (_with("joint_prob", [[2.0] * 10] + [[0.1] * 10] * 3), "joint_prob must lie in \\[0, 1\\]"),
    ],
)
def test_prediction_errors(preds: pd.DataFrame, pattern: str) -> None:
    with pytest.raises(BenchmarkError, match=pattern):
        validate_predictions(preds, labels())


def test_predictions_already_in_label_order() -> None:
    ordered = predictions().iloc[::-1].reset_index(drop=True)
    out = validate_predictions(ordered, labels())
    assert out["sample_id"].tolist() == IDS and out.index.tolist() == [0, 1, 2, 3]
    assert score(labels(), ordered, n_boot=0).metrics == score(labels(), predictions(), n_boot=0).metrics


def test_label_errors() -> None:
    with pytest.raises(BenchmarkError, match="labels lack column\\(s\\) sequence_id"):
        validate_predictions(predictions(), labels().drop(columns="sequence_id"))
    with pytest.raises(BenchmarkError, match="labels have 1 duplicate sample_id\\(s\\): 'w0'"):
        validate_predictions(predictions(), pd.concat([labels(), labels().iloc[:1]]))


def test_many_examples_are_abbreviated() -> None:
    with pytest.raises(BenchmarkError, match="predictions miss 4 of 4 labelled window\\(s\\): "
                                             "'w0', 'w1', 'w2' \\(\\+1 more\\)"):
        validate_predictions(predictions().assign(sample_id=list("abcd")).iloc[:0], labels())


@pytest.mark.parametrize(
    ("bad", "pattern"),
    [
        (maps(3), "maps have shape \\(3, 1, 2, 2, 2\\); expected \\(4, 1, 2, 2, 2\\)"),
        (np.full((4, 1, 2, 2, 3), 1 / 12), "maps have shape \\(4, 1, 2, 2, 3\\); expected \\(4, 1, 2, 2, 2\\)"),
        (np.where(np.arange(4)[:, None, None, None, None] == 1, np.nan, maps()),
         "maps have NaN/inf for 1 window\\(s\\): 'w2'"),
        (maps() * np.array([1, 1, 1, -1])[:, None, None, None, None],
         "maps have negative values for 1 window\\(s\\): 'w0'"),
        (maps() * 2, "every map must sum to 1 \\(±0.01\\); 4 window\\(s\\) do not \\(e.g. sum 2\\)"),
    ],
)
def test_map_errors(bad: np.ndarray, pattern: str) -> None:
    with pytest.raises(BenchmarkError, match=pattern):
        validate_predictions(predictions(), labels(), maps=bad, map_shape=(1, 2, 2, 2))


def test_map_rank_error_without_shape() -> None:
    with pytest.raises(BenchmarkError, match="maps have shape \\(4, 2\\); expected \\(4, V, T, H, W\\)"):
        validate_predictions(predictions(), labels(), maps=np.zeros((4, 2)))


def test_score_aligns_before_scoring() -> None:
    """Aligned: w0 .9/head .8 (tp), w1 .4/torso .6 (tp), w2 .2, w3 .7 -> decisions 1,0,0,1; Col = 2/4."""
    scores = score(labels(), predictions(), n_boot=50, seed=0)
    assert scores.metrics["col_acc"].value == 0.5
    assert scores.metrics["f1@10"].value == 1.0
    assert scores.counts == {"windows": 4, "positive_windows": 2, "sequences": 3, "valid_maps": 0}
    assert scores.curves["pr"]["recall"][0] == 1.0
    assert sum(scores.curves["reliability"]["count"]) == 4


def test_score_with_kl_and_helpers() -> None:
    target = maps()
    terms = kl_terms(target, target, np.ones((4, 1, 2), dtype=bool))
    ordered = validate_predictions(predictions(), labels())
    direct = evaluate(label_arrays(labels()), prediction_arrays(ordered, kl=terms), n_boot=0)
    via_score = score(labels(), predictions(), kl=terms, n_boot=0)
    assert direct.metrics == via_score.metrics
    assert via_score.metrics["kl"].value == pytest.approx(0.0, abs=1e-6)


def test_predictions_file_round_trip(tmp_path: Path) -> None:
    path = write_predictions(tmp_path / "run", predictions(), maps())
    frame, loaded = read_predictions(tmp_path / "run")
    assert path.name == "predictions.parquet"
    assert frame["sample_id"].tolist() == IDS[::-1]
    assert np.stack(frame["joint_prob"].to_numpy()).shape == (4, 10)
    assert loaded.dtype == np.float16 and loaded.shape == (4, 1, 2, 2, 2)
    assert validate_predictions(frame, labels(), maps=loaded).shape[0] == 4
    write_predictions(tmp_path / "run2", predictions())
    frame_only, no_maps = read_predictions(tmp_path / "run2")
    assert no_maps is None and len(frame_only) == 4


def test_predictions_file_errors(tmp_path: Path) -> None:
    with pytest.raises(BenchmarkError, match="no predictions.parquet in"):
        read_predictions(tmp_path)
    with pytest.raises(BenchmarkError, match="maps cover 3 windows but predictions have 4 rows"):
        write_predictions(tmp_path, predictions(), maps(3))
    with pytest.raises(BenchmarkError, match="predictions lack column"):
        write_predictions(tmp_path, predictions().drop(columns="col_prob"))


def test_full_map_shape_is_accepted_and_bad_map_shape_is_an_error() -> None:
    assert len(validate_predictions(predictions(), labels(), maps=maps(), map_shape=(4, 1, 2, 2, 2))) == 4
    with pytest.raises(BenchmarkError, match="map_shape must be \\(V, T, H, W\\) or \\(N, V, T, H, W\\), "
                                             "got \\(2, 2\\)"):
        validate_predictions(predictions(), labels(), maps=maps(), map_shape=(2, 2))


def test_paired_bootstrap_on_frames() -> None:
    """Predictions a: decisions 1,0,0,1 (Col 2/4); b: every col_prob 1 -> decisions 1,1,1,1 (Col 2/4)."""
    other = predictions().assign(col_prob=1.0)
    result = paired_bootstrap(labels(), predictions(), other, metrics=["col_acc"], n_boot=50, seed=0)["col_acc"]
    assert result["diff"] == 0.0
    same = paired_bootstrap(labels(), predictions(), predictions().iloc[::-1], metrics=["f1@4"], n_boot=20)["f1@4"]
    assert same["diff"] == 0.0 and same["p_value"] == 1.0
    with pytest.raises(BenchmarkError, match="predictions miss 1 of 4"):
        paired_bootstrap(labels(), predictions(), other.iloc[:3], metrics=["col_acc"])


def test_scalar_joint_prob_cell_is_a_length_error() -> None:
    bad = _with("joint_prob", [0.5, [0.1] * 10, [0.1] * 10, [0.1] * 10])
    with pytest.raises(BenchmarkError, match="joint_prob must hold 10 values per row; "
                                             "1 row\\(s\\) do not \\(lengths \\[-1\\]\\): 'w3'"):
        validate_predictions(bad, labels())
