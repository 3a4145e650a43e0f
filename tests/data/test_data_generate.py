"""Generation driver: determinism, resume after a kill, shards + merge, workers, config checks."""
from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import pytest

from benchmark.data.format import ARRAYS, META_FILE, open_dataset
from benchmark.data.generate import ETA_AFTER_SCENES, expected_time_line, generate_dataset, merge_shards
from benchmark.errors import BenchmarkError

from .fake_sim import FakeConfig, fake_simulate

CFG = FakeConfig(num_scenes=4, sequences_per_scene=2)


def _gen(out: Path, **kw) -> Path:
    kw.setdefault("simulate", fake_simulate)
    return generate_dataset(kw.pop("config", CFG), out, progress=False, **kw)


def _same(a: Path, b: Path) -> None:
    for name in [*ARRAYS, "windows.parquet", "scenes.json"]:
        fname = name if "." in name else f"{name}.npy"
        assert (a / fname).read_bytes() == (b / fname).read_bytes(), fname
    ma, mb = (json.loads((p / META_FILE).read_text()) for p in (a, b))
    assert ma["sha256"] == mb["sha256"]


def test_deterministic_and_complete(tmp_path: Path) -> None:
    _gen(tmp_path / "a")
    _gen(tmp_path / "b")
    _same(tmp_path / "a", tmp_path / "b")
    ds = open_dataset(tmp_path / "a", verify=True)
    assert ds.rgb.shape[0] == len(ds.windows) == ds.meta["counts"]["windows"]
    assert ds.windows["sample_id"].is_unique
    assert not (tmp_path / "a" / "scenes").exists()
    assert ds.meta["statistics"]["all"]["windows"] == len(ds.windows)


def test_other_seed_differs(tmp_path: Path) -> None:
    a = open_dataset(_gen(tmp_path / "a"))
    b = open_dataset(_gen(tmp_path / "b", config=dataclasses.replace(CFG, seed=1)))
    assert a.meta["sha256"]["dataset"] != b.meta["sha256"]["dataset"]


def test_resume_after_kill_keeps_finished_scenes(tmp_path: Path) -> None:
    out = tmp_path / "run"
    _gen(out, shard=(0, 2))  # scenes 0 and 2 finished
    scenes = out / "scenes"
    # a killed worker leaves a half-written scene folder behind
    shutil.copytree(scenes / "scene_0000", scenes / "scene_0001.tmp")
    (scenes / "scene_0001.tmp" / "rgb.npy").write_bytes(b"garbage")
    with pytest.raises(BenchmarkError, match=r"2 of 4 scenes missing \(scene_0001, scene_0003\)"):
        merge_shards(out)
    seen: list[int] = []
    _gen(out, simulate=lambda c, i: seen.append(i) or fake_simulate(c, i))
    assert seen == [1, 3]  # finished scenes are not simulated again; the .tmp leftover is redone
    _gen(tmp_path / "clean")
    _same(out, tmp_path / "clean")


def test_finished_scene_not_redone(tmp_path: Path) -> None:
    out = tmp_path / "run"
    _gen(out, shard=(1, 2))
    stamp = {p.name: p.stat().st_mtime_ns for p in (out / "scenes").iterdir()}
    _gen(out, shard=(1, 2))
    assert {p.name: p.stat().st_mtime_ns for p in (out / "scenes").iterdir()} == stamp


def test_shards_merge_equal_single_run(tmp_path: Path) -> None:
    out = tmp_path / "sharded"
    for k in range(3):
        _gen(out, shard=(k, 3))
    merge_shards(out)
    _gen(tmp_path / "single")
    _same(out, tmp_path / "single")


@pytest.mark.slow
def test_two_workers_equal_one(tmp_path: Path) -> None:
    _gen(tmp_path / "w2", workers=2)
    _gen(tmp_path / "w1")
    _same(tmp_path / "w1", tmp_path / "w2")


