"""Pretrained weights (``model.init``): synthetic checkpoints with the public files' exact tensor names
(TimeSformer ``.pyth``: ``model_state`` with ``model.`` names; torchvision VGG state dicts), random
values and small widths. Nothing is downloaded. The loaded adapters are compared with reference
forwards written here from the public TimeSformer / VGG code."""
from __future__ import annotations

import hashlib
import json
import re
import shutil
from pathlib import Path

import pytest
import torch
import torch.nn.functional as F
from omegaconf import OmegaConf

from baselines.common import SPACE_VIEW, TransformerAdapter, standardize
from baselines.pretrained import STAGE_SOURCES, map_timesformer
from benchmark.cli import main
from benchmark.constants import NUM_FRAMES
from benchmark.contract import validate_output
from benchmark.errors import BenchmarkError
from benchmark.registry import build_adapter, register_adapter
from benchmark.train.pretrained import resolve_init

DIM, HEADS, PATCH, HIDDEN = 16, 2, 8, 32
#: The TimeSformer-B release's LayerNorm epsilon; the adapters keep PyTorch's 1e-5 (docs/adapters.md).
EPS = 1e-6


def timesformer_state(*, dim: int = DIM, depth: int = 3, grid: int = 4, frames: int = 8, patch: int = PATCH,
                      hidden: int = HIDDEN, divided: bool = True, classes: int = 600, fill=None) -> dict:
    """A state dict named and shaped like facebookresearch/TimeSformer's VisionTransformer
    (``vit.py``: cls_token, pos_embed, time_embed, patch_embed.proj, blocks.{i}.{norm1, attn.qkv,
    attn.proj, temporal_norm1, temporal_attn.*, temporal_fc, norm2, mlp.fc1, mlp.fc2}, norm, head)."""
    fill = fill or (lambda *shape: torch.randn(*shape) * 0.3)
    sd = {"cls_token": fill(1, 1, dim), "pos_embed": fill(1, 1 + grid * grid, dim), "time_embed": fill(1, frames, dim),
          "patch_embed.proj.weight": fill(dim, 3, patch, patch), "patch_embed.proj.bias": fill(dim)}
    for i in range(depth):
        b = f"blocks.{i}."
        attns, norms = (["attn", "temporal_attn"], ["norm1", "temporal_norm1"]) if divided else (["attn"], ["norm1"])
        for n in [*norms, "norm2"]:
            sd[b + n + ".weight"], sd[b + n + ".bias"] = 1 + fill(dim), fill(dim)
        for a in attns:
            sd[b + a + ".qkv.weight"], sd[b + a + ".qkv.bias"] = fill(3 * dim, dim), fill(3 * dim)
            sd[b + a + ".proj.weight"], sd[b + a + ".proj.bias"] = fill(dim, dim), fill(dim)
        if divided:
            sd[b + "temporal_fc.weight"], sd[b + "temporal_fc.bias"] = fill(dim, dim), fill(dim)
        sd[b + "mlp.fc1.weight"], sd[b + "mlp.fc1.bias"] = fill(hidden, dim), fill(hidden)
        sd[b + "mlp.fc2.weight"], sd[b + "mlp.fc2.bias"] = fill(dim, hidden), fill(dim)
    sd["norm.weight"], sd["norm.bias"] = 1 + fill(dim), fill(dim)
    sd["head.weight"], sd["head.bias"] = fill(classes, dim), fill(classes)
    return sd


def save_pyth(path: Path, sd: dict) -> Path:
    """The release's ``.pyth`` layout: a PySlowFast checkpoint whose ``model_state`` names carry ``model.``."""
    torch.save({"epoch": 15, "model_state": {f"model.{k}": v for k, v in sd.items()},
                "optimizer_state": {"state": {}, "param_groups": []},
                "cfg": "TIMESFORMER:\n  ATTENTION_TYPE: ..."}, path)
    return path


@pytest.fixture
def pyth(tmp_path):
    torch.manual_seed(0)
    sd = timesformer_state()
    return save_pyth(tmp_path / "ts.pyth", sd), sd


def tiny(name: str, **kw):
    options = {"views": "root", "map": False, "image_size": 32, "size": "tiny", "depth": 2, "dim": DIM,
               "heads": HEADS, "mlp_ratio": HIDDEN / DIM, **kw}
    return build_adapter(name, **options)


# --- reference forwards, written from timesformer/models/vit.py ------------------------------------------

