"""Start the shipped adapters from public pretrained weights (``model.init=PATH``, docs/adapters.md).

The paper fine-tunes from TimeSformer trained on Kinetics-600 (the facebookresearch/TimeSformer
``.pyth`` release) and sums the first layer's RGB weights for depth input; Time2Col's VGG is
usually started from ImageNet weights (a torchvision state dict). These loaders map such a file
onto this project's modules. Every adapter tensor ends up *loaded* (from file tensors),
*zeroed* (a new attention axis that starts as an identity, TimeSformer's own rule) or *new*
(no counterpart: view embedding, heads, localization branch, kept as the adapter built them),
and every file tensor that fed nothing is listed as *unused*. A file that does not fit is
refused, naming its first bad tensor, before anything is changed.
"""
from __future__ import annotations

import pickle
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from baselines.common import (
    ACROSS_TIME,
    ACROSS_VIEWS,
    INPUT_STATS,
    SPACE_TIME,
    SPACE_VIEW,
    WITHIN_FRAME,
    TransformerAdapter,
)
from baselines.time2col import Time2Col
from benchmark.constants import NUM_FRAMES
from benchmark.errors import BenchmarkError

#: Heads of the public TimeSformer-B (width 768, head dim 64); the files do not record it.
TIMESFORMER_HEADS = 12
TIMESFORMER_WIDTH = 768
#: Per-RGB-channel (mean, std) each family was trained on: TimeSformer's config defaults
#: (DATA.MEAN, DATA.STD) and torchvision's ImageNet normalisation.
TIMESFORMER_INPUT = ((0.45, 0.45, 0.45), (0.225, 0.225, 0.225))
IMAGENET_INPUT = ((0.485, 0.456, 0.406), (0.229, 0.224, 0.225))
#: Which pretrained attention feeds each attention stage (a tuple of einops patterns, see
#: baselines/common.py) and why (docs/adapters.md, "Pretrained weights"):
#: - "spatial" (``attn``, ``norm1``): attention over the patches of one or more frames. Joint
#:   space-time and space-viewpoint attention are wider versions of it; TimeSformer's own joint
#:   space-time model starts from ViT's spatial attention the same way.
#: - "temporal" (``temporal_attn``, ``temporal_norm1``, ``temporal_fc`` folded into the output
#:   projection): attention of one patch over the frames, exactly our across-time stage.
#: - "new_axis" (q/k/v and norm copied from the temporal attention, output projection zeroed):
#:   attention of one patch over the views has no pretrained counterpart; it has the temporal
#:   attention's shape (one grid position along another axis), and TimeSformer adds its own new
#:   axis (time, to ViT) with a zero output layer so the loaded network starts as the pretrained one.
STAGE_SOURCES: dict[tuple[str, ...], str] = {
    (SPACE_TIME,): "spatial",
    (SPACE_VIEW, SPACE_TIME): "spatial",
    (WITHIN_FRAME,): "spatial",
    (ACROSS_TIME,): "temporal",
    (ACROSS_VIEWS,): "new_axis",
}
#: Batch-norm tensors copied from a torchvision ``*_bn`` VGG (``num_batches_tracked`` is absent
#: from the older files and unused by momentum-based batch norm, so it stays new).
BN_FIELDS = ("weight", "bias", "running_mean", "running_var")


@dataclass(frozen=True, kw_only=True)
class InitReport:
    """What a loader did with a file: adapter tensor -> its source, zeroed and new tensors, unused file tensors."""

    source: str
    adapter: str
    loaded: dict[str, str]
    zeroed: list[str]
    new: list[str]
    unused: list[str]
    notes: list[str]

    def summary(self) -> str:
        """The log lines a training prints before its first step."""
        lines = [f"init {self.adapter} from {self.source}: loaded {len(self.loaded)} tensors, "
                 f"zeroed {len(self.zeroed)}, left {len(self.new)} new ({_brief(self.new)}); "
                 f"{len(self.unused)} file tensors unused ({_brief(self.unused)})"]
        return "\n".join(lines + [f"init note: {note}" for note in self.notes])

    def to_record(self) -> dict[str, Any]:
        """The JSON-ready form ``train.json`` keeps."""
        return {"loaded": len(self.loaded), "zeroed": list(self.zeroed), "new": list(self.new),
                "unused": list(self.unused), "notes": list(self.notes)}


