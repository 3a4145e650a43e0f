"""Attention rollout (against dense products and identity attention) and the figure panels, on
tiny untrained models over the data package's fake dataset."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from einops import rearrange
from omegaconf import OmegaConf
from PIL import Image

from baselines.common import ACROSS_VIEWS, SPACE_TIME, SPACE_VIEW, TOKENS, WITHIN_FRAME, Attention
from benchmark.contract import AdapterOutput, AttentionStage, attention_stages
from benchmark.errors import BenchmarkError
from benchmark.eval.figures import choose_samples, figures_command, make_figures, resolve_run_folder
from benchmark.eval.rollout import rollout, rollout_maps
from benchmark.registry import build_adapter

IMAGE = 32


# ----------------------------------------------------------------------------- rollout

@pytest.mark.parametrize("patterns", [(SPACE_VIEW, SPACE_TIME), (ACROSS_VIEWS,), (WITHIN_FRAME,)])
def test_recomputed_weights_reproduce_the_fused_attention(patterns):
    torch.manual_seed(0)
    module = Attention(dim=8, heads=2, patterns=patterns, impl="sdpa").eval()
    x = torch.randn(2, 3, 5, 4, 8)
    _, _, v = rearrange(module.qkv(x), "b v t n (three h d) -> three b v t n h d", three=3, h=2)
    out = 0
    for p in patterns:
        mixed = module.attention_weights(x, p) @ rearrange(v, f"{TOKENS} -> {p}")
        out = out + rearrange(mixed, f"{p} -> {TOKENS}", b=2, v=3, t=5, n=4)
    expected = module(x)
    torch.testing.assert_close(module.proj(rearrange(out, "b v t n h d -> b v t n (h d)")), expected,
                               atol=1e-5, rtol=1e-5)


def _dense(stage: AttentionStage) -> torch.Tensor:
    """The stage's full mixing matrix over the tokens of batch item 0 (test reference only)."""
    b, v, t, n = stage.tokens
    tokens = v * t * n
    total = torch.eye(b * tokens)
    for weights, ids in zip(stage.weights, stage.index):
        a = torch.zeros(b * tokens, b * tokens)
        for g in range(ids.shape[0]):
            a[ids[g][:, None], ids[g][None, :]] = weights[g]
        total = total + a
    return (total / (len(stage.weights) + 1))[:tokens, :tokens]


@pytest.mark.parametrize("name", ["copilot_4d_stv_full", "copilot_4d_stv_div", "copilot_3d_st"])
def test_rollout_equals_the_dense_matrix_product(name):
    torch.manual_seed(0)
    adapter = build_adapter(name, views="all", map=False, image_size=16, size="tiny", depth=2).eval()
    frames = torch.rand(1, 6, 5, 3, 16, 16)
    stages = attention_stages(adapter, frames)
    assert len(stages) == 2 * (3 if name == "copilot_4d_stv_div" else 1)
    product = torch.eye(_dense(stages[0]).shape[0])
    for stage in stages:
        product = _dense(stage) @ product
    uniform = torch.full((product.shape[0],), 1.0 / product.shape[0])
    got = rollout(stages).flatten()
    torch.testing.assert_close(got, uniform @ product, atol=1e-6, rtol=1e-5)
    assert got.sum().item() == pytest.approx(1.0, abs=1e-5)


def _within_frame(tokens: tuple[int, int, int, int]) -> torch.Tensor:
    """Index of one sequence per frame (the patches of one view at one time), as ``AttentionStage.index``."""
    b, v, t, n = tokens
    return torch.arange(b * v * t * n).reshape(b * v * t, n)


def test_identity_attention_gives_one_hot_maps():
    shape = (1, 2, 5, 4)
    eye = torch.eye(4).expand(2 * 5, 4, 4)
    stages = [AttentionStage(tokens=shape, weights=(eye,), index=(_within_frame(shape),)) for _ in range(3)]
    query = torch.zeros(shape)
    query[0, 1, 3, 2] = 1.0
    torch.testing.assert_close(rollout(stages, query), query)


