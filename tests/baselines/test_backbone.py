"""The simulator-pretrained backbone (baselines/backbone.py) and ``pretrained: shipped`` (protocol=cpu)."""
from __future__ import annotations

import json
import re

import pytest
import torch
from omegaconf import OmegaConf

from baselines.backbone import BACKBONES, FORMAT, depth_targets, timesformer_state
from baselines.common import INPUT_STATS, SHIPPED_FILES
from baselines.pretrained import map_timesformer
from benchmark.atomic import sha256_file
from benchmark.conf import compose_option
from benchmark.constants import NUM_FRAMES
from benchmark.data.splits import load_split
from benchmark.errors import BenchmarkError
from benchmark.registry import build_adapter, get_adapter_factory
from benchmark.train.pretrained import InitFile, load_init, resolve_init

SHIPPED = OmegaConf.create({"name": "cpu", "pretrained": "shipped"})
#: Each transformer -> the attention of the shipped backbone it starts from: joint where its one
#: attention is joint (3D ST, 4D full), divided for the divided adapter.
TRANSFORMERS = {"copilot_3d_st": "joint", "copilot_4d_stv_full": "joint", "copilot_4d_stv_div": "divided"}


def model_cfg(name: str, *, size: str = "cpu", **kw) -> dict:
    return {"name": name, "views": "all", "modality": "rgb", "map": True, "size": size, "options": {}, **kw}


@pytest.mark.parametrize("attention", sorted(BACKBONES))
def test_the_exported_file_is_the_pretrained_network_under_timesformer_names(attention):
    """Export, then load through the Kinetics loader into a fresh network: the same function (the
    single view's embedding was folded into the space embedding, so the new one is zeroed here)."""
    torch.manual_seed(0)
    network = BACKBONES[attention]
    trained = network(image_size=32, size="tiny")
    with torch.no_grad():
        for p in trained.parameters():
            p.add_(torch.randn_like(p) * 0.1)
    state = timesformer_state(trained)
    assert state["pos_embed"].shape == (1, 1 + 16, 16) and state["time_embed"].shape == (1, NUM_FRAMES, 16)
    assert ("blocks.0.temporal_attn.qkv.weight" in state) == (attention == "divided")
    fresh = network(image_size=32, size="tiny")
    report = map_timesformer(fresh, state, prefix="", source="export")
    assert report.unused == [] and report.zeroed == []
    with torch.no_grad():
        fresh.pos_view.zero_()
    frames = torch.rand(2, 1, NUM_FRAMES, 3, 32, 32)
    torch.testing.assert_close(fresh.features(frames), trained.features(frames), rtol=1e-4, atol=1e-5)


def test_depth_targets_are_patch_means_of_standardised_depth():
    depth = torch.zeros(1, 1, NUM_FRAMES, 1, 16, 16)
    depth[..., :8, :8] = 2.0      # patch 0 (top left) of every frame
    depth[..., 8:, 8:] = 4.0      # patch 3 (bottom right)
    target = depth_targets(depth, 8)
    mean, std = INPUT_STATS["depth"]
    assert target.shape == (1, 1, NUM_FRAMES, 4, 1)
    expected = torch.tensor([(2.0 - mean) / std, -mean / std, -mean / std, (4.0 - mean) / std])
    torch.testing.assert_close(target[0, 0, 2, :, 0], expected)


def test_every_pretraining_attention_ships_a_file():
    assert BACKBONES.keys() == SHIPPED_FILES.keys()


