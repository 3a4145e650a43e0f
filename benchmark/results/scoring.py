"""Validate and score per-window prediction files (docs/spec.md §6 ``run`` and ``score``).

A prediction file is ``predictions.parquet`` with columns ``sample_id`` (str),
``col_prob`` (float) and ``joint_prob`` (list of 10 floats), optionally with ``maps.npy``
beside it: float16 [N, V, T, H, W] heatmaps in the parquet's row order. A file of another
name, ``<name>.parquet``, has its maps in ``<name>.maps.npy``.
"""
from __future__ import annotations

import dataclasses
import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark.constants import NUM_JOINTS
from benchmark.errors import BenchmarkError
from benchmark.metrics import KLTerms, Scores, WindowLabels, WindowPredictions, evaluate
from benchmark.metrics import paired_bootstrap as metrics_paired_bootstrap
from benchmark.results import replicates

PREDICTIONS_FILE = "predictions.parquet"
MAPS_FILE = "maps.npy"
#: Per-window KL terms an evaluation computed from its maps (sum, count, uniform per window): small
#: enough to ship where the maps (tens to hundreds of MB) are not, so ``score`` reproduces KL from them.
KL_TERMS_FILE = "kl_terms.parquet"
KL_TERM_COLUMNS = ("sample_id", "kl_sum", "kl_count", "kl_uniform")
PREDICTION_COLUMNS: tuple[str, ...] = ("sample_id", "col_prob", "joint_prob")
LABEL_COLUMNS: tuple[str, ...] = ("sample_id", "sequence_id", "col", "joint")
#: A heatmap must sum to 1 within this (float16 storage loses ~3 decimal digits).
MAP_SUM_TOLERANCE = 1e-2
#: Windows per chunk when checking memory-mapped heatmaps.
MAP_CHUNK = 256
_EXAMPLES = 3
#: len() of each cell as a ufunc (a C loop: 3x faster than a generator on 1M rows).
_LENGTH = np.frompyfunc(len, 1, 1)

__all__ = [
    "KL_TERMS_FILE", "LABEL_COLUMNS", "MAPS_FILE", "PREDICTIONS_FILE", "PREDICTION_COLUMNS", "Scores",
    "label_arrays", "maps_file", "paired_bootstrap", "prediction_arrays", "predictions_file", "read_predictions",
    "score", "validate_predictions", "write_predictions",
]


def _examples(ids: Sequence[object]) -> str:
    shown = ", ".join(repr(str(i)) for i in list(ids)[:_EXAMPLES])
    more = len(ids) - _EXAMPLES
    return f"{shown}{f' (+{more} more)' if more > 0 else ''}"


def _require_columns(frame: pd.DataFrame, required: Sequence[str], what: str) -> None:
    missing = [c for c in required if c not in frame.columns]
    if missing:
        raise BenchmarkError(
            f"{what} lack column(s) {', '.join(missing)}; required: {', '.join(required)}; "
            f"found: {', '.join(map(str, frame.columns)) or '(none)'}"
        )


def _unique_index(ids: pd.Series, what: str) -> pd.Index:
    """The ids as an Index (its hash table is reused for alignment); duplicates are an error."""
    index = pd.Index(ids)
    if not index.is_unique:
        dup = index[index.duplicated()].unique()
        raise BenchmarkError(f"{what} have {len(dup)} duplicate sample_id(s): {_examples(dup)}")
    return index


def _matrix(column: pd.Series, ids: pd.Series, what: str) -> np.ndarray:
    """Stack a column of equal-length lists into [N, 10], naming rows of the wrong length."""
    cells = column.to_numpy()
    try:
        lengths = _LENGTH(cells).astype(np.int64) if len(cells) else np.zeros(0, dtype=np.int64)
    except TypeError:  # a scalar cell
        lengths = np.array([len(v) if hasattr(v, "__len__") else -1 for v in cells], dtype=np.int64)
    bad = lengths != NUM_JOINTS
    if bad.any():
        raise BenchmarkError(
            f"{what} must hold {NUM_JOINTS} values per row; {int(bad.sum())} row(s) do not "
            f"(lengths {sorted(set(lengths[bad].tolist()))[:_EXAMPLES]}): {_examples(ids[bad].tolist())}"
        )
    if len(cells) == 0:
        return np.zeros((0, NUM_JOINTS))
    try:
        return np.concatenate(cells).astype(np.float64).reshape(len(cells), NUM_JOINTS)
    except (TypeError, ValueError) as err:
        raise BenchmarkError(f"{what} holds non-numeric values ({err})") from None


