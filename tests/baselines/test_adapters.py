"""Every shipped adapter x views x modality x map builds, runs and meets the output contract."""
import itertools

import pytest
import torch

from benchmark.constants import NUM_FRAMES, VIEWS
from benchmark.contract import validate_output
from benchmark.errors import BenchmarkError
from benchmark.registry import build_adapter

ADAPTERS = ["copilot_4d_stv_full", "copilot_4d_stv_div", "copilot_3d_st", "time2col", "prior"]
S = 32


def frames_for(model, batch=2):
    channels = 3 if model.modality == "rgb" else 1
    return torch.rand(batch, len(model.views), NUM_FRAMES, channels, S, S)


@pytest.mark.parametrize(("name", "views", "modality", "map"),
                         list(itertools.product(ADAPTERS, ["root", "all"], ["rgb", "depth"], [True, False])))
def test_shapes(name, views, modality, map):
    torch.manual_seed(0)
    model = build_adapter(name, views=views, modality=modality, map=map, image_size=S, size="tiny")
    assert model.views == (("pelvis",) if views == "root" else VIEWS)
    assert model.modality == modality and model.predicts_map is map
    out = model(frames_for(model))
    validate_output(out, adapter_name=name, batch_size=2, num_views=len(model.views), num_frames=NUM_FRAMES,
                    image_size=S, expects_map=map)
    if name != "prior":
        assert (model.map_head is not None) is map  # map=False: no localization branch at all


@pytest.mark.parametrize("name", ["copilot_4d_stv_full", "time2col"])
def test_map_stride_upsamples_to_full_resolution(name):
    model = build_adapter(name, views="root", image_size=S, size="tiny", map_stride=2)
    assert model(frames_for(model)).map_logits.shape == (2, 1, NUM_FRAMES, S, S)


def test_size_overrides_and_presets():
    small = build_adapter("copilot_4d_stv_full", size="tiny", image_size=S, dim=24, depth=2, heads=3)
    assert (small.cfg.dim, len(small.blocks), small.cfg.heads) == (24, 2, 3)
    paper = build_adapter("copilot_4d_stv_full", size="paper", image_size=32, views="root", map=False)
    assert (paper.cfg.patch, paper.cfg.dim, len(paper.blocks), paper.cfg.heads) == (16, 768, 8, 8)