def _group(name: str) -> str:
    """``blocks.3.attn.qkv.weight`` -> ``blocks.*``, ``head.weight`` -> ``head``."""
    numbered = re.search(r"\.\d+(\.|$)", name)
    return name[:numbered.start()] + ".*" if numbered else re.sub(r"\.(weight|bias)$", "", name)


def _brief(names: list[str]) -> str:
    """A readable count per group of tensor names, e.g. ``pos_view, head.* x4``."""
    groups = Counter(_group(name) for name in names)
    return ", ".join(f"{g} x{n}" if n > 1 else g for g, n in groups.items()) or "none"


def read_state(path: Path) -> tuple[dict[str, Tensor], str]:
    """The tensors of a checkpoint and the prefix its names carried: a TimeSformer ``.pyth``
    (``model_state`` with ``model.`` names), a ``state_dict`` wrapper (``module.``) or a plain
    state dict (torchvision). Read with ``weights_only`` so a foreign file cannot run code."""
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        foreign = re.search(r"Unsupported global: GLOBAL (\S+)", str(exc))
        if foreign is None:
            raise BenchmarkError(f"cannot read init file {path}: not a PyTorch checkpoint (UnpicklingError)") from None
        raise BenchmarkError(
            f"init file {path} holds objects other than tensors ({foreign.group(1)}), which "
            "torch.load(weights_only=True) refuses; if you trust it, re-save only its weights: "
            "torch.save(torch.load(path, weights_only=False)['model_state'], 'weights.pyth')") from None
    except Exception as exc:  # a truncated or non-torch file: say which one
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise BenchmarkError(f"cannot read init file {path}: {type(exc).__name__}: {first}") from None
    prefix = ""
    for key, strip in (("model_state", "model."), ("state_dict", "module.")):
        if isinstance(obj, dict) and key in obj:
            obj = obj[key]
            if isinstance(obj, dict) and obj and all(str(k).startswith(strip) for k in obj):
                obj, prefix = {k[len(strip):]: v for k, v in obj.items()}, strip
            break
    if not (isinstance(obj, dict) and obj and all(isinstance(v, Tensor) for v in obj.values())):
        raise BenchmarkError(f"init file {path} is not a state dict (names -> tensors, optionally under "
                             f"'model_state' or 'state_dict'), got {type(obj).__name__}")
    return obj, prefix