def _check_probabilities(values: np.ndarray, ids: pd.Series, what: str) -> None:
    rows = values.reshape(len(values), -1)
    nonfinite = ~np.isfinite(rows).all(axis=1)
    if nonfinite.any():
        raise BenchmarkError(f"{what} has NaN/inf in {int(nonfinite.sum())} row(s): "
                             f"{_examples(ids[nonfinite].tolist())}")
    outside = ((rows < 0) | (rows > 1)).any(axis=1)
    if outside.any():
        raise BenchmarkError(
            f"{what} must lie in [0, 1]; {int(outside.sum())} row(s) do not "
            f"(min {rows.min():.4g}, max {rows.max():.4g}): {_examples(ids[outside].tolist())}"
        )


def _numeric(column: pd.Series, what: str) -> np.ndarray:
    try:
        return column.to_numpy(dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise BenchmarkError(f"{what} must be numeric ({err})") from None


def _check_maps(maps: np.ndarray, ids: pd.Series, map_shape: tuple[int, ...] | None) -> None:
    if map_shape is not None and len(map_shape) not in (4, 5):
        raise BenchmarkError(f"map_shape must be (V, T, H, W) or (N, V, T, H, W), got {tuple(map_shape)}")
    expected = None if map_shape is None else tuple(map_shape) if len(map_shape) == 5 else (len(ids), *map_shape)
    if maps.ndim != 5 or (expected is not None and tuple(maps.shape) != expected) or len(maps) != len(ids):
        want = expected if expected is not None else f"({len(ids)}, V, T, H, W)"
        raise BenchmarkError(f"maps have shape {tuple(maps.shape)}; expected {want} "
                             "([N, V, T, H, W], predictions' row order)")
    for start in range(0, len(maps), MAP_CHUNK):
        chunk = np.asarray(maps[start : start + MAP_CHUNK], dtype=np.float64)
        rows = ids.iloc[start : start + MAP_CHUNK]
        flat = chunk.reshape(len(chunk), -1)
        bad = ~np.isfinite(flat).all(axis=1)
        if bad.any():
            raise BenchmarkError(f"maps have NaN/inf for {int(bad.sum())} window(s): {_examples(rows[bad].tolist())}")
        bad = (flat < 0).any(axis=1)
        if bad.any():
            raise BenchmarkError(f"maps have negative values for {int(bad.sum())} window(s): "
                                 f"{_examples(rows[bad].tolist())}")
        sums = chunk.sum(axis=(3, 4))
        bad = (np.abs(sums - 1) > MAP_SUM_TOLERANCE).any(axis=(1, 2))
        if bad.any():
            worst = float(sums.reshape(-1)[np.abs(sums.reshape(-1) - 1).argmax()])
            raise BenchmarkError(
                f"every map must sum to 1 (±{MAP_SUM_TOLERANCE}); {int(bad.sum())} window(s) do not "
                f"(e.g. sum {worst:.4g}): {_examples(rows[bad].tolist())}"
            )


def _aligned(
    predictions: pd.DataFrame,
    labels: pd.DataFrame,
    maps: np.ndarray | None,
    map_shape: tuple[int, ...] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate; return (order, col_prob, joint_prob) with the arrays already in the labels' order."""
    _require_columns(predictions, PREDICTION_COLUMNS, "predictions")
    _require_columns(labels, LABEL_COLUMNS, "labels")
    pred_ids = predictions["sample_id"].astype(str).reset_index(drop=True)
    label_ids = labels["sample_id"].astype(str).reset_index(drop=True)
    _unique_index(label_ids, "labels")
    if len(pred_ids) == len(label_ids) and (pred_ids.to_numpy() == label_ids.to_numpy()).all():
        order = np.arange(len(label_ids))  # already in the labels' order (the runner's case): no hashing
    else:
        order = _unique_index(pred_ids, "predictions").get_indexer(label_ids)
    missing = label_ids[order < 0]
    if len(missing):
        raise BenchmarkError(f"predictions miss {len(missing)} of {len(label_ids)} labelled window(s): "
                             f"{_examples(missing.tolist())}")
    if len(pred_ids) > len(label_ids):
        extra = pred_ids[~pred_ids.isin(label_ids)]
        raise BenchmarkError(f"predictions have {len(extra)} sample_id(s) not in the labels: "
                             f"{_examples(extra.tolist())}")
    col_prob = _numeric(predictions["col_prob"], "col_prob")
    _check_probabilities(col_prob, pred_ids, "col_prob")
    joint_prob = _matrix(predictions["joint_prob"], pred_ids, "joint_prob")
    _check_probabilities(joint_prob, pred_ids, "joint_prob")
    if maps is not None:
        _check_maps(maps, pred_ids, map_shape)
    return order, col_prob[order], joint_prob[order]


def validate_predictions(
    predictions: pd.DataFrame,
    labels: pd.DataFrame,
    *,
    maps: np.ndarray | None = None,
    map_shape: tuple[int, ...] | None = None,
) -> pd.DataFrame:
    """Check a prediction table against the labels; return it in the labels' row order.

    The returned frame's index is the original row position of each prediction, so
    ``maps[result.index.to_numpy()]`` puts heatmaps in the same order. ``map_shape`` is
    (V, T, H, W) or the full (N, V, T, H, W) when the caller knows it.
    """
    order, _, _ = _aligned(predictions, labels, maps, map_shape)
    ordered = predictions.reset_index(drop=True).iloc[order]
    return ordered.assign(sample_id=ordered["sample_id"].astype(str))


def label_arrays(labels: pd.DataFrame, *, unit: str = "sequence") -> WindowLabels:
    """Label table -> arrays for :func:`benchmark.metrics.evaluate`; ``unit`` is what the bootstrap
    resamples (``scene``: the table's ``scene_id``, then sequences within each drawn scene)."""
    from benchmark.metrics.bootstrap import UNITS

    if unit not in UNITS:
        raise BenchmarkError(f"bootstrap.unit={unit!r}: must be one of {', '.join(UNITS)}")
    _require_columns(labels, (*LABEL_COLUMNS, *(("scene_id",) if unit == "scene" else ())), "labels")
    ids = labels["sample_id"].astype(str)
    return WindowLabels(
        col=labels["col"].to_numpy(dtype=np.int64),
        joint=_matrix(labels["joint"], ids, "labels' joint").astype(np.int64),
        sequence=labels["sequence_id"].astype(str).to_numpy(),
        cluster=labels["scene_id"].astype(str).to_numpy() if unit == "scene" else None,
    )


def prediction_arrays(predictions: pd.DataFrame, *, kl: KLTerms | None = None) -> WindowPredictions:
    """Prediction table (already validated and ordered) -> arrays."""
    ids = predictions["sample_id"].astype(str)
    return WindowPredictions(
        col_prob=_numeric(predictions["col_prob"], "col_prob"),
        joint_prob=_matrix(predictions["joint_prob"], ids, "joint_prob"),
        kl=kl,
    )


def score(
    labels: pd.DataFrame,
    predictions: pd.DataFrame,
    *,
    kl: KLTerms | None = None,
    n_boot: int = 1000,
    seed: int = 0,
    unit: str = "sequence",
) -> Scores:
    """Validate, align to the labels and compute every metric with bootstrap intervals.

    ``kl`` (from :func:`benchmark.metrics.kl_terms`) must be in the labels' row order. The
    curves include the headline metrics' replicates (:mod:`benchmark.results.replicates`), so
    results can be paired later without their predictions.
    """
    _, col_prob, joint_prob = _aligned(predictions, labels, None, None)
    preds = WindowPredictions(col_prob=col_prob, joint_prob=joint_prob, kl=kl)
    scores = evaluate(label_arrays(labels, unit=unit), preds, n_boot=n_boot, seed=seed)
    stored = replicates.encode(scores, seed=seed, unit=unit)
    if stored is None:
        return scores
    return dataclasses.replace(scores, curves={**scores.curves, replicates.CURVE_KEY: stored})


def paired_bootstrap(
    labels: pd.DataFrame,
    predictions_a: pd.DataFrame,
    predictions_b: pd.DataFrame,
    *,
    metrics: str | Sequence[str],
    kl_a: KLTerms | None = None,
    kl_b: KLTerms | None = None,
    n_boot: int = 1000,
    seed: int = 0,
    unit: str = "sequence",
) -> dict[str, dict[str, float]]:
    """:func:`benchmark.metrics.paired_bootstrap` on prediction tables (each validated and aligned once)."""
    arrays = []
    for frame, kl in ((predictions_a, kl_a), (predictions_b, kl_b)):
        _, col_prob, joint_prob = _aligned(frame, labels, None, None)
        arrays.append(WindowPredictions(col_prob=col_prob, joint_prob=joint_prob, kl=kl))
    return metrics_paired_bootstrap(label_arrays(labels, unit=unit), *arrays, metrics=metrics, n_boot=n_boot,
                                    seed=seed)


def write_predictions(folder: Path, predictions: pd.DataFrame, maps: np.ndarray | None = None) -> Path:
    """Write ``predictions.parquet`` (+ ``maps.npy`` as float16) into ``folder``; return the parquet path."""
    _require_columns(predictions, PREDICTION_COLUMNS, "predictions")
    folder.mkdir(parents=True, exist_ok=True)
    table = pd.DataFrame(
        {
            "sample_id": predictions["sample_id"].astype(str).to_numpy(),
            "col_prob": _numeric(predictions["col_prob"], "col_prob"),
            "joint_prob": [list(map(float, row)) for row in predictions["joint_prob"]],
        }
    )
    path = folder / PREDICTIONS_FILE
    table.to_parquet(path, index=False)
    if maps is not None:
        if len(maps) != len(table):
            raise BenchmarkError(f"maps cover {len(maps)} windows but predictions have {len(table)} rows")
        np.save(folder / MAPS_FILE, np.asarray(maps, dtype=np.float16))
    return path


def predictions_file(path: Path) -> Path:
    """The predictions file ``path`` names: the file itself, or ``predictions.parquet`` of a folder."""
    path = Path(path)
    return path / PREDICTIONS_FILE if path.is_dir() else path


def maps_file(predictions: Path) -> Path:
    """Where the maps of a predictions file live: ``maps.npy`` beside a run's ``predictions.parquet``,
    ``<name>.maps.npy`` beside any other ``<name>.parquet`` (so two files in one folder never share maps)."""
    if predictions.name == PREDICTIONS_FILE:
        return predictions.with_name(MAPS_FILE)
    return predictions.with_name(f"{predictions.stem}.{MAPS_FILE}")


def kl_terms_file(predictions: Path) -> Path:
    """Where the KL terms of a predictions file live, by :func:`maps_file`'s rule."""
    if predictions.name == PREDICTIONS_FILE:
        return predictions.with_name(KL_TERMS_FILE)
    return predictions.with_name(f"{predictions.stem}.{KL_TERMS_FILE}")


def write_kl_terms(folder: Path, sample_ids: list[str], kl: KLTerms) -> Path:
    """``kl_terms.parquet`` into ``folder`` (one row per window, in the predictions' order)."""
    from benchmark.atomic import atomic_write_bytes

    table = pd.DataFrame({"sample_id": [str(i) for i in sample_ids], "kl_sum": kl.sum.astype(np.float64),
                          "kl_count": kl.count.astype(np.int64), "kl_uniform": kl.uniform.astype(np.float64)})
    buffer = io.BytesIO()
    table.to_parquet(buffer, index=False)
    path = folder / KL_TERMS_FILE
    atomic_write_bytes(path, buffer.getvalue())
    return path


def read_kl_terms(file: Path, sample_ids: Sequence[str]) -> KLTerms:
    """The KL terms of ``file`` in the order of ``sample_ids``; a file that lacks a window, holds a
    foreign one, or has other columns or non-finite values is refused in one line."""
    try:
        table = pd.read_parquet(file)
    except Exception as exc:  # pyarrow raises several unrelated types for damaged files
        raise BenchmarkError(f"cannot read KL terms file {file}: {str(exc).splitlines()[0]}") from None
    if list(table.columns) != list(KL_TERM_COLUMNS):
        raise BenchmarkError(f"KL terms file {file} has columns {list(table.columns)}; "
                             f"expected {list(KL_TERM_COLUMNS)}")
    table = table.set_index("sample_id")
    ids = [str(i) for i in sample_ids]
    if not table.index.is_unique or set(table.index) != set(ids):
        missing = len(set(ids) - set(table.index))
        raise BenchmarkError(f"KL terms file {file} does not hold the predictions' windows ({missing} missing, "
                             f"{len(set(table.index) - set(ids))} foreign, "
                             f"{len(table) - table.index.nunique()} repeated)")
    rows = table.loc[ids]
    values = rows[["kl_sum", "kl_uniform"]].to_numpy(dtype=np.float64)
    if not np.isfinite(values).all() or (rows["kl_count"].to_numpy() < 0).any():
        raise BenchmarkError(f"KL terms file {file} holds non-finite sums or negative counts")
    return KLTerms(sum=values[:, 0], count=rows["kl_count"].to_numpy(dtype=np.int64), uniform=values[:, 1])


def read_predictions(path: Path, *, with_maps: bool = True) -> tuple[pd.DataFrame, np.ndarray | None]:
    """Read a predictions file (or a run folder's ``predictions.parquet``) and, when present and
    wanted, memory-map its maps (:func:`maps_file`).

    ``with_maps=False`` leaves the maps untouched, for callers that only use the probabilities.
    """
    file = predictions_file(path)
    if not file.is_file():
        where = f"no {PREDICTIONS_FILE} in {path}" if Path(path).is_dir() else f"predictions file not found: {file}"
        raise BenchmarkError(where)
    try:
        frame = pd.read_parquet(file)
    except Exception as exc:  # pyarrow raises several unrelated types for damaged files
        raise BenchmarkError(f"cannot read predictions file {file}: {str(exc).splitlines()[0]}") from None
    maps_path = maps_file(file)
    if not (with_maps and maps_path.is_file()):
        return frame, None
    try:
        return frame, np.load(maps_path, mmap_mode="r")
    except (ValueError, OSError) as exc:  # a truncated or foreign .npy
        raise BenchmarkError(f"cannot read maps file {maps_path}: {str(exc).splitlines()[0]}") from None