@pytest.mark.parametrize("attention", sorted(SHIPPED_FILES))
def test_the_committed_backbones_were_pretrained_on_the_committed_training_subset(attention):
    path = SHIPPED_FILES[attention]
    whole = torch.load(path, map_location="cpu", weights_only=True)
    record = whole["copilot_bench"]
    assert record["format"] == FORMAT and record["data"]["subset"] == "train"
    split = load_split("synth_small")
    assert record["data"]["split_sha256"] == split.sha256
    assert record["data"]["windows"] > 0 and record["final_mse"] < record["loss_curve"][0]
    side = json.loads(path.with_suffix(".json").read_text())
    assert side["final_mse"] == record["final_mse"] and side["recipe"] == record["recipe"]
    # The file layout is the one its recipe names (the divided file predates the attention field).
    assert record["recipe"].get("attention", "divided") == attention
    assert ("model.blocks.0.temporal_attn.qkv.weight" in whole["model_state"]) == (attention == "divided")


@pytest.mark.parametrize("name", TRANSFORMERS)
@pytest.mark.parametrize("modality", ["rgb", "depth"])
def test_protocol_cpu_starts_every_transformer_from_the_backbone_of_its_attention(name, modality):
    """Every tensor of the file is used: an adapter with joint attention started from the divided
    file would leave its across-time attention unused."""
    assert compose_option("protocol", "cpu")["pretrained"] == "shipped"
    init = resolve_init(model_cfg(name, modality=modality), SHIPPED, pretrained_dir="nowhere")
    path = SHIPPED_FILES[TRANSFORMERS[name]]
    assert init == InitFile(path=path.absolute(), sha256=sha256_file(path), shipped=True)
    adapter = build_adapter(name, views="all", modality=modality, map=True, image_size=64, size="cpu")
    record, loaded = load_init(adapter, init, verbose=False)
    assert record["loaded"] == len(loaded) >= 30 and all(n.startswith(("pos_view", "head.", "map_head."))
                                                         for n in record["new"])
    assert loaded.isdisjoint(record["new"]) and loaded <= set(adapter.state_dict())
    assert record["unused"] == []


def test_adapters_without_shipped_weights_start_from_random_weights():
    assert resolve_init(model_cfg("time2col", views="root"), SHIPPED, pretrained_dir="nowhere") is None
    assert resolve_init(model_cfg("prior"), SHIPPED, pretrained_dir="nowhere") is None


def test_a_bad_pretrained_mode_names_the_valid_ones():
    with pytest.raises(BenchmarkError, match=re.escape("protocol 'cpu': pretrained='kinetics' is not one of "
                                                       "False, True, 'shipped'")):
        resolve_init(model_cfg("copilot_3d_st"), OmegaConf.create({"name": "cpu", "pretrained": "kinetics"}),
                     pretrained_dir="nowhere")
    with pytest.raises(BenchmarkError, match=re.escape("pretrained=1 is not one of False, True, 'shipped'")):
        resolve_init(model_cfg("copilot_3d_st"), OmegaConf.create({"name": "cpu", "pretrained": 1}),
                     pretrained_dir="nowhere")


def test_a_missing_shipped_file_says_what_makes_it(monkeypatch, tmp_path):
    monkeypatch.setattr(get_adapter_factory("copilot_3d_st"), "SHIPPED_INIT", tmp_path / "gone.pyth")
    with pytest.raises(BenchmarkError, match=r"starts copilot_3d_st from the weights it ships, .*gone.pyth, which is "
                                             r"missing \(`copilot-bench pretrain` makes it\); "
                                             r"protocol.pretrained=false"):
        resolve_init(model_cfg("copilot_3d_st"), SHIPPED, pretrained_dir="nowhere")


def test_shipped_weights_that_do_not_fit_the_options_say_how_to_opt_out():
    init = resolve_init(model_cfg("copilot_3d_st"), SHIPPED, pretrained_dir="nowhere")
    adapter = build_adapter("copilot_3d_st", views="root", modality="rgb", map=True, image_size=64, size="cpu", dim=48)
    with pytest.raises(BenchmarkError, match=r"does not fit copilot_3d_st: .* shape .*pretrained=shipped starts from "
                                             r"this file.*protocol.pretrained=false trains from random weights"):
        load_init(adapter, init, verbose=False)