class _Plan:
    """Adapter tensor <- value assignments, each shape checked against the adapter, applied together
    at the end, so a file that does not fit changes nothing."""

    def __init__(self, module: nn.Module, state: dict[str, Tensor], *, source: str, prefix: str, adapter: str,
                 hint: str) -> None:
        self.targets = module.state_dict(keep_vars=True)
        self.state, self.source, self.prefix, self.adapter, self.hint = state, source, prefix, adapter, hint
        self.values: dict[str, Tensor] = {}
        self.sources: dict[str, str] = {}
        self.zeroed: list[str] = []
        self.used: set[str] = set()
        self.notes: list[str] = []

    def name(self, key: str) -> str:
        """A file tensor's name as the file spells it."""
        return self.prefix + key

    def refuse(self, message: str) -> BenchmarkError:
        return BenchmarkError(f"init file {self.source} does not fit {self.adapter}: {message}. {self.hint}")

    def raw(self, key: str, *, needed_for: str) -> Tensor:
        if key not in self.state:
            raise self.refuse(f"it has no tensor {self.name(key)!r} (needed for {needed_for})")
        self.used.add(key)
        return self.state[key]

    def take(self, key: str, *, like: str) -> Tensor:
        """A file tensor that must have the shape of adapter tensor ``like``."""
        value = self.raw(key, needed_for=like)
        self.check(self.name(key), value.shape, like)
        return value

    def check(self, label: str, shape: torch.Size, target: str) -> None:
        expected = self.targets[target].shape
        if shape != expected:
            raise self.refuse(f"{label} has shape {list(shape)} where {target} needs {list(expected)}")

    def put(self, target: str, value: Tensor, source: str) -> None:
        """Assign a value derived from file tensors (``source`` says how) after checking its shape."""
        self.check(source, value.shape, target)
        self.values[target], self.sources[target] = value, source

    def copy(self, target: str, key: str) -> None:
        self.put(target, self.take(key, like=target), self.name(key))

    def zero(self, target: str) -> None:
        self.values[target] = torch.zeros_like(self.targets[target])
        self.zeroed.append(target)

    def apply(self) -> InitReport:
        with torch.no_grad():
            for target, value in self.values.items():
                self.targets[target].copy_(value.to(self.targets[target].dtype))
        return InitReport(source=self.source, adapter=self.adapter, loaded=dict(self.sources),
                          zeroed=list(self.zeroed), new=[t for t in self.targets if t not in self.values],
                          unused=[self.name(k) for k in self.state if k not in self.used], notes=list(self.notes))


def _first_layer(plan: _Plan, key: str, target: str, *, modality: str, input_norm: bool,
                 trained_on: tuple[tuple[float, ...], tuple[float, ...]]) -> None:
    """The first layer (``key`` + ``.weight`` / ``.bias`` -> ``target`` + the same). Depth: the weight
    summed over the three RGB channels (the paper's rule). RGB: rescaled so that on this adapter's
    input (``standardize`` with ``INPUT_STATS``, or raw [0, 1] without ``input_norm``) the layer
    computes what it computed on the input normalised as in pretraining (``trained_on``): with
    x = s z + m, (x - m0) / s0 = (s / s0) z + (m - m0) / s0. Exact for a layer without padding (the
    patch embedding); a padded conv differs on its one-pixel border, where zeros meant x = m0."""
    weight = plan.raw(f"{key}.weight", needed_for=f"{target}.weight")
    if weight.dim() != 4 or weight.shape[1] != 3:
        raise plan.refuse(f"{plan.name(key)}.weight has shape {list(weight.shape)}, "
                          "expected [out, 3, kh, kw] (RGB input)")
    if modality == "depth":
        plan.put(f"{target}.weight", weight.sum(dim=1, keepdim=True), f"{plan.name(key)}.weight summed over RGB")
        plan.copy(f"{target}.bias", f"{key}.bias")
        return
    plan.check(f"{plan.name(key)}.weight", weight.shape, f"{target}.weight")
    bias = plan.take(f"{key}.bias", like=f"{target}.bias")
    mean, std = INPUT_STATS["rgb"] if input_norm else (0.0, 1.0)
    mean0, std0 = (torch.tensor(v, dtype=weight.dtype) for v in trained_on)
    how = f" rescaled from (x - {list(trained_on[0])}) / {list(trained_on[1])} to this adapter's input"
    plan.put(f"{target}.weight", weight * (std / std0)[None, :, None, None], f"{plan.name(key)}.weight{how}")
    shift = (weight * ((mean - mean0) / std0)[None, :, None, None]).sum(dim=(1, 2, 3))
    plan.put(f"{target}.bias", bias + shift, f"{plan.name(key)}.bias{how}")


