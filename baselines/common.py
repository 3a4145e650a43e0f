"""Parts shared by the shipped adapters: size presets, patch embedding, attention blocks, heads.

Every attention scheme of the paper is the same block with a different list of einops
patterns (which token axes form one attention sequence), so the schemes differ in one
table, not in copied code.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import Tensor, nn

from benchmark.constants import NUM_FRAMES, NUM_JOINTS
from benchmark.contract import AdapterOutput, AttentionStage, PretrainedFile
from benchmark.errors import BenchmarkError, unknown_name

#: Input channels per modality.
CHANNELS: dict[str, int] = {"rgb": 3, "depth": 1}
#: Per-modality (mean, std) that ``standardize`` removes: the statistics of synth_small's
#: training windows (600 random windows, all views and frames; research/recipe.py --stats):
#: RGB 0.35 / 0.125 in every channel, depth 1.7 m / 1.1 m. Raw [0, 1] RGB has a shared offset and a
#: pixel std of about 0.13, so without this every patch token is dominated by one shared direction
#: (docs/protocol.md, "The CPU recipe").
INPUT_STATS: dict[str, tuple[float, float]] = {"rgb": (0.35, 0.125), "depth": (1.7, 1.1)}
ATTENTION_IMPLS: tuple[str, ...] = ("sdpa", "manual")

#: Token layout everywhere in the backbone: batch, view, time, patch, head, head-dim.
TOKENS = "b v t n h d"
#: One attention sequence = every token that shares the axes left of "h".
SPACE_VIEW = "(b t) h (v n) d"   # all patches of all views at the same time step
SPACE_TIME = "(b v) h (t n) d"   # all patches of the same view at every time step
ACROSS_VIEWS = "(b t n) h v d"   # the same patch at the same time in every view
ACROSS_TIME = "(b v n) h t d"    # the same patch of the same view at every time step
WITHIN_FRAME = "(b v t) h n d"   # all patches of one frame

Size = TypeVar("Size")


@dataclass(frozen=True)
class TransformerSize:
    """Capacity of a TimeSformer-style adapter; ``map_stride`` is where the decoder stops."""

    patch: int
    dim: int
    depth: int
    heads: int
    mlp_ratio: float
    map_stride: int
    attention: str = "sdpa"
    #: Standardise the input per channel with ``INPUT_STATS`` (False: raw [0, 1] RGB / metres).
    input_norm: bool = True
    #: Std of a truncated-normal init of the linear layers (TimeSformer's is 0.02); 0 keeps
    #: PyTorch's default initialisation, which did as well on val (docs/protocol.md).
    init_std: float = 0.0
    #: Start of the position embeddings: ``normal`` (std 0.02, as TimeSformer) or ``sincos`` (fixed-
    #: frequency 2D sine-cosine over the patch grid, 1D over time and view, then trained as usual).
    pos_init: str = "normal"


POS_INITS: tuple[str, ...] = ("normal", "sincos")


#: "cpu" is chosen from the profile in docs/adapters.md; "paper" is the paper's backbone.
TRANSFORMER_SIZES: dict[str, TransformerSize] = {
    "tiny": TransformerSize(patch=8, dim=16, depth=1, heads=2, mlp_ratio=2.0, map_stride=1),
    "cpu": TransformerSize(patch=8, dim=96, depth=2, heads=2, mlp_ratio=2.0, map_stride=4),
    "paper": TransformerSize(patch=16, dim=768, depth=8, heads=8, mlp_ratio=4.0, map_stride=1),
}


def resolve_size(presets: dict[str, Size], size: str, options: dict[str, Any], *, adapter: str) -> Size:
    """Pick a preset and apply keyword overrides, rejecting unknown option names."""
    if size not in presets:
        raise unknown_name("size", size, presets)
    preset = presets[size]
    valid = [f.name for f in fields(preset)]  # type: ignore[arg-type]
    bad = sorted(set(options) - set(valid))
    if bad:
        raise BenchmarkError(
            f"adapter {adapter!r}: unknown size option(s) {', '.join(bad)}. Valid: {', '.join(valid)}"
        )
    for name, value in options.items():
        _check_option(adapter, name, value, getattr(preset, name))
    return replace(preset, **options)  # type: ignore[type-var]


#: Numeric size options that may be 0 (every other one must be positive): 0 keeps PyTorch's initialisation.
ZERO_ALLOWED: frozenset[str] = frozenset({"init_std"})


def _check_option(adapter: str, name: str, value: Any, preset: Any) -> None:
    """An override has its preset's type (an int is a float, a bool is neither) and a numeric one is
    finite and positive, so ``heads=-2`` or ``input_norm=foo`` fail in one line at the build, not as a
    shape error inside a forward pass or a setting read as true."""
    kind = type(preset)
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    fits = {bool: isinstance(value, bool), int: number and isinstance(value, int),
            float: number}.get(kind, isinstance(value, kind))
    if not fits:
        raise BenchmarkError(f"adapter {adapter!r}: size option {name}={value!r} must be of type {kind.__name__} "
                             f"(the preset's is {preset!r})")
    if kind in (int, float) and not (math.isfinite(value) and (value >= 0 if name in ZERO_ALLOWED else value > 0)):
        raise BenchmarkError(f"adapter {adapter!r}: size option {name}={value!r} must be "
                             f"{'finite and 0 or more' if name in ZERO_ALLOWED else 'finite and positive'}")


def is_power_of_two(value: int) -> bool:
    return value >= 1 and value & (value - 1) == 0


def check_geometry(*, adapter: str, image_size: int, stride: int, map_stride: int) -> None:
    """The decoder doubles resolution per stage, so strides must be powers of two dividing the image."""
    if not is_power_of_two(stride):
        raise BenchmarkError(f"adapter {adapter!r}: feature stride {stride} must be a power of two")
    if image_size % stride:
        raise BenchmarkError(
            f"adapter {adapter!r}: image_size {image_size} is not divisible by the feature stride {stride}"
        )
    if not (is_power_of_two(map_stride) and map_stride <= stride):
        raise BenchmarkError(
            f"adapter {adapter!r}: map_stride {map_stride} must be a power of two between 1 and {stride}"
        )


def check_frames(frames: Tensor, *, adapter: str, views: int, channels: int, image_size: int) -> None:
    """Fail with the expected layout instead of an opaque conv/einops error."""
    expected = (views, NUM_FRAMES, channels, image_size, image_size)
    if frames.dim() != 6 or tuple(frames.shape[1:]) != expected:
        raise BenchmarkError(
            f"adapter {adapter!r}: frames have shape {list(frames.shape)}, "
            f"expected [B, {', '.join(map(str, expected))}]"
        )


def standardize(frames: Tensor, modality: str) -> Tensor:
    """``(x - mean) / std`` with the modality's ``INPUT_STATS``; part of the adapter, so training,
    evaluation, ``avoid`` and ``predict`` all see the same input."""
    mean, std = INPUT_STATS[modality]
    return (frames - mean) / std


def sincos_1d(positions: Tensor, dim: int) -> Tensor:
    """``[P] -> [P, dim]``: sines then cosines of the positions at ``dim / 2`` geometric frequencies."""
    freqs = 1.0 / 10000 ** (torch.arange(dim // 2, dtype=torch.float64) / max(dim // 2, 1))
    angles = positions.double()[:, None] * freqs[None]
    return torch.cat([angles.sin(), angles.cos()], dim=1).float()


def sincos_grid(grid: int, dim: int) -> Tensor:
    """``[grid * grid, dim]``: half the channels encode the row, half the column (row-major patches)."""
    rows, cols = torch.meshgrid(torch.arange(grid), torch.arange(grid), indexing="ij")
    return torch.cat([sincos_1d(rows.flatten(), dim // 2), sincos_1d(cols.flatten(), dim // 2)], dim=1)


def init_transformer_(module: nn.Module, *, std: float) -> None:
    """TimeSformer/ViT initialisation: truncated normal (±2 std) linear weights, zero biases,
    unit LayerNorms. ``std`` 0 leaves PyTorch's defaults (the protocol before this recipe)."""
    if std <= 0:
        return
    for m in module.modules():
        if isinstance(m, nn.Linear):
            nn.init.trunc_normal_(m.weight, std=std, a=-2 * std, b=2 * std)
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, nn.LayerNorm):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)