def test_time2col_channels_last_matches_default():
    torch.manual_seed(0)
    a = build_adapter("time2col", views="root", size="tiny", image_size=S).eval()
    b = build_adapter("time2col", views="root", size="tiny", image_size=S, channels_last=True).eval()
    b.load_state_dict(a.state_dict())
    x = frames_for(a)
    torch.testing.assert_close(a(x).map_logits, b(x).map_logits, atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize(
    ("name", "options", "message"),
    [
        ("copilot_4d_stv_full", {"image_size": 36}, "image_size 36 is not divisible by the feature stride 8"),
        ("copilot_4d_stv_full", {"patch": 6}, "feature stride 6 must be a power of two"),
        ("copilot_3d_st", {"map_stride": 16}, "map_stride 16 must be a power of two between 1 and 8"),
        ("copilot_4d_stv_div", {"dim": 10, "heads": 4}, "dim 10 is not divisible by heads 4"),
        ("copilot_4d_stv_full", {"attention": "flash"}, "unknown attention 'flash'. Valid: sdpa, manual"),
        ("copilot_3d_st", {"pos_init": "learned"}, "unknown pos_init 'learned'.*Valid: normal, sincos"),
        ("copilot_3d_st", {"pos_init": "sincos", "dim": 18}, "pos_init 'sincos' needs dim divisible by 4, got 18"),
        ("time2col", {"map_stride": 3}, "map_stride 3 must be a power of two between 1 and 4"),
        ("prior", {"dim": 4}, "'prior' takes no size options, got dim"),
        ("copilot_3d_st", {"heads": -2}, r"size option heads=-2 must be finite and positive"),
        ("copilot_4d_stv_full", {"depth": 0}, r"size option depth=0 must be finite and positive"),
        ("copilot_4d_stv_full", {"mlp_ratio": 0.0}, r"size option mlp_ratio=0.0 must be finite and positive"),
        ("copilot_3d_st", {"init_std": -1.0}, r"size option init_std=-1.0 must be finite and 0 or more"),
        ("copilot_3d_st", {"mlp_ratio": float("nan")}, r"size option mlp_ratio=nan must be finite and positive"),
        ("copilot_3d_st", {"input_norm": "foo"}, r"input_norm='foo' must be of type bool \(the preset's is True\)"),
        ("copilot_3d_st", {"dim": 16.5}, r"size option dim=16.5 must be of type int"),
        ("time2col", {"channels_last": 1}, r"size option channels_last=1 must be of type bool"),
    ],
)
def test_build_errors(name, options, message):
    options = {"image_size": S, **options}
    with pytest.raises(BenchmarkError, match=message):
        build_adapter(name, size="tiny", **options)


def test_sincos_position_init():
    """Row and column halves of a patch's embedding are sin/cos of its grid coordinates; time and view 1D."""
    model = build_adapter("copilot_4d_stv_full", views="all", size="tiny", image_size=S, pos_init="sincos")
    dim, grid = model.cfg.dim, S // model.cfg.patch
    half = dim // 2
    row, col = 2, 3
    token = model.pos_space[row * grid + col].detach()
    freqs = 1.0 / 10000 ** (torch.arange(half // 2, dtype=torch.float64) / (half // 2))
    expected_row = torch.cat([torch.sin(row * freqs), torch.cos(row * freqs)]).float()
    expected_col = torch.cat([torch.sin(col * freqs), torch.cos(col * freqs)]).float()
    torch.testing.assert_close(token, torch.cat([expected_row, expected_col]))
    freqs_1d = 1.0 / 10000 ** (torch.arange(half, dtype=torch.float64) / half)
    torch.testing.assert_close(model.pos_time[4].detach(),
                               torch.cat([torch.sin(4 * freqs_1d), torch.cos(4 * freqs_1d)]).float())
    assert model.pos_view.shape == (len(VIEWS), dim) and model.pos_space.requires_grad


@pytest.mark.parametrize("name", ["copilot_4d_stv_full", "time2col"])
def test_wrong_frames_shape(name):
    model = build_adapter(name, views="root", size="tiny", image_size=S)
    with pytest.raises(BenchmarkError, match=rf"'{name}': frames have shape \[2, 6, 5, 3, 32, 32\], "
                                             r"expected \[B, 1, 5, 3, 32, 32\]"):
        model(torch.zeros(2, 6, NUM_FRAMES, 3, S, S))


def test_prior_fits_col_frequency_and_names_the_joints_it_is_given():
    model = build_adapter("prior", views="all", image_size=S)
    assert model.trainable is False and not list(model.parameters())
    col = torch.tensor([1.0, 1.0, 0.0, 0.0])
    model.fit_labels(col, torch.zeros(4, 10), named_joints=(3, 4))
    out = model(frames_for(model))
    torch.testing.assert_close(out.col_logit.sigmoid(), torch.full((2,), 0.5))
    assert (out.joint_logits.sigmoid()[0] >= 0.5).nonzero().flatten().tolist() == [3, 4]
    assert out.joint_logits.sigmoid()[0, 5] == pytest.approx(1e-4, rel=1e-3)
    assert torch.all(out.map_logits == 0)  # uniform after the harness's softmax
    with pytest.raises(BenchmarkError, match=r"named_joints must be joint indices in \[0, 10\), got 10"):
        model.fit_labels(col, torch.zeros(4, 10), named_joints=(3, 10))


def test_prior_fit_labels_rejects_bad_shapes():
    model = build_adapter("prior", image_size=S)
    with pytest.raises(BenchmarkError, match=r"fit_labels needs col \[N\] and joint \[N, 10\].*got \[3\] and \[3, 9\]"):
        model.fit_labels(torch.zeros(3), torch.zeros(3, 9), named_joints=())