def _space_embedding(plan: _Plan, grid: int) -> None:
    """``pos_embed [1, 1 + g*g, D]`` without its cls entry, bicubically resized to ``grid`` x ``grid``."""
    pos = plan.raw("pos_embed", needed_for="pos_space")
    side = round((pos.shape[1] - 1) ** 0.5) if pos.dim() == 3 else 0
    if pos.dim() != 3 or pos.shape[0] != 1 or side * side != pos.shape[1] - 1:
        raise plan.refuse(f"{plan.name('pos_embed')} has shape {list(pos.shape)}, expected [1, 1 + g*g, dim]")
    patches = pos[0, 1:].reshape(side, side, -1)
    how = plan.name("pos_embed")
    if side != grid:
        patches = F.interpolate(patches.permute(2, 0, 1)[None].float(), size=(grid, grid), mode="bicubic",
                                align_corners=False)[0].permute(1, 2, 0)
        how += f" resized {side}x{side} -> {grid}x{grid} (bicubic)"
    plan.put("pos_space", patches.reshape(grid * grid, -1), how)


def _time_embedding(plan: _Plan) -> None:
    """``time_embed [1, T, D]`` resampled to this benchmark's 5 frames by nearest neighbour, as
    TimeSformer itself does when a clip's frame count differs from training."""
    time = plan.raw("time_embed", needed_for="pos_time")
    if time.dim() != 3 or time.shape[0] != 1:
        raise plan.refuse(f"{plan.name('time_embed')} has shape {list(time.shape)}, expected [1, frames, dim]")
    how = plan.name("time_embed")
    if time.shape[1] != NUM_FRAMES:
        time = F.interpolate(time.transpose(1, 2).float(), size=NUM_FRAMES, mode="nearest").transpose(1, 2)
        how += f" resampled {plan.state['time_embed'].shape[1]} -> {NUM_FRAMES} frames (nearest)"
    plan.put("pos_time", time[0], how)


def _attention_stage(plan: _Plan, block: int, stage: int, source: str, patterns: tuple[str, ...]) -> None:
    blk = f"blocks.{block}"  # the same name in the file and the adapter
    norm, attn = f"{blk}.norms.{stage}", f"{blk}.attns.{stage}"
    if source == "spatial":
        plan.copy(f"{norm}.weight", f"{blk}.norm1.weight")
        plan.copy(f"{norm}.bias", f"{blk}.norm1.bias")
        plan.copy(f"{attn}.qkv.weight", f"{blk}.attn.qkv.weight")
        plan.copy(f"{attn}.qkv.bias", f"{blk}.attn.qkv.bias")
        # Aggregations of several patterns are summed before W_O; halving W_O for two keeps the
        # pretrained residual scale (their mean), so a single frame of one view is the pretrained ViT.
        weight = plan.take(f"{blk}.attn.proj.weight", like=f"{attn}.proj.weight")
        scale = f" / {len(patterns)}" if len(patterns) > 1 else ""
        plan.put(f"{attn}.proj.weight", weight / len(patterns), plan.name(f"{blk}.attn.proj.weight") + scale)
        plan.copy(f"{attn}.proj.bias", f"{blk}.attn.proj.bias")
        return
    plan.copy(f"{norm}.weight", f"{blk}.temporal_norm1.weight")
    plan.copy(f"{norm}.bias", f"{blk}.temporal_norm1.bias")
    plan.copy(f"{attn}.qkv.weight", f"{blk}.temporal_attn.qkv.weight")
    plan.copy(f"{attn}.qkv.bias", f"{blk}.temporal_attn.qkv.bias")
    if source == "new_axis":
        plan.zero(f"{attn}.proj.weight")
        plan.zero(f"{attn}.proj.bias")
        return
    # TimeSformer applies temporal_fc after temporal_attn.proj; both are linear, so one layer holds both.
    proj_w = plan.take(f"{blk}.temporal_attn.proj.weight", like=f"{attn}.proj.weight")
    proj_b = plan.take(f"{blk}.temporal_attn.proj.bias", like=f"{attn}.proj.bias")
    fc_w = plan.take(f"{blk}.temporal_fc.weight", like=f"{attn}.proj.weight")
    fc_b = plan.take(f"{blk}.temporal_fc.bias", like=f"{attn}.proj.bias")
    folded = f"{plan.name(f'{blk}.temporal_fc')} . {plan.name(f'{blk}.temporal_attn.proj')}"
    plan.put(f"{attn}.proj.weight", fc_w @ proj_w, f"{plan.name(f'{blk}.temporal_fc.weight')} (folded: {folded})")
    plan.put(f"{attn}.proj.bias", fc_w @ proj_b + fc_b, f"{plan.name(f'{blk}.temporal_fc.bias')} (folded: {folded})")


