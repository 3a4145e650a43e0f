"""`copilot-bench pretrain`: the backbone an adapter starts from, pretrained on a dataset's train subset."""
from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from benchmark.cli import main
from benchmark.constants import VIEWS
from benchmark.data.format import open_dataset
from benchmark.data.loader import WindowDataset
from benchmark.data.splits import read_split, whole_dataset_split, write_split
from benchmark.errors import BenchmarkError
from benchmark.registry import get_adapter_factory
from benchmark.train.pretext import ClipSampler, PretextConfig, check_corpus, pretrain
from benchmark.train.pretrained import tier_file
from tests.cli_helpers import cli_fails


def _pretrain(data_root, *args):
    main(["pretrain", "data=synth_tiny", f"paths.data={data_root}", "pretrain.steps=2", "pretrain.batch=2", *args])


def test_pretrain_writes_a_backbone_the_adapter_starts_from(tiny_data_root, tmp_path, capsys):
    """Two steps on synth_tiny's train subset: the file, its JSON record and PNG; the adapter's own
    loader reads every tensor of it, and a second call refuses to overwrite it."""
    from baselines.pretrained import map_timesformer
    from benchmark.registry import build_adapter

    out = tmp_path / "joint.pyth"
    _pretrain(tiny_data_root, "model=copilot_4d_stv_full", f"out={out}")
    assert capsys.readouterr().out.startswith(f"wrote {out} (")
    whole = torch.load(out, map_location="cpu", weights_only=True)
    record = whole["copilot_bench"]
    dataset = open_dataset(tiny_data_root / "synth_tiny")
    split = read_split(write_split(dataset, folder=tmp_path / "split"))
    assert record["recipe"]["attention"] == "joint" and record["recipe"]["steps"] == 2
    assert record["data"]["dataset"] == "synth_tiny" and record["data"]["subset"] == "train"
    assert record["data"]["windows"] == len(WindowDataset(dataset, split, "train"))
    assert json.loads(out.with_suffix(".json").read_text())["final_mse"] == record["final_mse"]
    assert out.with_suffix(".png").stat().st_size > 0
    adapter = build_adapter("copilot_4d_stv_full", views="all", modality="rgb", map=True, image_size=64, size="cpu")
    state = {k.removeprefix("model."): v for k, v in whole["model_state"].items()}
    assert map_timesformer(adapter, state, prefix="", source=str(out)).unused == []
    before = out.read_bytes()
    cli_fails(capsys, ["pretrain", "data=synth_tiny", f"paths.data={tiny_data_root}", f"out={out}"],
              f"refusing to overwrite finished file {out}; pass out= elsewhere or delete it first")
    assert out.read_bytes() == before


def test_pretrain_refuses_bad_settings_an_adapter_without_a_pretext_and_missing_data(tiny_data_root, tmp_path,
                                                                                     capsys):
    root = [f"paths.data={tiny_data_root}", "data=synth_tiny"]
    cli_fails(capsys, ["pretrain", *root, "pretrain.steps=0"], "pretrain.steps")
    cli_fails(capsys, ["pretrain", *root, "pretrain.lr=-1"], "pretrain.lr")
    cli_fails(capsys, ["pretrain", *root, "pretrain.shuffle=1.5"], "pretrain.shuffle")
    cli_fails(capsys, ["pretrain", *root, "model=time2col"],
              "adapter 'time2col' has no backbone to pretrain",
              "adapters with one: copilot_3d_st, copilot_4d_stv_div, copilot_4d_stv_full")
    cli_fails(capsys, ["pretrain", f"paths.data={tmp_path}", "data=synth_tiny"], str(tmp_path / "synth_tiny"))
    assert not list(tmp_path.iterdir())      # pretrain never generates a dataset


def test_an_adapter_with_a_pretext_but_no_shipped_file_needs_out(tiny_data_root, monkeypatch, capsys):
    """A plug-in may say how its backbone pretrains without shipping one: there is no file to sit beside."""
    from benchmark import registry

    class PretextOnly:
        pretext = staticmethod(get_adapter_factory("copilot_4d_stv_full").pretext)

    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    registry.register_adapter("pretext_only")(PretextOnly)
    cli_fails(capsys, ["pretrain", "model=pretext_only", "data=synth_tiny", f"paths.data={tiny_data_root}"],
              "adapter 'pretext_only' ships no backbone file for a tier's own to sit beside; pass out=FILE")


