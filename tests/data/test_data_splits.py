"""Split files: proportions, determinism, hashes, mismatch and name errors."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from benchmark.constants import SUBSETS
from benchmark.data import splits
from benchmark.data.format import Dataset, open_dataset
from benchmark.data.generate import generate_dataset
from benchmark.data.splits import (
    Split,
    check_split_matches,
    find_split,
    load_split,
    make_split,
    read_split,
    split_for_dataset,
    write_split,
)
from benchmark.errors import BenchmarkError
from benchmark.results.schema import load_result
from benchmark.sim.config import SIM_VERSION

from .fake_sim import FakeConfig, fake_simulate


def test_subsets_partition_sequences(fake_dataset: Dataset, fake_split: Split) -> None:
    ids = [s for name in SUBSETS for s in fake_split.subsets[name]]
    assert sorted(ids) == sorted(fake_dataset.sequences["sequence_id"])
    assert all(fake_split.subsets[name] for name in SUBSETS)
    seq_scene = dict(zip(fake_dataset.sequences["sequence_id"], fake_dataset.sequences["scene_id"]))
    unseen = {seq_scene[s] for s in fake_split.subsets["test_unseen_scenes"]}
    seen = {seq_scene[s] for n in ("train", "val", "test_unseen_motions") for s in fake_split.subsets[n]}
    assert len(unseen) == 1 and not unseen & seen  # 20 % of 5 scenes
    check_split_matches(fake_split, fake_dataset)


def test_sequences_without_windows_are_left_out(fake_dataset: Dataset) -> None:
    gone = fake_dataset.sequences["sequence_id"].iloc[0]
    windows = fake_dataset.windows[fake_dataset.windows["sequence_id"] != gone]
    subsets = make_split(dataclasses.replace(fake_dataset, windows=windows), 0)["subsets"]
    listed = {s for ids in subsets.values() for s in ids}
    assert gone not in listed and listed == set(windows["sequence_id"])


def test_dataset_without_a_split_says_how_to_make_one(fake_dataset: Dataset, tmp_path: Path) -> None:
    moved = dataclasses.replace(fake_dataset, path=tmp_path)
    with pytest.raises(BenchmarkError, match=rf"dataset 'fake_tiny' has no split: neither {tmp_path}/fake_tiny.v1.json"
                                             r".*copilot-bench make-split data=fake_tiny"):
        split_for_dataset(moved)
    assert write_split(moved) == tmp_path / "fake_tiny.v1.json"     # not a shipped tier: its own folder
    assert split_for_dataset(moved).path == tmp_path / "fake_tiny.v1.json"


def test_deterministic(fake_dataset: Dataset) -> None:
    assert make_split(fake_dataset, 0) == make_split(fake_dataset, 0)
    assert make_split(fake_dataset, 0)["subsets"] != make_split(fake_dataset, 1)["subsets"]


def test_file_hash(fake_split: Split) -> None:
    import hashlib
    assert fake_split.sha256 == hashlib.sha256(fake_split.path.read_bytes()).hexdigest()


def test_mismatch_names_both(fake_dataset: Dataset, fake_split: Split) -> None:
    other = dataclasses.replace(fake_split, labels_sha256="0" * 64, dataset_name="synth_small")
    with pytest.raises(BenchmarkError, match=r"made for dataset 'synth_small', labels sha256 000000000000\).*"
                                             rf"dataset 'fake_tiny'.*{fake_dataset.labels_sha256[:12]}"):
        check_split_matches(other, fake_dataset)


def test_unknown_subset(fake_split: Split) -> None:
    with pytest.raises(BenchmarkError, match="unknown subset 'tran'. Did you mean 'train'"):
        fake_split.subset("tran")


def test_unknown_tier() -> None:
    with pytest.raises(BenchmarkError, match="unknown split tier 'synth_nope'"):
        load_split("synth_nope")


def test_malformed_file(fake_split: Split, tmp_path: Path) -> None:
    d = json.loads(fake_split.path.read_text())
    del d["subsets"]["val"]
    (tmp_path / "x.v1.json").write_text(json.dumps(d))
    with pytest.raises(BenchmarkError, match="malformed split file .*x.v1.json: KeyError 'val'"):
        read_split(tmp_path / "x.v1.json")
    d = json.loads(fake_split.path.read_text())
    d["subsets"]["val"].append(d["subsets"]["train"][0])
    (tmp_path / "x.v1.json").write_text(json.dumps(d))
    with pytest.raises(BenchmarkError, match="in both train and val"):
        read_split(tmp_path / "x.v1.json")
    with pytest.raises(BenchmarkError, match="split file missing"):
        read_split(tmp_path / "none.v1.json")


def test_write_names_file_by_tier(fake_dataset: Dataset, tmp_path: Path) -> None:
    assert write_split(fake_dataset, folder=tmp_path).name == "fake_tiny.v1.json"


def test_committed_synth_tiny_split() -> None:
    split = load_split("synth_tiny")
    assert split.tier == "synth_tiny" and split.version == 1 and len(split.labels_sha256) == 64
    assert all(split.subsets[name] for name in SUBSETS)
    assert split.path.name == f"synth_tiny.sim{SIM_VERSION}.v1.json"  # the simulator version its data has


def test_committed_results_record_the_hash_of_the_shipped_split() -> None:
    """The hash is of the file's bytes, not its name: renaming the split kept every recorded hash."""
    from benchmark.results.publish import collect_results

    results = collect_results([Path(__file__).resolve().parents[2] / "leaderboards"])
    assert results
    for path in results:
        record = load_result(path)
        assert load_split(record.data.name).sha256 == record.split.sha256, path