def load_timesformer(adapter: TransformerAdapter, path: Path) -> InitReport:
    """Load a TimeSformer checkpoint file into a transformer adapter (``map_timesformer``)."""
    state, prefix = read_state(path)
    return map_timesformer(adapter, state, prefix=prefix, source=str(path))


def map_timesformer(adapter: TransformerAdapter, state: dict[str, Tensor], *, prefix: str, source: str) -> InitReport:
    """Map TimeSformer tensors (names without ``prefix``) onto a transformer adapter: patch
    embedding, position embeddings, the first ``depth`` blocks (per ``STAGE_SOURCES``), final norm."""
    cfg = adapter.cfg
    plan = _Plan(adapter, state, source=source, prefix=prefix, adapter=adapter.NAME,
                 hint=f"Expected a TimeSformer checkpoint (github.com/facebookresearch/TimeSformer, e.g. "
                      f"{adapter.INIT_FILE.name}); size=paper has its width, patch and MLP")
    if "patch_embed.proj.weight" not in state:
        raise plan.refuse(f"it is not a TimeSformer checkpoint (no {prefix or 'model.'}patch_embed.proj.weight; "
                          f"its first tensors: {', '.join(list(state)[:3])})")
    blocks = sum(1 for k in state if re.fullmatch(r"blocks\.\d+\.attn\.qkv\.weight", k))
    if blocks < cfg.depth:
        raise plan.refuse(f"it has {blocks} blocks, the adapter needs {cfg.depth}")
    _first_layer(plan, "patch_embed.proj", "patch_embed", modality=adapter.modality, input_norm=cfg.input_norm,
                 trained_on=TIMESFORMER_INPUT)
    _space_embedding(plan, adapter.grid)
    _time_embedding(plan)
    for stage, patterns in enumerate(adapter.STAGES):
        if patterns not in STAGE_SOURCES:
            raise plan.refuse(f"no pretrained attention is mapped to attention stage {stage} {patterns}; "
                              f"mapped stages: {', '.join(map(str, STAGE_SOURCES))}")
    for block in range(cfg.depth):
        for stage, patterns in enumerate(adapter.STAGES):
            _attention_stage(plan, block, stage, STAGE_SOURCES[patterns], patterns)
        for ours, theirs in (("mlp_norm", "norm2"), ("mlp.0", "mlp.fc1"), ("mlp.2", "mlp.fc2")):
            plan.copy(f"blocks.{block}.{ours}.weight", f"blocks.{block}.{theirs}.weight")
            plan.copy(f"blocks.{block}.{ours}.bias", f"blocks.{block}.{theirs}.bias")
    plan.copy("norm.weight", "norm.weight")
    plan.copy("norm.bias", "norm.bias")
    if cfg.dim == TIMESFORMER_WIDTH and cfg.heads != TIMESFORMER_HEADS:
        plan.notes.append(f"the public TimeSformer-B files use {TIMESFORMER_HEADS} heads of "
                          f"{TIMESFORMER_WIDTH // TIMESFORMER_HEADS} dims; this adapter has {cfg.heads} of "
                          f"{cfg.dim // cfg.heads}, so the loaded q/k/v are regrouped into other heads "
                          f"(model.options.heads={TIMESFORMER_HEADS} keeps the pretrained heads)")
    return plan.apply()