def test_rollout_maps_are_distributions_at_image_size():
    adapter = build_adapter("copilot_3d_st", views="root", map=False, image_size=IMAGE, size="tiny").eval()
    maps = rollout_maps(adapter, torch.rand(2, 1, 5, 3, IMAGE, IMAGE))
    assert maps.shape == (2, 1, 5, IMAGE, IMAGE) and (maps >= 0).all()
    torch.testing.assert_close(maps.flatten(-2).sum(-1), torch.ones(2, 1, 5))


class _PlugIn(torch.nn.Module):
    """A plug-in adapter that uses nothing of ``baselines``: one softmax attention over all 20 patch tokens
    (5 frames x 2 x 2 patches of 2 x 2 pixels) of a sample, offered through the contract's rollout hook."""

    NAME = "plugin"
    views, modality, predicts_map = ("pelvis",), "rgb", False

    def __init__(self, *, patches: int = 4) -> None:
        super().__init__()
        self.patches = patches
        self.query = torch.nn.Linear(12, 4)

    def _tokens(self, frames: torch.Tensor) -> torch.Tensor:
        """``[B, 1, 5, 3, 4, 4]`` -> ``[B, 20, 12]``: each frame's 2 x 2 patches, row-major."""
        x = rearrange(frames, "b v t c (gh ph) (gw pw) -> b (v t gh gw) (c ph pw)", ph=2, pw=2)
        return x[:, : 5 * self.patches]

    def _weights(self, frames: torch.Tensor) -> torch.Tensor:
        q = self.query(self._tokens(frames))
        return (q @ q.transpose(-2, -1)).softmax(dim=-1)

    def forward(self, frames: torch.Tensor) -> AdapterOutput:
        pooled = (self._weights(frames) @ self._tokens(frames)).mean(dim=(1, 2))
        return AdapterOutput(col_logit=pooled, joint_logits=pooled[:, None].expand(-1, 10))

    def attention_stages(self, frames: torch.Tensor) -> list[AttentionStage]:
        b, length = frames.shape[0], 5 * self.patches
        return [AttentionStage(tokens=(b, 1, 5, self.patches), weights=(self._weights(frames),),
                               index=(torch.arange(b * length).reshape(b, length),))]


def test_a_plug_in_with_the_hook_rolls_out():
    torch.manual_seed(0)
    adapter, frames = _PlugIn().eval(), torch.rand(2, 1, 5, 3, 4, 4)
    maps = rollout_maps(adapter, frames)
    assert maps.shape == (2, 1, 5, 4, 4)
    torch.testing.assert_close(maps.flatten(-2).sum(-1), torch.ones(2, 1, 5))
    weights = adapter._weights(frames)  # one stage: (A + I) / 2 applied to the uniform query
    relevance = (torch.full((2, 20), 1 / 20)[:, None] @ ((weights + torch.eye(20)) / 2))[:, 0]
    torch.testing.assert_close(rollout(attention_stages(adapter, frames)).flatten(1), relevance)


def test_rollout_errors():
    with pytest.raises(BenchmarkError, match="3 patches per frame do not form a square grid"):
        rollout_maps(_PlugIn(patches=3), torch.rand(1, 1, 5, 3, 4, 4))
    cnn = build_adapter("time2col", views="root", map=False, image_size=IMAGE, size="tiny")
    with pytest.raises(BenchmarkError, match=r"^adapter 'time2col' has no attention_stages\(frames\) method, "
                                             r"which attention rollout needs \(docs/adapters.md\)$"):
        rollout_maps(cnn, torch.rand(1, 1, 5, 3, IMAGE, IMAGE))
    with pytest.raises(BenchmarkError, match="at least one attention stage"):
        rollout([])
    stage = AttentionStage(tokens=(1, 2, 5, 4), weights=(torch.eye(4).expand(10, 4, 4),),
                           index=(_within_frame((1, 2, 5, 4)),))
    with pytest.raises(BenchmarkError, match=r"query has shape \[1, 2, 5, 3\], expected tokens \[1, 2, 5, 4\]"):
        rollout([stage], torch.zeros(1, 2, 5, 3))