def test_changed_config_refused(tmp_path: Path) -> None:
    out = tmp_path / "run"
    _gen(out, shard=(0, 2))
    with pytest.raises(BenchmarkError, match="different generator config .*seed"):
        _gen(out, config=dataclasses.replace(CFG, seed=5))
    _gen(out)
    with pytest.raises(BenchmarkError, match="already holds a dataset"):
        _gen(out, config=dataclasses.replace(CFG, seed=5))


@pytest.mark.parametrize("kw, msg", [({"workers": 0}, "workers must be >= 1, got 0"),
                                     ({"shard": (2, 2)}, r"shard must be \(k, n\).*got \(2, 2\)")])
def test_bad_arguments(tmp_path: Path, kw: dict, msg: str) -> None:
    with pytest.raises(BenchmarkError, match=msg):
        _gen(tmp_path / "x", **kw)


def test_merge_of_non_generation_folder(tmp_path: Path) -> None:
    with pytest.raises(BenchmarkError, match="not a generation folder.*generator.json"):
        merge_shards(tmp_path)


def test_scene_without_sequences(tmp_path: Path) -> None:
    def sim(config: FakeConfig, index: int):
        result = fake_simulate(config, index)
        return dataclasses.replace(result, sequences=[]) if index == 1 else result

    ds = open_dataset(_gen(tmp_path / "a", simulate=sim), verify=True)
    assert "scene_0001" not in set(ds.windows["scene_id"]) and ds.meta["counts"]["scenes"] == 4
    with pytest.raises(BenchmarkError, match="produced no windows \\(4 scenes\\)"):
        _gen(tmp_path / "b", config=dataclasses.replace(CFG, sequences_per_scene=0))


def test_corrupt_generator_file_on_resume(tmp_path: Path) -> None:
    out = tmp_path / "run"
    _gen(out, shard=(0, 2))
    (out / "generator.json").write_text('{"seed": ')
    with pytest.raises(BenchmarkError, match=f"corrupt generator config {out / 'generator.json'}"):
        _gen(out)


def test_duplicate_sequence_ids_refused(tmp_path: Path) -> None:
    def sim(config: FakeConfig, index: int):  # every scene claims scene 0's sequence ids
        result = fake_simulate(config, index)
        return dataclasses.replace(result, sequences=[dataclasses.replace(s, sequence_id=f"scene_0000_seq_{k:03d}")
                                                      for k, s in enumerate(result.sequences)])

    with pytest.raises(BenchmarkError, match="duplicate sample id 'scene_0000_seq_000_w00' .*must be unique"):
        _gen(tmp_path / "a", simulate=sim)


def test_expected_time_line() -> None:
    assert expected_time_line("simulate x", 3, 40, 60.0) == \
        "simulate x: 3 of 40 scenes took 60 s; expected total about 13 min, about 12 min remaining"
    assert expected_time_line("simulate x", 3, 4, 30.0) == \
        "simulate x: 3 of 4 scenes took 30 s; expected total about 40 s, about 10 s remaining"


@pytest.mark.parametrize("workers", [1, 2])
def test_generate_prints_its_expected_time_once(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                workers: int) -> None:
    config = dataclasses.replace(CFG, num_scenes=ETA_AFTER_SCENES + 1)
    generate_dataset(config, tmp_path / "a", workers=workers, simulate=fake_simulate)
    lines = [line for line in capsys.readouterr().out.splitlines() if "expected total" in line]
    n = ETA_AFTER_SCENES
    assert len(lines) == 1 and lines[0].startswith(f"simulate fake_tiny: {n} of {n + 1} scenes took")


def test_no_expected_time_when_the_first_scenes_are_all(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = dataclasses.replace(CFG, num_scenes=ETA_AFTER_SCENES)
    generate_dataset(config, tmp_path / "a", simulate=fake_simulate)
    assert "expected total" not in capsys.readouterr().out