def split_logits(logits: Tensor, map_logits: Tensor | None) -> AdapterOutput:
    """The prediction branch emits J + 1 values: the first J are joints, the last is col (eq. 9)."""
    return AdapterOutput(col_logit=logits[:, NUM_JOINTS], joint_logits=logits[:, :NUM_JOINTS], map_logits=map_logits)


def attend(q: Tensor, k: Tensor, v: Tensor, *, pattern: str, impl: str) -> Tensor:
    """Self-attention over the token groups that ``pattern`` forms; input/output ``[B, V, T, N, H, d]``."""
    b, nv, nt, nn_, _, _ = q.shape
    q, k, v = (rearrange(x, f"{TOKENS} -> {pattern}") for x in (q, k, v))
    if impl == "sdpa":
        out = F.scaled_dot_product_attention(q, k, v)
    else:
        weights = (q @ k.transpose(-2, -1)) * q.shape[-1] ** -0.5
        out = weights.softmax(dim=-1) @ v
    return rearrange(out, f"{pattern} -> {TOKENS}", b=b, v=nv, t=nt, n=nn_)


class Attention(nn.Module):
    """Shared q/k/v and output projections; the value aggregations of ``patterns`` are summed (eq. 5-6)."""

    def __init__(self, *, dim: int, heads: int, patterns: tuple[str, ...], impl: str) -> None:
        super().__init__()
        self.heads, self.patterns, self.impl = heads, patterns, impl
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: Tensor) -> Tensor:
        q, k, v = rearrange(self.qkv(x), "b v t n (three h d) -> three b v t n h d", three=3, h=self.heads)
        out = attend(q, k, v, pattern=self.patterns[0], impl=self.impl)
        for pattern in self.patterns[1:]:
            out = out + attend(q, k, v, pattern=pattern, impl=self.impl)
        return self.proj(rearrange(out, "b v t n h d -> b v t n (h d)"))

    def attention_weights(self, x: Tensor, pattern: str) -> Tensor:
        """The softmax weights ``[G, heads, L, L]`` this block applies for ``pattern`` to input ``x [B, V, T, N, D]``
        (recomputed from its q/k projection: the fused kernel never materialises them)."""
        q, k, _ = rearrange(self.qkv(x), "b v t n (three h d) -> three b v t n h d", three=3, h=self.heads)
        q, k = (rearrange(y, f"{TOKENS} -> {pattern}") for y in (q, k))
        return ((q @ k.transpose(-2, -1)) * q.shape[-1] ** -0.5).softmax(dim=-1)

    def stage(self, x: Tensor) -> AttentionStage:
        """This block's step on input ``x [B, V, T, N, D]`` as attention rollout reads it: per pattern the
        head-averaged weights and which tokens (flat positions) form each of its sequences."""
        b, v, t, n = x.shape[:4]
        ids = torch.arange(b * v * t * n).reshape(b, v, t, n)[..., None, None]
        return AttentionStage(tokens=(b, v, t, n),
                              weights=tuple(self.attention_weights(x, p).mean(dim=1) for p in self.patterns),
                              index=tuple(rearrange(ids, f"{TOKENS} -> {p}")[:, 0, :, 0] for p in self.patterns))