# ----------------------------------------------------------------------------- figures

def _fake_sim():
    path = Path(__file__).parents[1] / "data" / "fake_sim.py"
    spec = importlib.util.spec_from_file_location("figures_fake_sim", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve annotations through it
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def fake(tmp_path_factory):
    from benchmark.data.format import open_dataset
    from benchmark.data.generate import generate_dataset
    from benchmark.data.splits import read_split, write_split

    sim = _fake_sim()
    out = tmp_path_factory.mktemp("ds") / "fake_tiny"
    generate_dataset(sim.FakeConfig(image_size=(IMAGE, IMAGE)), out, progress=False, simulate=sim.fake_simulate)
    dataset = open_dataset(out)
    return dataset, read_split(write_split(dataset, folder=tmp_path_factory.mktemp("splits")))


def _run_folder(root: Path, fake, *, name: str = "copilot_4d_stv_full", views: str = "all", map: bool = True,
                subset: str = "train") -> Path:
    """A training folder + evaluation folder as the runner writes them, from an untrained tiny model."""
    from benchmark.data.loader import WindowDataset
    from benchmark.eval.checkpoint import save_model
    from benchmark.eval.evaluate import predict
    from benchmark.results.scoring import write_predictions

    dataset, split = fake
    torch.manual_seed(0)
    adapter = build_adapter(name, views=views, map=map, image_size=IMAGE, size="tiny").eval()
    train = root / f"{name}-{views}-{'map' if map else 'nomap'}"
    save_model(train / "model.pt", adapter=adapter, image_size=IMAGE, meta={},
               model_cfg={"name": name, "views": views, "modality": "rgb", "map": map, "size": "tiny", "options": {}})
    folder = train / "unseen_scenes"
    folder.mkdir(parents=True)
    data = WindowDataset(dataset, split, subset, views=list(adapter.views))
    loader = torch.utils.data.DataLoader(data, batch_size=8)
    predictions, _ = predict(adapter, loader, maps_path=folder / "maps.npy" if map else None)
    write_predictions(folder, predictions)
    OmegaConf.save({"data": {"name": dataset.name}, "split": {"name": "unseen_scenes", "subset": subset},
                    "protocol": {"heatmap_sigma": 2.0}}, folder / "config.yaml")
    return folder


def test_map_run_gives_gt_and_prediction_rows(fake, tmp_path):
    folder = _run_folder(tmp_path, fake)
    paths = make_figures(folder, tmp_path / "fig", dataset=fake[0], split=fake[1], samples=2)
    assert len(paths) == 2 and all(p.suffix == ".png" and p.stat().st_size < 300_000 for p in paths)
    width, height = Image.open(paths[0]).size
    assert width > 4 * height  # frames x views as columns, two rows


def test_nomap_run_gets_attention_rollout_and_comparison_adds_a_row(fake, tmp_path):
    pred = _run_folder(tmp_path, fake, views="root")
    attention = _run_folder(tmp_path, fake, views="root", map=False)
    (alone,) = make_figures(attention, tmp_path / "a", dataset=fake[0], split=fake[1], samples=1)
    (both,) = make_figures(pred, tmp_path / "b", dataset=fake[0], split=fake[1], samples=1, attention_run=attention)
    assert alone.name == both.name  # the same window is chosen for both runs
    assert Image.open(both).size[1] > Image.open(alone).size[1]  # three rows instead of two


def test_figure_errors(fake, tmp_path):
    dataset, split = fake
    six = _run_folder(tmp_path, fake)
    root = _run_folder(tmp_path, fake, views="root", map=False)
    cnn = _run_folder(tmp_path, fake, name="time2col", views="root", map=False)
    with pytest.raises(BenchmarkError, match="reads pelvis \\(rgb\\) but run .* reads pelvis, head"):
        make_figures(six, tmp_path / "x", dataset=dataset, split=split, attention_run=root)
    pd.read_parquet(root / "predictions.parquet").iloc[:0].to_parquet(root / "predictions.parquet")
    with pytest.raises(BenchmarkError, match="window .* of subset train is missing from .*predictions.parquet"):
        make_figures(root, tmp_path / "x", dataset=dataset, split=split, samples=20)
    with pytest.raises(BenchmarkError, match="no predicted maps \\(map=false\\) and its adapter 'time2col' has no "
                                             "attention_stages method for attention rollout"):
        make_figures(cnn, tmp_path / "x", dataset=dataset, split=split)
    with pytest.raises(BenchmarkError, match="^attention run .*: its adapter 'time2col' has no "
                                             "attention_stages method"):
        make_figures(root, tmp_path / "x", dataset=dataset, split=split, attention_run=cnn)
    with pytest.raises(BenchmarkError, match="samples must be a whole number >= 1, got 0"):
        make_figures(six, tmp_path / "x", dataset=dataset, split=split, samples=0)
    with pytest.raises(BenchmarkError, match="not an evaluated run folder: missing config.yaml, predictions.parquet"):
        make_figures(tmp_path, tmp_path / "x", dataset=dataset, split=split)
    (six / "maps.npy").unlink()
    with pytest.raises(BenchmarkError, match="predicts maps but has no maps.npy"):
        make_figures(six, tmp_path / "x", dataset=dataset, split=split)
    np.save(six / "maps.npy", np.zeros((1, 6, 5, IMAGE, IMAGE), np.float16))
    with pytest.raises(BenchmarkError, match="maps.npy has 1 rows but predictions.parquet has"):
        make_figures(six, tmp_path / "x", dataset=dataset, split=split)


def test_sample_choice_is_spread_and_needs_visible_collisions():
    labels = pd.DataFrame({"sample_id": [f"s{i}" for i in range(6)], "col": [1, 1, 0, 1, 1, 1],
                           "map_count": [3, 0, 5, 2, 4, 1]})
    assert choose_samples(labels, 2) == [0, 5] and choose_samples(labels, 10) == [0, 3, 4, 5]
    with pytest.raises(BenchmarkError, match="no positive window with a visible collision"):
        choose_samples(labels.assign(col=0), 2)


def test_run_folder_resolution_and_command_errors(fake, tmp_path):
    folder = _run_folder(tmp_path, fake, views="root")
    assert resolve_run_folder(folder, "unseen_scenes") == folder
    assert resolve_run_folder(folder.parent, "unseen_scenes") == folder
    with pytest.raises(BenchmarkError, match="no evaluated run at .*: expected predictions.parquet"):
        resolve_run_folder(folder.parent, "unseen_motions")
    with pytest.raises(BenchmarkError, match="figures needs checkpoint="):
        figures_command(OmegaConf.create({"checkpoint": None, "split": {"name": "unseen_scenes"}}))


def test_figures_command_draws_from_the_run_config(fake, tmp_path, capsys):
    """The CLI learns the dataset from the run's config.yaml and draws the run's panels."""
    import shutil

    from benchmark.data.splits import split_file_name

    dataset, split = fake
    own_split = Path(dataset.path) / split_file_name(dataset.name)  # where split_for_dataset looks
    if not own_split.exists():
        shutil.copy(split.path, own_split)
    folder = _run_folder(tmp_path, fake, views="root")
    figures_command(OmegaConf.create({"checkpoint": str(folder.parent), "other": None, "out": str(tmp_path / "fig"),
                                      "samples": 1, "split": {"name": "unseen_scenes"},
                                      "paths": {"data": str(Path(dataset.path).parent)}}))
    (printed,) = capsys.readouterr().out.split()
    assert Path(printed).parent == tmp_path / "fig" and Path(printed).is_file()
    with pytest.raises(BenchmarkError, match="samples must be a whole number >= 1, got 0"):
        figures_command(OmegaConf.create({"checkpoint": str(folder), "samples": 0, "split": {"name": "unseen_scenes"},
                                          "paths": {"data": str(Path(dataset.path).parent)}}))