def test_a_shipped_tier_split_is_named_by_simulator_version(fake_dataset: Dataset, tmp_path: Path) -> None:
    tier = dataclasses.replace(fake_dataset, meta={**fake_dataset.meta, "name": "synth_tiny"})
    assert write_split(tier, folder=tmp_path).name == f"synth_tiny.sim{SIM_VERSION}.v1.json"


def test_a_split_under_its_older_name_is_still_read(fake_split: Split, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """``<tier>.v1.json``, the name before the simulator version was part of it; the current name wins."""
    older = tmp_path / "synth_old.v1.json"
    older.write_bytes(fake_split.path.read_bytes())
    monkeypatch.setattr(splits, "_splits_dir", lambda: tmp_path)
    assert load_split("synth_old").path == older
    assert find_split("synth_old", tmp_path / "elsewhere").path == older
    current = tmp_path / f"synth_old.sim{SIM_VERSION}.v1.json"
    current.write_bytes(fake_split.path.read_bytes())
    assert load_split("synth_old").path == current
    with pytest.raises(BenchmarkError, match=r"unknown split tier 'synth_ol'\. "
                                             r"Did you mean 'synth_old'\? Valid: synth_old$"):
        load_split("synth_ol")


def test_one_scene_cannot_be_split(tmp_path: Path) -> None:
    out = generate_dataset(FakeConfig(num_scenes=1), tmp_path / "one", progress=False, simulate=fake_simulate)
    with pytest.raises(BenchmarkError, match="dataset 'fake_tiny' has 1 scene\\(s\\); a split needs at least 2"):
        make_split(open_dataset(out))


def _edited(fake_split: Split, tmp_path: Path, edit) -> Split:
    d = json.loads(fake_split.path.read_text())
    edit(d["subsets"])
    (tmp_path / "fake_tiny.v1.json").write_text(json.dumps(d))
    return read_split(tmp_path / "fake_tiny.v1.json")


def test_held_out_scene_moved_into_train_is_refused(fake_dataset: Dataset, fake_split: Split, tmp_path: Path) -> None:
    """Issue 11.11: a test sequence moved into train kept the labels hash and was accepted."""
    def move(subsets: dict) -> None:
        subsets["train"].append(subsets["test_unseen_scenes"].pop(0))

    split = _edited(fake_split, tmp_path, move)
    with pytest.raises(BenchmarkError, match=r"fake_tiny.v1.json: scene scene_\d+ is held out \(test_unseen_scenes\) "
                                             r"but its sequence .* is in train; restore the file or remake it"):
        check_split_matches(split, fake_dataset)


def test_dropped_and_foreign_sequences_are_refused(fake_dataset: Dataset, fake_split: Split, tmp_path: Path) -> None:
    split = _edited(fake_split, tmp_path, lambda subsets: subsets["test_unseen_motions"].pop())
    with pytest.raises(BenchmarkError, match=r"1 sequence\(s\) with windows in no subset"):
        check_split_matches(split, fake_dataset)
    split = _edited(fake_split, tmp_path, lambda subsets: subsets["val"].append("scene_0099_seq_000"))
    with pytest.raises(BenchmarkError, match=r"1 sequence\(s\) not in dataset 'fake_tiny', e.g. 'scene_0099_seq_000'"):
        check_split_matches(split, fake_dataset)


def test_v2_val_is_whole_scenes_in_no_other_subset(fake_dataset: Dataset, tmp_path: Path) -> None:
    split = read_split(write_split(fake_dataset, folder=tmp_path, version=2))
    assert split.path.name == "fake_tiny.v2.json" and split.version == 2
    scene_of = dict(zip(fake_dataset.sequences["sequence_id"], fake_dataset.sequences["scene_id"]))
    scenes = {name: {scene_of[s] for s in ids} for name, ids in split.subsets.items()}
    assert scenes["val"] == set(split.val_scenes) and len(split.val_scenes) == 1     # 10 % of 5 scenes, at least 1
    assert not scenes["val"] & (scenes["train"] | scenes["test_unseen_motions"] | scenes["test_unseen_scenes"])
    assert scenes["test_unseen_motions"] <= scenes["train"]       # unseen motions: new walks in training scenes
    check_split_matches(split, fake_dataset)
    assert split_for_dataset(dataclasses.replace(fake_dataset, path=tmp_path)).path == split.path   # v2 before v1


def test_v1_is_made_as_before_when_v2_exists(fake_dataset: Dataset, fake_split: Split, tmp_path: Path) -> None:
    """The old version stays readable and byte for byte what it was: v2 is a new file, not a new v1."""
    assert write_split(fake_dataset, folder=tmp_path, version=1).read_bytes() == fake_split.path.read_bytes()
    assert make_split(fake_dataset, 0, 2)["subsets"]["test_unseen_scenes"] == json.loads(
        fake_split.path.read_text())["subsets"]["test_unseen_scenes"]


def test_v2_val_sequence_moved_into_train_is_refused(fake_dataset: Dataset, tmp_path: Path) -> None:
    path = write_split(fake_dataset, folder=tmp_path, version=2)
    d = json.loads(path.read_text())
    d["subsets"]["train"].append(d["subsets"]["val"].pop(0))
    path.write_text(json.dumps(d))
    with pytest.raises(BenchmarkError, match=r"fake_tiny.v2.json: scene scene_\d+ is a val scene but its sequence "
                                             r".* is in train \(v2 val is whole scenes\)"):
        check_split_matches(read_split(path), fake_dataset)


def test_unknown_split_version_names_the_valid_ones(fake_dataset: Dataset, fake_split: Split, tmp_path: Path) -> None:
    with pytest.raises(BenchmarkError, match="split version 3 is not one of 1, 2"):
        make_split(fake_dataset, 0, 3)
    d = json.loads(fake_split.path.read_text())
    d["version"] = 7
    (tmp_path / "x.v1.json").write_text(json.dumps(d))
    with pytest.raises(BenchmarkError, match=r"malformed split file .*x.v1.json: split version 7 is not one of 1, 2"):
        read_split(tmp_path / "x.v1.json")


def test_a_tier_names_the_version_its_split_is_made_at() -> None:
    assert splits.tier_split_version("synth_small") == 1
    assert splits.tier_split_version("synth_scenes") == 2
    assert splits.tier_split_version("an_imported_dataset") == 1


def test_make_split_is_a_command(capsys, tiny_data_root: Path, tmp_path: Path) -> None:
    """`copilot-bench make-split` writes an imported dataset's split into its folder, at the version asked."""
    from benchmark.cli import main
    from tests.cli_helpers import cli_fails

    export, data = tmp_path / "release", tmp_path / "data"
    main(["export-official", "data=synth_tiny", f"paths.data={tiny_data_root}", f"out={export}"])
    main(["import-official", str(export), "name=imported", f"paths.data={data}"])
    capsys.readouterr()
    main(["make-split", "data=imported", f"paths.data={data}", "split_version=2"])
    out = capsys.readouterr().out.strip()
    assert out.startswith(f"wrote {data / 'imported' / 'imported.v2.json'}: train=") and "val=" in out
    assert read_split(data / "imported" / "imported.v2.json").version == 2
    cli_fails(capsys, ["make-split", "data=imported", f"paths.data={data}", "split_version=3"],
              "split_version=3", "1, 2")


def test_a_split_file_is_never_replaced_by_another(fake_dataset: Dataset, tmp_path: Path) -> None:
    """make-split of an edited dataset must not move a test subset under finished results: the same split
    again is a no-op, another one is refused naming both hashes."""
    path = write_split(fake_dataset, folder=tmp_path)
    before = path.read_bytes()
    assert write_split(fake_dataset, folder=tmp_path) == path and path.read_bytes() == before
    with pytest.raises(BenchmarkError, match=r"fake_tiny.v1.json already holds another split of 'fake_tiny' "
                                             r"\(sha256 [0-9a-f]{12}, not the [0-9a-f]{12} this dataset makes\).*"
                                             r"delete that file first"):
        write_split(fake_dataset, folder=tmp_path, seed=1)
    assert path.read_bytes() == before


def test_a_shipped_tier_split_is_neither_replaced_nor_superseded(fake_dataset: Dataset, tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """In the shipped folder a tier gets only its own version (its YAML's split_version), and a dataset
    that makes another split is told to regenerate itself, not the shipped split."""
    monkeypatch.setattr(splits, "_splits_dir", lambda: tmp_path)
    tier = dataclasses.replace(fake_dataset, meta={**fake_dataset.meta, "name": "synth_tiny"})
    path = write_split(tier)
    with pytest.raises(BenchmarkError, match=r"tier 'synth_tiny' uses split version 1 .*a v2 file among the shipped "
                                             r"splits would replace it"):
        write_split(tier, version=2)
    with pytest.raises(BenchmarkError, match=r"regenerate the dataset with `copilot-bench generate data=synth_tiny` "
                                             r"to match the shipped split"):
        write_split(tier, seed=1)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]
    stale = dataclasses.replace(read_split(path), labels_sha256="0" * 64)
    with pytest.raises(BenchmarkError, match=r"regenerate the dataset with `copilot-bench generate data=synth_tiny` "
                                             r"\(a shipped split is fixed\)"):
        check_split_matches(stale, tier)


def test_only_a_tier_made_without_a_split_is_read_whole(fake_dataset: Dataset) -> None:
    """evaluate without subset= reads the probe tier (corpus: true) whole; any other dataset whose split
    file is missing is an error, not every window under a split's name."""
    from benchmark.eval.transfer import subset_split

    probe = dataclasses.replace(fake_dataset, meta={**fake_dataset.meta, "name": "synth_probe"})
    subset, split = subset_split(probe, None, "unseen_scenes")
    assert subset == "all" and sorted(split.subsets["all"]) == sorted(fake_dataset.sequences["sequence_id"])
    with pytest.raises(BenchmarkError, match=r"dataset 'fake_tiny' has no split.*or score every window with "
                                             r"subset=all"):
        subset_split(fake_dataset, None, "unseen_scenes")
