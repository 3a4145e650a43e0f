"""Issue 26: the readers a user hands files to — result files, predictions files, the authors' release
layout — fed seeded random damage. Each damaged input is either read correctly or refused with one
``BenchmarkError`` line; no other exception (a traceback) may escape."""
from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from benchmark.errors import BenchmarkError
from benchmark.results.schema import validate_result
from benchmark.results.scoring import read_predictions, validate_predictions
from tests.data.release_fixture import SCENES, build_release
from tests.results.result_factory import result_dict

CASES = 60
#: Values a damaged field may get: every JSON type, NaN/inf, out-of-range numbers, nesting.
JUNK: tuple[Any, ...] = (None, True, 0, -1, 1.5, float("nan"), float("inf"), "", "x" * 300, [], [1, "a"], {},
                         {"value": 2.0}, {"value": None, "ci_low": 0.1, "ci_high": 0.2})


def _one_line(exc: BenchmarkError) -> None:
    assert "\n" not in str(exc) and str(exc), repr(exc)


def _paths(tree: Any, prefix: tuple = ()) -> list[tuple]:
    if isinstance(tree, dict):
        return [prefix] + [p for k, v in tree.items() for p in _paths(v, (*prefix, k))]
    return [prefix]


def _damage(tree: dict[str, Any], rng: np.random.Generator) -> dict[str, Any]:
    out = copy.deepcopy(tree)
    for _ in range(int(rng.integers(1, 4))):
        paths = [p for p in _paths(out) if p]
        path = paths[int(rng.integers(len(paths)))]
        parent = out
        for key in path[:-1]:
            parent = parent[key]
        if not isinstance(parent, dict):
            continue
        action = int(rng.integers(3))
        if action == 0:
            del parent[path[-1]]
        elif action == 1:
            parent[path[-1]] = JUNK[int(rng.integers(len(JUNK)))]
        else:
            parent[f"extra_{int(rng.integers(100))}"] = 1
    return out


@pytest.mark.parametrize("seed", range(CASES))
def test_damaged_result_files_are_one_line(seed: int) -> None:
    rng = np.random.default_rng(seed)
    damaged = _damage(result_dict(), rng)
    try:
        validate_result(json.loads(json.dumps(damaged, allow_nan=True)), source="fuzz.json")
    except BenchmarkError as exc:
        _one_line(exc)


def _labels(n: int = 12) -> pd.DataFrame:
    rng = np.random.default_rng(0)
    return pd.DataFrame({"sample_id": [f"s{i:02d}" for i in range(n)], "sequence_id": [f"q{i // 3}" for i in range(n)],
                         "col": rng.integers(0, 2, n), "joint": [list(rng.integers(0, 2, 10)) for _ in range(n)]})


def _damage_predictions(frame: pd.DataFrame, rng: np.random.Generator) -> pd.DataFrame:
    frame = frame.copy()
    action = int(rng.integers(7))
    i = int(rng.integers(len(frame)))
    if action == 0:
        frame = frame.drop(columns=[frame.columns[int(rng.integers(frame.shape[1]))]])
    elif action == 1:
        frame.loc[i, "col_prob"] = [np.nan, -0.5, 1.5, np.inf][int(rng.integers(4))]
    elif action == 2:
        frame.at[i, "joint_prob"] = list(rng.random(int(rng.integers(0, 15))))
    elif action == 3:
        frame.loc[i, "sample_id"] = frame.loc[(i + 1) % len(frame), "sample_id"]
    elif action == 4:
        frame = frame.drop(index=i)
    elif action == 5:
        frame["col_prob"] = frame["col_prob"].astype(str)
    else:
        frame.loc[i, "sample_id"] = "foreign"
    return frame


@pytest.mark.parametrize("seed", range(CASES))
def test_damaged_predictions_files_are_one_line(seed: int, tmp_path: Path) -> None:
    rng = np.random.default_rng(seed)
    labels = _labels()
    good = pd.DataFrame({"sample_id": labels["sample_id"], "col_prob": rng.random(len(labels)),
                         "joint_prob": [list(rng.random(10)) for _ in range(len(labels))]})
    path = tmp_path / "p.parquet"
    if seed % 5 == 4:                         # damaged bytes rather than damaged values
        good.to_parquet(path)
        data = bytearray(path.read_bytes())
        cut = int(rng.integers(1, len(data)))
        path.write_bytes(bytes(data[:cut]) if seed % 2 else bytes(data[:cut]) + b"\x00" * 16 + bytes(data[cut + 16:]))
    else:
        _damage_predictions(good, rng).to_parquet(path)
    try:
        frame, _ = read_predictions(path)
        validate_predictions(frame, labels)
    except BenchmarkError as exc:
        _one_line(exc)


@pytest.fixture(scope="module")
def release(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_release(tmp_path_factory.mktemp("release"), SCENES)


@pytest.mark.parametrize("seed", range(12))
def test_damaged_release_files_are_refused_in_one_line(seed: int, release: Path, tmp_path: Path) -> None:
    from benchmark.data.official import import_official

    rng = np.random.default_rng(seed)
    src = Path(shutil.copytree(release, tmp_path / "src"))
    files = sorted(p for p in src.rglob("*") if p.is_file())
    for _ in range(3):
        victim = files[int(rng.integers(len(files)))]
        data = victim.read_bytes()
        action = int(rng.integers(3))
        if action == 0:
            victim.write_bytes(data[: int(rng.integers(0, max(1, len(data))))])
        elif action == 1:
            victim.write_bytes(bytes(rng.integers(0, 256, size=max(1, len(data)), dtype=np.uint8)))
        else:
            victim.unlink()
            files.remove(victim)
    try:
        summary = import_official(src, tmp_path / "out", name="fuzzed", image_size=16, progress=False)
    except BenchmarkError as exc:
        _one_line(exc)
        return
    assert all("\n" not in str(r) for r in summary.refused)