class Block(nn.Module):
    """Pre-LN transformer block: one residual attention step per entry of ``stages``, then the MLP."""

    def __init__(
        self, *, dim: int, heads: int, mlp_ratio: float, stages: tuple[tuple[str, ...], ...], impl: str
    ) -> None:
        super().__init__()
        self.norms = nn.ModuleList(nn.LayerNorm(dim) for _ in stages)
        self.attns = nn.ModuleList(Attention(dim=dim, heads=heads, patterns=p, impl=impl) for p in stages)
        hidden = int(dim * mlp_ratio)
        self.mlp_norm = nn.LayerNorm(dim)
        self.mlp = nn.Sequential(nn.Linear(dim, hidden), nn.GELU(), nn.Linear(hidden, dim))

    def forward(self, x: Tensor) -> Tensor:
        for norm, attn in zip(self.norms, self.attns):
            x = x + attn(norm(x))
        return x + self.mlp(self.mlp_norm(x))


class LocalizationHead(nn.Module):
    """FPN-style decoder (Sec. 4.2): per stage 2x nearest up-sampling, 3x3 conv, GroupNorm, ReLU,
    channels halved; a 1x1 conv gives one logit per pixel. Stopping at ``map_stride`` > 1 and
    bilinearly up-sampling the logits trades map detail for a much cheaper decoder."""

    def __init__(self, *, in_channels: int, stride: int, map_stride: int, image_size: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = in_channels
        for _ in range(int(math.log2(stride // map_stride))):
            out = max(channels // 2, 1)
            layers += [
                nn.Upsample(scale_factor=2, mode="nearest"),
                nn.Conv2d(channels, out, kernel_size=3, padding=1),
                nn.GroupNorm(math.gcd(8, out), out),
                nn.ReLU(inplace=True),
            ]
            channels = out
        layers.append(nn.Conv2d(channels, 1, kernel_size=1))
        self.net = nn.Sequential(*layers)
        self.image_size = image_size

    def forward(self, features: Tensor) -> Tensor:
        """``features [F, C, h, w]`` (one row per view-frame) -> logits ``[F, H, W]``."""
        logits = self.net(features)
        if logits.shape[-1] != self.image_size:
            logits = F.interpolate(logits, size=(self.image_size,) * 2, mode="bilinear", align_corners=False)
        return logits[:, 0]


def prediction_head(in_dim: int, hidden: int) -> nn.Sequential:
    """Pooled features -> J + 1 logits (eq. 9)."""
    return nn.Sequential(nn.LayerNorm(in_dim), nn.Linear(in_dim, hidden), nn.GELU(), nn.Linear(hidden, NUM_JOINTS + 1))


#: The simulator-pretrained backbones this package ships, by the attention they were pretrained with
#: (``copilot-bench pretrain model=<adapter>``, the attention its own): divided space-time fills the
#: 4D divided adapter's across-time and within-frame stages; joint space-time fills the one joint attention of 3D ST and
#: 4D full, which from the divided file would take its within-frame attention alone (docs/protocol.md,
#: "A backbone with joint attention").
SHIPPED_FILES: dict[str, Path] = {
    "divided": Path(__file__).parent / "weights" / "timesformer_divst_simdepth_cpu.pyth",
    "joint": Path(__file__).parent / "weights" / "timesformer_jointst_simdepth_cpu.pyth",
}

class TransformerAdapter(nn.Module):
    """TimeSformer-style backbone over tokens ``(patch, time, view)``; subclasses pick the attention
    ``STAGES`` and whether views are fused late (``LATE_FUSION``: per-view pooled features concatenated)."""

    NAME: str = ""
    STAGES: tuple[tuple[str, ...], ...] = ()
    LATE_FUSION: bool = False
    #: The paper's starting point (supplement): TimeSformer, divided space-time, 8 x 224 px, Kinetics-600.
    INIT_FILE: ClassVar[PretrainedFile] = PretrainedFile(
        name="TimeSformer_divST_8x32_224_K600.pyth",
        url="https://www.dropbox.com/s/4h2qt41m2z3aqrb/TimeSformer_divST_8x32_224_K600.pyth?dl=0",
        what="TimeSformer trained on Kinetics-600, from the model zoo of github.com/facebookresearch/TimeSformer",
    )
    #: Where ``protocol=cpu`` (``pretrained: shipped``) starts: a size=cpu TimeSformer pretrained in the
    #: simulator to see depth in RGB (baselines/backbone.py, made by ``copilot-bench pretrain``), with
    #: the attention the adapter's own stages are filled from (``SHIPPED_FILES``).
    SHIPPED_INIT: ClassVar[Path] = SHIPPED_FILES["divided"]

    @classmethod
    def pretext(cls) -> Any:
        """How ``copilot-bench pretrain`` makes ``SHIPPED_INIT`` (``baselines.backbone.DepthPretext``)."""
        from baselines.backbone import DepthPretext

        return DepthPretext(next(a for a, path in SHIPPED_FILES.items() if path == cls.SHIPPED_INIT))

    def __init__(
        self, *, views: tuple[str, ...], modality: str, map: bool, image_size: int, size: str, **options: Any
    ) -> None:
        super().__init__()
        cfg = resolve_size(TRANSFORMER_SIZES, size, options, adapter=self.NAME)
        check_geometry(adapter=self.NAME, image_size=image_size, stride=cfg.patch, map_stride=cfg.map_stride)
        if cfg.dim % cfg.heads:
            raise BenchmarkError(f"adapter {self.NAME!r}: dim {cfg.dim} is not divisible by heads {cfg.heads}")
        if cfg.pos_init not in POS_INITS:
            raise unknown_name("pos_init", cfg.pos_init, POS_INITS)
        if cfg.pos_init == "sincos" and cfg.dim % 4:
            raise BenchmarkError(f"adapter {self.NAME!r}: pos_init 'sincos' needs dim divisible by 4, got {cfg.dim}")
        if cfg.attention not in ATTENTION_IMPLS:
            raise BenchmarkError(
                f"adapter {self.NAME!r}: unknown attention {cfg.attention!r}. Valid: {', '.join(ATTENTION_IMPLS)}"
            )
        self.views, self.modality, self.predicts_map = tuple(views), modality, map
        self.cfg, self.image_size = cfg, image_size
        grid = image_size // cfg.patch
        self.grid = grid
        self.patch_embed = nn.Conv2d(CHANNELS[modality], cfg.dim, kernel_size=cfg.patch, stride=cfg.patch)
        # Factorised (space + time + view) positional embedding: eq. 1's emb_(p,t,v) with
        # N + T + V vectors instead of N * T * V, as TimeSformer factorises space and time.
        self.pos_space = nn.Parameter(torch.randn(grid * grid, cfg.dim) * 0.02)
        self.pos_time = nn.Parameter(torch.randn(NUM_FRAMES, cfg.dim) * 0.02)
        self.pos_view = nn.Parameter(torch.randn(len(self.views), cfg.dim) * 0.02)
        if cfg.pos_init == "sincos":
            with torch.no_grad():
                self.pos_space.copy_(sincos_grid(grid, cfg.dim))
                self.pos_time.copy_(sincos_1d(torch.arange(NUM_FRAMES), cfg.dim))
                self.pos_view.copy_(sincos_1d(torch.arange(len(self.views)), cfg.dim))
        self.blocks = nn.ModuleList(
            Block(dim=cfg.dim, heads=cfg.heads, mlp_ratio=cfg.mlp_ratio, stages=self.STAGES, impl=cfg.attention)
            for _ in range(cfg.depth)
        )
        self.norm = nn.LayerNorm(cfg.dim)
        pooled = cfg.dim * (len(self.views) if self.LATE_FUSION else 1)
        self.head = prediction_head(pooled, cfg.dim)
        self.map_head = (
            LocalizationHead(in_channels=cfg.dim, stride=cfg.patch, map_stride=cfg.map_stride, image_size=image_size)
            if map
            else None
        )
        init_transformer_(self, std=cfg.init_std)

    def load_init(self, path: Path) -> Any:
        """Start from a TimeSformer checkpoint (``baselines.pretrained``); returns its ``InitReport``."""
        from baselines.pretrained import load_timesformer

        return load_timesformer(self, path)

    def attention_stages(self, frames: Tensor) -> list[AttentionStage]:
        """The contract's rollout hook (``benchmark.contract.ATTENTION_HOOK``): every attention block's
        stage on ``frames``, in execution order, captured by forward pre-hooks during one forward pass."""
        stages: list[AttentionStage] = []
        handles = [m.register_forward_pre_hook(lambda module, args: stages.append(module.stage(args[0])))
                   for m in self.modules() if isinstance(m, Attention)]
        try:
            with torch.no_grad():
                self(frames)
        finally:
            for handle in handles:
                handle.remove()
        return stages

    def embed(self, frames: Tensor) -> Tensor:
        """``frames [B, V, T, C, H, W]`` -> tokens ``[B, V, T, N, D]`` (eq. 1)."""
        b, nv, nt = frames.shape[:3]
        x = self.patch_embed(frames.flatten(0, 2))
        x = rearrange(x, "(b v t) d gh gw -> b v t (gh gw) d", b=b, v=nv, t=nt)
        return x + self.pos_space + self.pos_time[:, None] + self.pos_view[:, None, None]

    def features(self, frames: Tensor) -> Tensor:
        """The backbone's normalised output tokens ``[B, V, T, N, D]``: what both branches read (and what
        research/distill_probe.py pretrains)."""
        x = self.embed(standardize(frames, self.modality) if self.cfg.input_norm else frames)
        for block in self.blocks:
            x = block(x)
        return self.norm(x)

    def forward(self, frames: Tensor) -> AdapterOutput:
        check_frames(frames, adapter=self.NAME, views=len(self.views), channels=CHANNELS[self.modality],
                     image_size=self.image_size)
        x = self.features(frames)
        pooled = x.mean(dim=(2, 3)).flatten(1) if self.LATE_FUSION else x.mean(dim=(1, 2, 3))
        map_logits = None
        if self.map_head is not None:
            b, nv, nt = x.shape[:3]
            grid = rearrange(x, "b v t (gh gw) d -> (b v t) d gh gw", gh=self.grid)
            map_logits = self.map_head(grid).unflatten(0, (b, nv, nt))
        return split_logits(self.head(pooled), map_logits)
