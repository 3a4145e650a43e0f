"""Replicates stored in result files pair two results exactly like `compare` pairs their predictions."""
from __future__ import annotations

import base64
import json
import re

import numpy as np
import pandas as pd
import pytest

from benchmark.errors import BenchmarkError
from benchmark.metrics import kl_terms
from benchmark.results.replicates import (
    CURVE_KEY,
    PAIRED_METRICS,
    paired_difference,
    pairing_problem,
    stored_replicates,
)
from benchmark.results.schema import ResultRecord, validate_result
from benchmark.results.scoring import paired_bootstrap, score
from tests.results.result_factory import result_dict

N = 600


def _labels() -> pd.DataFrame:
    rng = np.random.default_rng(1)
    col = (rng.random(N) < 0.35).astype(int)
    joint = ((rng.random((N, 10)) < 0.3) & col[:, None].astype(bool)).astype(int)
    sequence = np.repeat(np.arange(N), rng.integers(1, 5, size=N))[:N]
    return pd.DataFrame({"sample_id": [f"w{i}" for i in range(N)], "sequence_id": sequence.astype(str),
                         "col": col, "joint": list(joint)})


def _predictions(seed: int, skill: float) -> pd.DataFrame:
    labels, rng = _labels(), np.random.default_rng(seed)
    col = labels["col"].to_numpy()
    joint = np.stack(labels["joint"].to_numpy())
    return pd.DataFrame({"sample_id": labels["sample_id"],
                         "col_prob": np.clip(skill * col + (1 - skill) * rng.random(N), 0, 1),
                         "joint_prob": list(np.clip(skill * joint + (1 - skill) * rng.random((N, 10)), 0, 1))})


def _kl(seed: int):
    rng = np.random.default_rng(seed)
    target = np.zeros((N, 1, 1, 2, 2))
    target[_labels()["col"].to_numpy() == 1, 0, 0, 0, 0] = 1.0
    pred = rng.dirichlet(np.ones(4), size=N).reshape(N, 1, 1, 2, 2)
    return kl_terms(target, pred, np.ones((N, 1, 1), dtype=bool))


def _record(predictions: pd.DataFrame, *, kl=None, n_boot: int = 200, seed: int = 0, model: str = "time2col",
            **fields) -> ResultRecord:
    scores = score(_labels(), predictions, kl=kl, n_boot=n_boot, seed=seed)
    d = result_dict(model=model, **fields)
    d["metrics"] = {k: None if v is None else v.to_dict() for k, v in scores.metrics.items()}
    d["counts"], d["curves"] = scores.counts, scores.curves
    d["seeds"]["bootstrap_seed"] = seed
    return validate_result(json.loads(json.dumps(d)), source=f"{model}.json")  # as read back from a file


def test_score_stores_the_headline_replicates_compactly() -> None:
    record = _record(_predictions(0, 0.4), kl=_kl(0))
    stored = stored_replicates(record)
    assert stored is not None and (stored.n_boot, stored.seed, stored.sequences) == (200, 0, record.counts["sequences"])
    assert sorted(stored.metrics) == sorted(PAIRED_METRICS)
    assert all(len(v) == 200 for v in stored.metrics.values())
    assert len(record.curves[CURVE_KEY]["metrics"]["col_acc"]) == 1068  # base64 of 200 float32
    without_maps = stored_replicates(_record(_predictions(0, 0.4)))
    assert without_maps is not None and "kl" not in without_maps.metrics
    assert CURVE_KEY not in score(_labels(), _predictions(0, 0.4), n_boot=0).curves