def mha(x: torch.Tensor, sd: dict, prefix: str, heads: int = HEADS) -> torch.Tensor:
    """vit.py ``Attention.forward``: fused qkv, softmax(q k^T * d^-0.5) v, proj."""
    b, n, c = x.shape
    qkv = F.linear(x, sd[f"{prefix}.qkv.weight"], sd[f"{prefix}.qkv.bias"])
    q, k, v = qkv.reshape(b, n, 3, heads, c // heads).permute(2, 0, 3, 1, 4)
    attn = ((q @ k.transpose(-2, -1)) * (c // heads) ** -0.5).softmax(dim=-1)
    return F.linear((attn @ v).transpose(1, 2).reshape(b, n, c), sd[f"{prefix}.proj.weight"], sd[f"{prefix}.proj.bias"])


def ln(x: torch.Tensor, sd: dict, prefix: str) -> torch.Tensor:
    return F.layer_norm(x, x.shape[-1:], sd[f"{prefix}.weight"], sd[f"{prefix}.bias"], eps=EPS)


def mlp(x: torch.Tensor, sd: dict, i: int) -> torch.Tensor:
    h = F.gelu(F.linear(x, sd[f"blocks.{i}.mlp.fc1.weight"], sd[f"blocks.{i}.mlp.fc1.bias"]))
    return F.linear(h, sd[f"blocks.{i}.mlp.fc2.weight"], sd[f"blocks.{i}.mlp.fc2.bias"])


def vit_block(x: torch.Tensor, sd: dict, i: int) -> torch.Tensor:
    """A plain ViT block (vit.py ``Block`` for space_only / joint_space_time)."""
    x = x + mha(ln(x, sd, f"blocks.{i}.norm1"), sd, f"blocks.{i}.attn")
    return x + mlp(ln(x, sd, f"blocks.{i}.norm2"), sd, i)


def divided_block(x: torch.Tensor, sd: dict, i: int) -> torch.Tensor:
    """vit.py ``Block`` for divided_space_time without the cls token: x ``[B, T, N, D]``."""
    b, t, n, d = x.shape
    xt = x.permute(0, 2, 1, 3).reshape(b * n, t, d)
    res = mha(ln(xt, sd, f"blocks.{i}.temporal_norm1"), sd, f"blocks.{i}.temporal_attn")
    res = F.linear(res, sd[f"blocks.{i}.temporal_fc.weight"], sd[f"blocks.{i}.temporal_fc.bias"])
    x = x + res.reshape(b, n, t, d).permute(0, 2, 1, 3)
    xs = x.reshape(b * t, n, d)
    x = x + mha(ln(xs, sd, f"blocks.{i}.norm1"), sd, f"blocks.{i}.attn").reshape(b, t, n, d)
    return x + mlp(ln(x, sd, f"blocks.{i}.norm2"), sd, i)


def kinetics_norm(frames: torch.Tensor) -> torch.Tensor:
    """TimeSformer's input normalisation (config DATA.MEAN 0.45, DATA.STD 0.225 per channel)."""
    return (frames - 0.45) / 0.225


def patch_tokens(frames: torch.Tensor, sd: dict) -> torch.Tensor:
    """``frames [B, 3, H, W]`` in [0, 1] -> ``[B, N, D]`` with the spatial position embedding."""
    x = F.conv2d(kinetics_norm(frames), sd["patch_embed.proj.weight"], sd["patch_embed.proj.bias"], stride=PATCH)
    return x.flatten(2).transpose(1, 2) + sd["pos_embed"][0, 1:]


def capture_norm(adapter) -> list:
    """The backbone's output tokens ``[B, V, T, N, D]`` (after the final norm) on the next forward."""
    seen: list = []
    adapter.norm.register_forward_hook(lambda _m, _i, out: seen.append(out))
    return seen


def close(a: torch.Tensor, b: torch.Tensor) -> None:
    torch.testing.assert_close(a, b, rtol=2e-4, atol=2e-4)  # LayerNorm eps 1e-5 here, 1e-6 in the reference


# --- the weights land where they should -----------------------------------------------------------------

@pytest.mark.parametrize("input_norm", [True, False])
def test_full_stv_on_one_view_and_one_frame_is_the_plain_vit(pyth, input_norm):
    """One view, one frame: both aggregations (space-view, space-time) are the frame's spatial
    attention, and the halved W_O makes their sum the pretrained block exactly. The patch
    embedding is rescaled so the adapter's own input standardisation (or none) feeds it what
    TimeSformer's normalisation did."""
    path, sd = pyth
    adapter = tiny("copilot_4d_stv_full", input_norm=input_norm).eval()
    report = adapter.load_init(path)
    frames = torch.rand(2, 1, NUM_FRAMES, 3, 32, 32)
    with torch.no_grad():
        x = adapter.embed(standardize(frames, "rgb") if input_norm else frames)[:, :, :1]  # frame 0, its embeddings
        for block in adapter.blocks:
            x = block(x)
        ours = adapter.norm(x)[:, 0, 0]
        ref = patch_tokens(frames[:, 0, 0], sd) + sd["time_embed"][0, 0] + adapter.pos_view[0]
        for i in range(2):
            ref = vit_block(ref, sd, i)
        close(ours, ln(ref, sd, "norm"))
    assert report.loaded["blocks.0.attns.0.proj.weight"] == "model.blocks.0.attn.proj.weight / 2"


def test_joint_space_time_on_one_view_is_the_joint_vit(pyth):
    """copilot_3d_st on one view = a plain ViT over all 5 x N tokens, positions = pos_embed +
    time_embed resampled 8 -> 5 frames by nearest neighbour (frames 0, 1, 3, 4, 6)."""
    path, sd = pyth
    adapter = tiny("copilot_3d_st").eval()
    adapter.load_init(path)
    seen = capture_norm(adapter)
    frames = torch.rand(2, 1, NUM_FRAMES, 3, 32, 32)
    with torch.no_grad():
        adapter(frames)
        time = sd["time_embed"][0, [0, 1, 3, 4, 6]]
        ref = (torch.cat([patch_tokens(frames[:, 0, t], sd) + time[t] for t in range(NUM_FRAMES)], dim=1)
               + adapter.pos_view[0])
        for i in range(2):
            ref = vit_block(ref, sd, i)
    close(seen[0][:, 0].flatten(1, 2), ln(ref, sd, "norm"))


def test_divided_on_one_view_is_timesformer_without_cls(pyth):
    """copilot_4d_stv_div on one view = TimeSformer's divided block (temporal attention with
    temporal_fc, then spatial attention); the across-views stage starts as an identity."""
    path, sd = pyth
    adapter = tiny("copilot_4d_stv_div").eval()
    report = adapter.load_init(path)
    assert report.zeroed == [f"blocks.{i}.attns.0.proj.{p}" for i in range(2) for p in ("weight", "bias")]
    seen = capture_norm(adapter)
    frames = torch.rand(2, 1, NUM_FRAMES, 3, 32, 32)
    with torch.no_grad():
        adapter(frames)
        time = sd["time_embed"][0, [0, 1, 3, 4, 6]]
        ref = (torch.stack([patch_tokens(frames[:, 0, t], sd) + time[t] for t in range(NUM_FRAMES)], dim=1)
               + adapter.pos_view[0])
        for i in range(2):
            ref = divided_block(ref, sd, i)
    close(seen[0][:, 0], ln(ref, sd, "norm"))
    # The views stage reads the temporal attention's q/k/v and norm, so it learns from that start.
    torch.testing.assert_close(adapter.blocks[1].attns[0].qkv.weight, sd["blocks.1.temporal_attn.qkv.weight"])
    torch.testing.assert_close(adapter.blocks[1].norms[0].weight, sd["blocks.1.temporal_norm1.weight"])


def test_views_axis_and_new_parts_keep_their_own_initialisation(pyth):
    path, _ = pyth
    torch.manual_seed(1)
    adapter = tiny("copilot_4d_stv_full", views="all", map=True)
    before = {k: v.clone() for k, v in adapter.state_dict().items()}
    report = adapter.load_init(path)
    assert {n.split(".")[0] for n in report.new} == {"pos_view", "head", "map_head"}
    for name in report.new:
        torch.testing.assert_close(adapter.state_dict()[name], before[name])
    assert set(report.loaded) | set(report.new) | set(report.zeroed) == set(before)
    # The first 2 of the file's 3 blocks; the third, the cls token, the classifier and the unused
    # temporal attention are reported, with the file's own names.
    assert "model.cls_token" in report.unused and "model.head.weight" in report.unused
    assert ({n for n in report.unused if n.startswith("model.blocks.2.")}
            == {f"model.{k}" for k in timesformer_state() if k.startswith("blocks.2.")})
    assert "model.blocks.0.temporal_fc.weight" in report.unused
    assert "loaded 30 tensors" in report.summary() and "model.blocks.* x36" in report.summary()
    out = adapter(torch.rand(2, 6, NUM_FRAMES, 3, 32, 32))                     # six views still run
    validate_output(out, adapter_name="copilot_4d_stv_full", batch_size=2, num_views=6, num_frames=NUM_FRAMES,
                    image_size=32, expects_map=True)


def test_depth_first_layer_is_the_sum_over_rgb(pyth):
    path, sd = pyth
    adapter = tiny("copilot_4d_stv_full", modality="depth")
    report = adapter.load_init(path)
    torch.testing.assert_close(adapter.patch_embed.weight, sd["patch_embed.proj.weight"].sum(dim=1, keepdim=True))
    assert report.loaded["patch_embed.weight"] == "model.patch_embed.proj.weight summed over RGB"


def test_position_embeddings_are_resized_to_the_grid(tmp_path):
    torch.manual_seed(0)
    sd = timesformer_state(grid=4, frames=NUM_FRAMES)
    path = save_pyth(tmp_path / "ts.pyth", sd)
    adapter = tiny("copilot_3d_st", image_size=16)                     # 2 x 2 patches of 8 px
    report = adapter.load_init(path)
    grid = sd["pos_embed"][0, 1:].reshape(4, 4, DIM).permute(2, 0, 1)[None]
    expected = F.interpolate(grid, size=(2, 2), mode="bicubic", align_corners=False)[0].permute(1, 2, 0).reshape(4, DIM)
    torch.testing.assert_close(adapter.pos_space.data, expected)
    torch.testing.assert_close(adapter.pos_time.data, sd["time_embed"][0])   # 5 frames: taken as they are
    assert report.loaded["pos_space"] == "model.pos_embed resized 4x4 -> 2x2 (bicubic)"
    assert report.loaded["pos_time"] == "model.time_embed"
    # Upsampling a constant grid keeps it constant (the cls entry is dropped, not mixed in).
    flat = timesformer_state(grid=2)
    flat["pos_embed"] = torch.cat([torch.full((1, 1, DIM), 9.0), torch.ones(1, 4, DIM)], dim=1)
    wide = tiny("copilot_3d_st", image_size=64)                         # 8 x 8 patches
    wide.load_init(save_pyth(tmp_path / "flat.pyth", flat))
    torch.testing.assert_close(wide.pos_space.data, torch.ones(64, DIM))


def test_full_size_mapping_of_the_k600_release_onto_size_paper():
    """The K600 file's names and shapes (12 blocks, width 768, 14 x 14 grid, 8 frames, 600 classes)
    onto copilot_4d_stv_full at size=paper: zero-copy stand-ins and two real tensors."""
    torch.manual_seed(0)
    sd = timesformer_state(dim=768, depth=12, grid=14, frames=8, patch=16, hidden=3072,
                           fill=lambda *shape: torch.zeros(()).expand(*shape))
    sd["blocks.7.attn.qkv.weight"] = torch.randn(2304, 768)
    sd["time_embed"] = torch.randn(1, 8, 768)
    adapter = build_adapter("copilot_4d_stv_full", views="root", map=False, image_size=224, size="paper", init_std=0.0)
    report = map_timesformer(adapter, sd, prefix="model.", source="TimeSformer_divST_8x32_224_K600.pyth")
    torch.testing.assert_close(adapter.blocks[7].attns[0].qkv.weight.data, sd["blocks.7.attn.qkv.weight"])
    torch.testing.assert_close(adapter.pos_time.data, sd["time_embed"][0, [0, 1, 3, 4, 6]])
    assert len(report.loaded) == 4 + 8 * 12 + 2                          # embeddings, 8 blocks, final norm
    assert sum(n.startswith("model.blocks.") for n in report.unused) == 4 * 20 + 8 * 8   # blocks 8-11, temporal
    assert report.notes and "12 heads of 64 dims; this adapter has 8 of 96" in report.notes[0]


def test_stage_table_covers_every_shipped_transformer():
    from baselines.copilot_3d import Copilot3DSpaceTime
    from baselines.copilot_4d import Copilot4DDivided, Copilot4DFull

    for cls in (Copilot3DSpaceTime, Copilot4DFull, Copilot4DDivided):
        assert all(stage in STAGE_SOURCES for stage in cls.STAGES)


# --- Time2Col from a torchvision VGG --------------------------------------------------------------------

#: torchvision's VGG configurations ("B" = VGG-13, "D" = VGG-16) with 4-16 channels instead of 64-512.
VGG13 = [4, 4, "M", 8, 8, "M", 16, 16, "M", 16, 16, "M", 16, 16, "M"]
VGG16 = [4, 4, "M", 8, 8, "M", 16, 16, 16, "M", 16, 16, 16, "M", 16, 16, 16, "M"]


def vgg_state(layout: list, *, batch_norm: bool = True) -> dict:
    """Named like torchvision.models.vgg ``make_layers``: ``features.{i}`` over conv[, bn], relu and
    max-pool entries, then ``classifier.{0,3,6}``."""
    sd, index, channels = {}, 0, 3
    for v in layout:
        if v == "M":
            index += 1
            continue
        sd[f"features.{index}.weight"], sd[f"features.{index}.bias"] = (torch.randn(v, channels, 3, 3) * 0.3,
                                                                        torch.randn(v) * 0.1)
        if batch_norm:
            bn = f"features.{index + 1}"
            sd[f"{bn}.weight"], sd[f"{bn}.bias"] = 1 + torch.randn(v) * 0.1, torch.randn(v) * 0.1
            sd[f"{bn}.running_mean"], sd[f"{bn}.running_var"] = torch.randn(v) * 0.1, torch.rand(v) + 0.5
            sd[f"{bn}.num_batches_tracked"] = torch.tensor(0)
        index, channels = index + (3 if batch_norm else 2), v
    for i, (out, inp) in zip((0, 3, 6), ((32, channels * 49), (32, 32), (1000, 32))):
        sd[f"classifier.{i}.weight"], sd[f"classifier.{i}.bias"] = torch.randn(out, inp), torch.randn(out)
    return sd


def small_time2col(**kw):
    options = {"views": "root", "map": False, "image_size": 32, "size": "tiny", "width": 4, "stages": 5,
               "convs_per_stage": 2, "max_channels": 16, **kw}
    return build_adapter("time2col", **options)


def vgg_features(x: torch.Tensor, sd: dict, layout: list, *, after_first_conv: bool = False) -> torch.Tensor:
    """torchvision VGG-bn ``features`` in eval mode (from the first conv's output when ``after_first_conv``)."""
    index = 0
    for v in layout:
        if v == "M":
            x, index = F.max_pool2d(x, 2), index + 1
            continue
        if not (after_first_conv and index == 0):
            x = F.conv2d(x, sd[f"features.{index}.weight"], sd[f"features.{index}.bias"], padding=1)
        bn = f"features.{index + 1}"
        x = F.relu(F.batch_norm(x, sd[f"{bn}.running_mean"], sd[f"{bn}.running_var"], sd[f"{bn}.weight"],
                                sd[f"{bn}.bias"], training=False))
        index += 3
    return x


def test_time2col_conv_stack_is_the_vgg13_bn_features(tmp_path):
    torch.manual_seed(0)
    sd = vgg_state(VGG13)
    torch.save(sd, tmp_path / "vgg13_bn.pth")
    adapter = small_time2col().eval()
    report = adapter.load_init(tmp_path / "vgg13_bn.pth")
    x = torch.rand(3, 3, 32, 32)
    mean, std = (torch.tensor(v)[:, None, None] for v in ((0.485, 0.456, 0.406), (0.229, 0.224, 0.225)))
    with torch.no_grad():
        # The first conv on this adapter's standardised input = the file's on ImageNet-normalised input,
        # except on the one-pixel border, where zero padding stands for another pixel value.
        first = F.conv2d((x - mean) / std, sd["features.0.weight"], sd["features.0.bias"], padding=1)
        ours = adapter.cnn[0](standardize(x, "rgb"))
        torch.testing.assert_close(ours[..., 1:-1, 1:-1], first[..., 1:-1, 1:-1], rtol=1e-4, atol=1e-5)
        assert not torch.allclose(ours[..., 0, :], first[..., 0, :], atol=1e-3)
        torch.testing.assert_close(adapter.cnn[1:](first), vgg_features(first, sd, VGG13, after_first_conv=True),
                                   rtol=1e-4, atol=1e-5)
    assert len(report.loaded) == 10 * 6 and not report.notes                   # 10 convs: conv + 4 bn tensors each
    assert {n.split(".")[0] for n in report.new} == {"cnn", "frame_mlp", "head"}  # num_batches_tracked, MLP, head
    assert all(n.endswith("num_batches_tracked") for n in report.new if n.startswith("cnn."))
    assert {n.split(".")[0] for n in report.unused} == {"features", "classifier"}


def test_time2col_prefix_of_the_stages_plain_vgg_and_depth(tmp_path):
    torch.manual_seed(0)
    sd = vgg_state(VGG13, batch_norm=False)
    torch.save(sd, tmp_path / "vgg13.pth")
    adapter = small_time2col(stages=3, modality="depth", image_size=16)       # the first 3 of VGG-13's 5 stages
    report = adapter.load_init(tmp_path / "vgg13.pth")
    torch.testing.assert_close(adapter.cnn[0].weight.data, sd["features.0.weight"].sum(dim=1, keepdim=True))
    torch.testing.assert_close(adapter.cnn[3].weight.data, sd["features.2.weight"])   # second conv: features.2
    assert len(report.loaded) == 6 * 2 and "features.15.weight" in report.unused
    assert report.notes == ["the file has no batch norm: the adapter's BatchNorm layers stay new"]


def test_time2col_refuses_vgg16_and_other_layouts(tmp_path):
    torch.manual_seed(0)
    torch.save(vgg_state(VGG16), tmp_path / "vgg16_bn.pth")
    with pytest.raises(BenchmarkError, match=r"vgg16_bn.pth does not fit time2col: its stage 3 has 3 convs "
                                             r"\(features.14, features.17, features.20\) where the adapter has 2 "
                                             r".*vgg13_bn-abd245e5.pth"):
        small_time2col().load_init(tmp_path / "vgg16_bn.pth")
    with pytest.raises(BenchmarkError, match=r"it has 5 conv stages, the adapter needs 6"):
        small_time2col(stages=6, image_size=64).load_init(tmp_path / "vgg16_bn.pth")
    broken = vgg_state(VGG13)
    for key in [k for k in broken if k.startswith("features.3.") or k.startswith("features.4.")]:
        del broken[key]                                                     # a conv and its bn missing
    torch.save(broken, tmp_path / "broken.pth")
    with pytest.raises(BenchmarkError, match=r"its convs features.0 and features.7 are not laid out like torchvision"):
        small_time2col().load_init(tmp_path / "broken.pth")
    torch.save(vgg_state(VGG13), tmp_path / "vgg13_bn.pth")
    with pytest.raises(BenchmarkError, match=r"features.0.weight has shape \[4, 3, 3, 3\] where cnn.0.weight needs "
                                             r"\[16, 3, 3, 3\]"):
        small_time2col(width=16, max_channels=64).load_init(tmp_path / "vgg13_bn.pth")


# --- refusals ---------------------------------------------------------------------------------------------

class Opaque:
    """An object torch.load(weights_only=True) will not unpickle."""


def test_unreadable_files_are_refused(tmp_path, pyth):
    adapter = tiny("copilot_3d_st")
    (tmp_path / "junk.pyth").write_bytes(b"not a checkpoint")
    with pytest.raises(BenchmarkError, match=r"cannot read init file .*junk.pyth: not a PyTorch checkpoint"):
        adapter.load_init(tmp_path / "junk.pyth")
    torch.save({"model_state": {"model.x": torch.zeros(1)}, "cfg": Opaque()}, tmp_path / "opaque.pyth")
    with pytest.raises(BenchmarkError, match=r"opaque.pyth holds objects other than tensors \(.*Opaque\)"
                                             r".*re-save only its weights"):
        adapter.load_init(tmp_path / "opaque.pyth")
    (tmp_path / "empty.pyth").write_bytes(b"")
    with pytest.raises(BenchmarkError, match=r"cannot read init file .*empty.pyth: EOFError"):
        adapter.load_init(tmp_path / "empty.pyth")
    torch.save([1, 2, 3], tmp_path / "list.pyth")
    with pytest.raises(BenchmarkError, match=r"list.pyth is not a state dict .* got list"):
        adapter.load_init(tmp_path / "list.pyth")
    torch.save(vgg_state(VGG13), tmp_path / "vgg.pth")
    with pytest.raises(BenchmarkError, match=r"vgg.pth does not fit copilot_3d_st: it is not a TimeSformer checkpoint "
                                             r"\(no model.patch_embed.proj.weight; "
                                             r"its first tensors: features.0.weight"):
        adapter.load_init(tmp_path / "vgg.pth")
    with pytest.raises(BenchmarkError, match=r"ts.pyth does not fit time2col: it is not a torchvision VGG state dict "
                                             r"\(no model.features.0.weight"):
        small_time2col().load_init(pyth[0])
    # A "state_dict" wrapper with DDP's "module." names is unwrapped like the release's "model_state".
    wrapped = {"state_dict": {f"module.{k}": v for k, v in timesformer_state().items()}}
    torch.save(wrapped, tmp_path / "ddp.pth")
    assert tiny("copilot_3d_st").load_init(tmp_path / "ddp.pth").unused[0] == "module.cls_token"


@pytest.mark.parametrize(("options", "message"), [
    ({"dim": 32, "heads": 2},
     r"model.patch_embed.proj.weight has shape \[16, 3, 8, 8\] where patch_embed.weight needs \[32, 3, 8, 8\]"),
    ({"mlp_ratio": 4.0},
     r"model.blocks.0.mlp.fc1.weight has shape \[32, 16\] where blocks.0.mlp.0.weight needs \[64, 16\]"),
    ({"depth": 4}, r"it has 3 blocks, the adapter needs 4"),
    ({"patch": 16},
     r"model.patch_embed.proj.weight has shape \[16, 3, 8, 8\] where patch_embed.weight needs \[16, 3, 16, 16\]"),
])
def test_shapes_that_do_not_fit_are_refused_and_change_nothing(pyth, options, message):
    adapter = tiny("copilot_4d_stv_div", **options)
    before = {k: v.clone() for k, v in adapter.state_dict().items()}
    with pytest.raises(BenchmarkError, match=rf"ts.pyth does not fit copilot_4d_stv_div: {message}\. Expected a "
                                             r"TimeSformer checkpoint .*TimeSformer_divST_8x32_224_K600.pyth"):
        adapter.load_init(pyth[0])
    for name, value in adapter.state_dict().items():
        assert torch.equal(value, before[name]), name


def test_malformed_tensors_are_refused(tmp_path):
    cases = {
        "pos_embed": (torch.zeros(1, 16, DIM),
                      r"model.pos_embed has shape \[1, 16, 16\], expected \[1, 1 \+ g\*g, dim\]"),
        "time_embed": (torch.zeros(8, DIM), r"model.time_embed has shape \[8, 16\], expected \[1, frames, dim\]"),
        "patch_embed.proj.weight": (torch.zeros(DIM, 1, 8, 8),
                                    r"model.patch_embed.proj.weight has shape \[16, 1, 8, 8\], "
                                    r"expected \[out, 3, kh, kw\]"),
    }
    for key, (value, message) in cases.items():
        sd = timesformer_state()
        sd[key] = value
        with pytest.raises(BenchmarkError, match=message):
            tiny("copilot_3d_st").load_init(save_pyth(tmp_path / f"{key}.pyth", sd))


def test_joint_space_time_files_fit_only_the_variants_without_temporal_attention(tmp_path):
    path = save_pyth(tmp_path / "joint.pyth", timesformer_state(divided=False))
    assert tiny("copilot_4d_stv_full").load_init(path).loaded
    with pytest.raises(BenchmarkError, match=r"it has no tensor 'model.blocks.0.temporal_norm1.weight' "
                                             r"\(needed for blocks.0.norms.0.weight\)"):
        tiny("copilot_4d_stv_div").load_init(path)


def test_an_unmapped_attention_stage_is_refused(pyth):
    class SpaceViewOnly(TransformerAdapter):
        NAME = "space_view_only"
        STAGES = ((SPACE_VIEW,),)

    adapter = SpaceViewOnly(views=("pelvis",), modality="rgb", map=False, image_size=32, size="tiny", dim=DIM,
                            heads=HEADS, mlp_ratio=2.0)
    with pytest.raises(BenchmarkError, match=r"no pretrained attention is mapped to attention stage 0 "
                                             r"\('\(b t\) h \(v n\) d',\); mapped stages:"):
        adapter.load_init(pyth[0])


# --- the harness: model.init, protocol=paper -------------------------------------------------------------

PAPER = OmegaConf.create({"name": "paper", "pretrained": True})
CPU = OmegaConf.create({"name": "cpu"})


def model_cfg(name: str, **kw) -> dict:
    return {"name": name, "views": "root", "modality": "rgb", "map": True, "size": "tiny", "options": {}, **kw}


class Plain(torch.nn.Module):
    """A third-party adapter with no pretrained-weight loader."""


register_adapter("plain_without_loader")(Plain)


def test_resolve_init_records_the_file_and_refuses_what_cannot_load(tmp_path, pyth):
    path, _ = pyth
    init = resolve_init(model_cfg("copilot_3d_st", init=str(path)), CPU, pretrained_dir=tmp_path / "none")
    assert init.path == path.absolute() and init.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert init.key == f"init{init.sha256[:8]}"
    assert resolve_init(model_cfg("copilot_3d_st"), CPU, pretrained_dir=tmp_path) is None
    with pytest.raises(BenchmarkError, match=r"adapter 'prior' is not trained .* takes no pretrained weights; "
                                             r"got model.init='.*ts.pyth'. Set model.init=null"):
        resolve_init(model_cfg("prior", init=str(path)), CPU, pretrained_dir=tmp_path)
    with pytest.raises(BenchmarkError, match=r"adapter 'plain_without_loader' cannot start from pretrained weights "
                                             r"\(it has no load_init method"):
        resolve_init(model_cfg("plain_without_loader", init=str(path)), CPU, pretrained_dir=tmp_path)
    with pytest.raises(BenchmarkError, match=r"model.init='.*missing.pyth': no such file"):
        resolve_init(model_cfg("copilot_3d_st", init=str(tmp_path / "missing.pyth")), CPU, pretrained_dir=tmp_path)


def test_paper_protocol_finds_the_standard_file_or_says_where_to_put_it(tmp_path, pyth):
    weights = tmp_path / "weights"
    message = (r"protocol 'paper' fine-tunes copilot_4d_stv_full from pretrained weights: get "
               r"TimeSformer_divST_8x32_224_K600.pyth \(TimeSformer trained on Kinetics-600.*dropbox.*\) and put it at "
               + re.escape(str(weights.absolute() / "TimeSformer_divST_8x32_224_K600.pyth"))
               + r" \(paths.pretrained\), or pass model.init=PATH; protocol=paper_scratch trains from random weights")
    with pytest.raises(BenchmarkError, match=message):
        resolve_init(model_cfg("copilot_4d_stv_full"), PAPER, pretrained_dir=weights)
    with pytest.raises(BenchmarkError, match=r"get vgg13_bn-abd245e5.pth \(torchvision VGG-13"):
        resolve_init(model_cfg("time2col"), PAPER, pretrained_dir=weights)
    with pytest.raises(BenchmarkError, match=r"protocol 'paper' fine-tunes from pretrained weights, but adapter "
                                             r"'plain_without_loader' has no loader .*protocol=paper_scratch"):
        resolve_init(model_cfg("plain_without_loader"), PAPER, pretrained_dir=weights)
    assert resolve_init(model_cfg("prior"), PAPER, pretrained_dir=weights) is None       # nothing to load
    weights.mkdir()
    shutil.copy(pyth[0], weights / "TimeSformer_divST_8x32_224_K600.pyth")
    init = resolve_init(model_cfg("copilot_4d_stv_full"), PAPER, pretrained_dir=weights)
    assert init.path == weights.absolute() / "TimeSformer_divST_8x32_224_K600.pyth"
    explicit = resolve_init(model_cfg("copilot_4d_stv_full", init=str(pyth[0])), PAPER, pretrained_dir=weights)
    assert explicit.path == pyth[0].absolute()                                       # model.init wins


def test_validate_stops_a_paper_run_without_weights_before_any_data(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["validate", "model=copilot_3d_st", "protocol=paper", "data=synth_tiny", f"paths.pretrained={tmp_path}",
              "+model.options.dim=16", "+model.options.depth=1", "+model.options.heads=2"])
    assert exc.value.code == 2
    assert "put it at " + str(tmp_path.absolute() / "TimeSformer_divST_8x32_224_K600.pyth") in capsys.readouterr().err


def test_a_run_from_pretrained_weights_logs_and_records_them(tmp_path, capsys, tiny_data_root):
    """protocol=smoke (size tiny: patch 8, width 16, 1 block) from a file of that size: the log
    says how many tensors were loaded; the folder name, train.json and result.json name the file."""
    torch.manual_seed(0)
    path = save_pyth(tmp_path / "tiny.pyth", timesformer_state(depth=2, grid=4))
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    runs = tmp_path / "runs"
    main(["run", "model=copilot_4d_stv_full", "model.views=root", f"model.init={path}", "data=synth_tiny",
          "protocol=smoke", f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=20"])
    out = capsys.readouterr().out
    assert f"init copilot_4d_stv_full from {path}: loaded 18 tensors" in out
    (result,) = runs.rglob("result.json")
    train_dir = result.parent.parent
    assert train_dir.name == f"copilot_4d_stv_full-root-rgb-map-tiny-init{sha[:8]}-seed0"
    record = json.loads((train_dir / "train.json").read_text())["init"]
    assert record["path"] == str(path) and record["sha256"] == sha and record["loaded"] == 18
    assert "model.blocks.1.attn.qkv.weight" in record["unused"]
    assert json.loads(result.read_text())["training"]["init"]["sha256"] == sha


def test_a_tier_starts_from_the_backbone_it_ships(tmp_path):
    """Issue 25: a tier's transformers start from a backbone pretrained on that tier's training scenes
    where it ships one (synth_scenes' joint backbone), else from the one synth_small's training made."""
    from baselines.common import SHIPPED_FILES
    from benchmark.train.pretrained import tier_variant

    joint = SHIPPED_FILES["joint"]
    own = tier_variant(joint, "synth_scenes")
    assert own.name == "timesformer_jointst_simdepth_synth_scenes_cpu.pyth" and own.is_file()
    assert tier_variant(joint, "synth_small") == joint and tier_variant(joint, "synth_tiny") == joint
    assert tier_variant(joint, None) == joint
    shipped = OmegaConf.create({"name": "cpu", "pretrained": "shipped"})
    init = resolve_init(model_cfg("copilot_4d_stv_full", size="cpu"), shipped, pretrained_dir=tmp_path,
                        tier="synth_scenes")
    assert init is not None and init.path.name == own.name and init.shipped