def test_pretrain_writes_a_tiers_own_backbone_beside_the_shipped_one_by_default():
    shipped = get_adapter_factory("copilot_4d_stv_div").SHIPPED_INIT
    assert tier_file(shipped, "synth_scenes").name == "timesformer_divst_simdepth_synth_scenes_cpu.pyth"
    assert tier_file(shipped, "synth_scenes").is_file()          # the committed one, made this way
    assert get_adapter_factory("copilot_3d_st").pretext().attention == "joint"
    assert get_adapter_factory("copilot_4d_stv_div").pretext().attention == "divided"


def test_pretrain_stops_on_an_empty_subset_and_on_a_diverging_loss(tiny_data_root, tmp_path):
    dataset = open_dataset(tiny_data_root / "synth_tiny")
    split = read_split(write_split(dataset, folder=tmp_path))
    moved = {**split.subsets, "train": [], "val": [*split.subsets["val"], *split.subsets["train"]]}
    empty = dataclasses.replace(split, subsets=moved)      # still a partition, with no training sequence
    with pytest.raises(BenchmarkError, match=r"subset 'train' of .*synth_tiny has no windows to pretrain on"):
        ClipSampler([(dataset, empty, "train")], seed=0)

    class NaNClips:
        def batch(self, size):
            return torch.full((size, 1, 5, 3, 64, 64), float("nan")), torch.zeros(size, 1, 5, 1, 64, 64)

    pretext = get_adapter_factory("copilot_4d_stv_div").pretext()
    with pytest.raises(BenchmarkError, match=r"pretraining diverged at step 0: loss nan; try a lower pretrain.lr "
                                             r"than 0.001"):
        pretrain(NaNClips(), PretextConfig(steps=2, batch=2), pretext, progress=False)


def test_pretrain_pools_a_corpus_and_refuses_one_that_repeats_the_benchmarks_scenes(tiny_data_root, tmp_path):
    dataset = open_dataset(tiny_data_root / "synth_tiny")
    split = read_split(write_split(dataset, folder=tmp_path))
    whole = whole_dataset_split(dataset)
    assert whole.subsets == {"all": sorted(dataset.sequences["sequence_id"])}
    train = len(WindowDataset(dataset, split, "train"))
    sampler = ClipSampler([(dataset, split, "train"), (dataset, whole, "all")], seed=0)
    assert sampler.sizes == [train, len(dataset.windows)] and len(sampler) == train + len(dataset.windows)
    for pooled, item in ((train - 1, None), (train, 0), (len(sampler) - 1, len(dataset.windows) - 1)):
        rgb, depth = sampler.clip(pooled, 2)
        source = WindowDataset(dataset, split, "train", views=[VIEWS[2]]) if item is None else \
            WindowDataset(dataset, whole, "all", views=[VIEWS[2]])
        assert torch.equal(rgb, source.frames(train - 1 if item is None else item))
        assert depth.shape[-3] == 1
    rgb, depth = sampler.batch(3)
    assert rgb.shape[:3] == (3, 1, 5) and depth.shape[2:4] == (5, 1)

    with pytest.raises(BenchmarkError, match=r"pretrain.corpus .*synth_tiny \('synth_tiny', generator seed 7\) would "
                                             r"repeat the scenes of data=synth_tiny, its held-out ones included"):
        check_corpus(dataset, dataset)
    renamed = dataclasses.replace(dataset, meta={**dataset.meta, "name": "corpus"})
    with pytest.raises(BenchmarkError, match=r"\('corpus', generator seed 7\) would repeat"):
        check_corpus(renamed, dataset)      # another name, the same scenes
    other = dataclasses.replace(dataset, meta={**renamed.meta, "generator": {**dataset.meta["generator"], "seed": 8}})
    check_corpus(other, dataset)
    imported = {k: v for k, v in dataset.meta.items() if k != "generator"}
    check_corpus(dataclasses.replace(dataset, meta={**imported, "name": "corpus"}),
                 dataclasses.replace(dataset, meta=imported))   # no seeds: different names suffice
