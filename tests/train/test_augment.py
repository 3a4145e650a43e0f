"""The protocol's ``augment``: one recolouring per training clip, nothing else touched."""
from __future__ import annotations

import pytest
import torch

from benchmark.contract import AdapterOutput
from benchmark.errors import BenchmarkError
from benchmark.train.augment import ColorAugment
from benchmark.train.module import CollisionModule


def _clip(b: int = 4, c: int = 3) -> torch.Tensor:
    return torch.rand(b, 2, 3, c, 6, 6, generator=torch.Generator().manual_seed(0)) * 0.5 + 0.25


def test_off_by_default_and_from_an_empty_config() -> None:
    frames = _clip()
    for augment in (ColorAugment(), ColorAugment.from_config(None), ColorAugment.from_config({})):
        assert not augment.active
        assert augment(frames) is frames


def test_one_gain_and_shift_per_clip_shared_by_its_views_and_frames() -> None:
    frames = _clip()
    out = ColorAugment(color=0.4)(frames, torch.Generator().manual_seed(1))
    assert out.shape == frames.shape and not torch.equal(out, frames)
    # Inside (0, 1) nothing clamps, so each clip's channel is one affine map of its input: the
    # residual of a per-(clip, channel) least-squares fit over all views, frames and pixels is zero.
    x = frames.movedim(3, 1).flatten(2)                                   # [B, C, V*T*H*W]
    y = out.movedim(3, 1).flatten(2)
    design = torch.stack([x, torch.ones_like(x)], -1)                     # [B, C, N, 2]
    coef = torch.linalg.lstsq(design, y.unsqueeze(-1)).solution
    assert torch.allclose(design @ coef, y.unsqueeze(-1), atol=1e-5)
    gains = coef[..., 0, 0]
    assert bool(((gains >= 0.6) & (gains <= 1.4)).all())
    assert not torch.allclose(gains[0], gains[1])                         # clips differ


def test_shuffle_permutes_a_clips_channels_and_nothing_else() -> None:
    frames = _clip(b=16)
    out = ColorAugment(shuffle=1.0)(frames, torch.Generator().manual_seed(2))
    moved = 0
    for clip, new in zip(frames, out):
        perm = [next(j for j in range(3) if torch.equal(new[:, :, i], clip[:, :, j])) for i in range(3)]
        assert sorted(perm) == [0, 1, 2]
        moved += perm != [0, 1, 2]
    assert moved >= 8                                                     # 5 of 6 permutations move
    assert torch.equal(ColorAugment(shuffle=1.0)(frames, torch.Generator().manual_seed(2)), out)  # seeded


def test_output_stays_in_the_unit_range_and_depth_passes_unchanged() -> None:
    frames = torch.rand(8, 1, 2, 3, 4, 4)
    out = ColorAugment(color=1.0, shuffle=0.5)(frames)
    assert float(out.min()) >= 0.0 and float(out.max()) <= 1.0
    depth = torch.rand(8, 1, 2, 1, 4, 4) * 5.0
    assert ColorAugment(color=1.0, shuffle=1.0)(depth) is depth


@pytest.mark.parametrize(("cfg", "message"), [
    ({"color": 1.5}, r"protocol.augment.color=1.5: must lie in \[0, 1\]"),
    ({"shuffle": -0.1}, r"protocol.augment.shuffle=-0.1: must lie in \[0, 1\]"),
    ({"colour": 0.2}, "protocol.augment.colour: unknown key; valid: color, shuffle"),
])
def test_bad_settings_name_the_value_and_the_valid_ones(cfg: dict, message: str) -> None:
    with pytest.raises(BenchmarkError, match=message):
        ColorAugment.from_config(cfg)


class _Seen(torch.nn.Module):
    """Records the frames each call saw."""

    views, modality, predicts_map = ("pelvis",), "rgb", False

    def __init__(self) -> None:
        super().__init__()
        self.bias = torch.nn.Parameter(torch.zeros(11))
        self.seen: list[torch.Tensor] = []

    def forward(self, frames: torch.Tensor) -> AdapterOutput:
        self.seen.append(frames)
        logits = self.bias.expand(frames.shape[0], 11)
        return AdapterOutput(col_logit=logits[:, 10], joint_logits=logits[:, :10])


def test_the_module_recolours_training_batches_only() -> None:
    adapter = _Seen()
    module = CollisionModule(adapter=adapter, adapter_name="seen", optimizer={"name": "adamw", "lr": 1e-3},
                             scheduler={"name": "constant"}, image_size=6, augment={"color": 0.5, "shuffle": 1.0})
    batch = {"frames": _clip(b=2)[:, :1], "col": torch.tensor([1.0, 0.0]), "joint": torch.zeros(2, 10),
             "sequence_id": ["s0", "s1"]}
    module.training_step(batch, 0)
    module.validation_step(batch, 0)
    train_seen, val_seen = adapter.seen
    assert not torch.equal(train_seen, batch["frames"])
    assert val_seen is batch["frames"]