def _cnn_stages(cnn: nn.Sequential) -> list[list[tuple[int, int]]]:
    """Time2Col's ``cnn`` as stages of (conv index, batch-norm index), split at its max-pools."""
    stages: list[list[tuple[int, int]]] = [[]]
    for i, layer in enumerate(cnn):
        if isinstance(layer, nn.Conv2d):
            stages[-1].append((i, i + 1))
        elif isinstance(layer, nn.MaxPool2d):
            stages.append([])
    return [s for s in stages if s]


def _vgg_stages(plan: _Plan, *, batch_norm: bool) -> list[list[int]]:
    """torchvision's ``features`` indices of each conv, grouped into stages: within a stage convs are
    ``conv[, bn], relu`` apart, and a max-pool adds one index between stages."""
    convs = sorted(int(k.split(".")[1]) for k, v in plan.state.items()
                   if re.fullmatch(r"features\.\d+\.weight", k) and v.dim() == 4)
    step = 3 if batch_norm else 2
    stages = [[convs[0]]]
    for previous, index in zip(convs, convs[1:]):
        if index - previous == step:
            stages[-1].append(index)
        elif index - previous == step + 1:
            stages.append([index])
        else:
            raise plan.refuse(f"its convs {plan.name(f'features.{previous}')} and {plan.name(f'features.{index}')} "
                              "are not laid out like torchvision's VGG (conv[, bn], relu[, max-pool])")
    return stages


def load_vgg(adapter: Time2Col, path: Path) -> InitReport:
    """Load a torchvision VGG state dict file into Time2Col (``map_vgg``)."""
    state, prefix = read_state(path)
    return map_vgg(adapter, state, prefix=prefix, source=str(path))


def map_vgg(adapter: Time2Col, state: dict[str, Tensor], *, prefix: str, source: str) -> InitReport:
    """Map torchvision VGG tensors onto Time2Col's conv stack, stage by stage: every stage of the
    adapter must have as many convs as the file's (VGG-13's 2 per stage fits ``size=paper``);
    later VGG stages and the classifier are unused."""
    plan = _Plan(adapter, state, source=source, prefix=prefix, adapter=adapter.NAME,
                 hint=f"Expected a torchvision VGG state dict with VGG-13's layout, e.g. {adapter.INIT_FILE.name}; "
                      "size=paper has its widths")
    if "features.0.weight" not in state:
        raise plan.refuse(f"it is not a torchvision VGG state dict (no {prefix}features.0.weight; "
                          f"its first tensors: {', '.join(list(state)[:3])})")
    batch_norm = "features.1.running_mean" in state
    theirs, ours = _vgg_stages(plan, batch_norm=batch_norm), _cnn_stages(adapter.cnn)
    if len(theirs) < len(ours):
        raise plan.refuse(f"it has {len(theirs)} conv stages, the adapter needs {len(ours)}")
    first = True
    for number, (file_stage, stage) in enumerate(zip(theirs, ours), start=1):
        if len(file_stage) != len(stage):
            listed = ", ".join(plan.name(f"features.{i}") for i in file_stage)
            raise plan.refuse(f"its stage {number} has {len(file_stage)} convs ({listed}) where the adapter has "
                              f"{len(stage)} (VGG-13 has 2 in every stage; "
                              "VGG-16 and VGG-19 have 3 and 4 in the last three)")
        for conv_index, (conv, bn) in zip(file_stage, stage):
            key = f"features.{conv_index}"
            if first:
                _first_layer(plan, key, f"cnn.{conv}", modality=adapter.modality, input_norm=adapter.cfg.input_norm,
                             trained_on=IMAGENET_INPUT)
                first = False
            else:
                plan.copy(f"cnn.{conv}.weight", f"{key}.weight")
                plan.copy(f"cnn.{conv}.bias", f"{key}.bias")
            if batch_norm:
                for field in BN_FIELDS:
                    plan.copy(f"cnn.{bn}.{field}", f"features.{conv_index + 1}.{field}")
    if not batch_norm:
        plan.notes.append("the file has no batch norm: the adapter's BatchNorm layers stay new")
    return plan.apply()