def test_paired_difference_is_compares_paired_bootstrap() -> None:
    """Two results scored separately, paired from their files, against `compare` on the predictions."""
    a_pred, b_pred = _predictions(0, 0.45), _predictions(1, 0.3)
    a, b = _record(a_pred, kl=_kl(0)), _record(b_pred, kl=_kl(1), model="copilot_3d_st")
    reference = paired_bootstrap(_labels(), a_pred, b_pred, metrics=PAIRED_METRICS, kl_a=_kl(0), kl_b=_kl(1),
                                 n_boot=200)
    for metric in PAIRED_METRICS:
        d = paired_difference(a, b, metric)
        want = reference[metric]
        assert d.diff == pytest.approx(want["diff"], abs=1e-12)
        assert (d.ci_low, d.ci_high) == pytest.approx((want["ci_low"], want["ci_high"]), abs=1e-6)  # float32 storage
        assert d.p_value == pytest.approx(want["p_value"], abs=2 / 201)
    assert paired_difference(a, b, "col_acc").ci_low > 0  # the better model is clearly better


@pytest.mark.parametrize(
    ("other", "problem"),
    [
        ({"n_boot": 0}, "no stored bootstrap replicates"),
        ({"seed": 1}, "different bootstrap \\(n_boot, seed, sequences, unit\\): \\(200, 0, \\d+, 'sequence'\\) vs "
                      "\\(200, 1, \\d+, 'sequence'\\)"),
        ({"n_boot": 100}, "different bootstrap \\(n_boot, seed, sequences, unit\\): \\(200, 0, \\d+, 'sequence'\\) vs "
                          "\\(100, 0, \\d+, 'sequence'\\)"),
        ({"split_hash": "9" * 64}, "different split file or labels"),
        ({"kl": None}, "kl undefined or not stored"),
    ],
)
def test_pairing_problems_are_named(other: dict, problem: str) -> None:
    a = _record(_predictions(0, 0.4), kl=_kl(0))
    b = _record(_predictions(1, 0.4), **({"kl": _kl(1)} | other))
    assert re.fullmatch(problem, pairing_problem(a, b, "kl") or "")
    with pytest.raises(BenchmarkError, match=f"cannot pair time2col.json with time2col.json on kl: {problem}"):
        paired_difference(a, b, "kl")


def _with_bootstrap(bootstrap: object) -> ResultRecord:
    d = result_dict()
    d["curves"][CURVE_KEY] = bootstrap
    return validate_result(d, source="r.json")


def _entry(**changes: object) -> dict:
    values = base64.b64encode(np.zeros(3, dtype="<f4").tobytes()).decode()
    return {"encoding": "float32-le-base64", "n_boot": 3, "seed": 0, "sequences": 30,
            "metrics": {"col_acc": values}} | changes


@pytest.mark.parametrize(
    ("bootstrap", "pattern"),
    [
        ([1, 2], "r.json: curves.bootstrap must hold encoding, metrics, n_boot, seed, sequences; got list"),
        ({"n_boot": 3}, "curves.bootstrap must hold .*; got \\['n_boot'\\]"),
        (_entry(encoding="json"),
         "curves.bootstrap.encoding 'json' is not supported; this copilot-bench reads 'float32-le-base64'"),
        (_entry(n_boot=-1), "curves.bootstrap.n_boot must be a non-negative integer, got -1"),
        (_entry(seed="0"), "curves.bootstrap.seed must be a non-negative integer, got '0'"),
        (_entry(metrics=[]), "curves.bootstrap.metrics must be an object"),
        (_entry(metrics={"col_acc": "***"}), "curves.bootstrap.metrics.col_acc is not float32-le-base64"),
        (_entry(n_boot=4), "curves.bootstrap.metrics.col_acc holds 3 replicates, n_boot says 4"),
    ],
)
def test_stored_replicate_errors_name_the_file_and_field(bootstrap: object, pattern: str) -> None:
    with pytest.raises(BenchmarkError, match=pattern):
        stored_replicates(_with_bootstrap(bootstrap))


def test_a_metric_undefined_in_every_replicate_is_an_error() -> None:
    nan = base64.b64encode(np.full(3, np.nan, dtype="<f4").tobytes()).decode()
    a, b = _with_bootstrap(_entry(metrics={"col_acc": nan})), _with_bootstrap(_entry())
    with pytest.raises(BenchmarkError, match="on col_acc: undefined in every replicate"):
        paired_difference(a, b, "col_acc")
