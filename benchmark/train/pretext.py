"""``copilot-bench pretrain``: pretrain the backbone an adapter ships, on a dataset's ``train`` subset only.

The harness owns the sampling (single-view clips of the training subset, optionally pooled with every
window of a corpus generated with another seed), the loop (AdamW, the ``cpu`` protocol's warm-up +
cosine), the record (dataset and split hashes, recipe, loss curve, provenance) and the files (the
``.pyth``, a JSON copy of its record and a PNG of the loss, never overwritten). What is pretrained
comes from the adapter, through the registry: its factory's ``pretext()`` names the network, the
per-patch targets and the file layout (:class:`Pretext`), so the harness imports no adapter. The
shipped transformers' pretext is baselines/backbone.py (per-patch depth from RGB); no val or test
window is read.
"""
from __future__ import annotations

import bisect
import io
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from benchmark.atomic import atomic_write_bytes, atomic_write_json, refuse_overwrite
from benchmark.constants import VIEWS
from benchmark.data.format import Dataset
from benchmark.data.loader import WindowDataset
from benchmark.data.splits import CORPUS_SUBSET, Split, whole_dataset_split
from benchmark.errors import BenchmarkError
from benchmark.train.augment import ColorAugment
from benchmark.train.module import parameter_groups, warmup_cosine

#: The subset the pretext reads: the one every benchmark training already learns from.
SUBSET = "train"
#: Steps per point of the recorded loss curve (and the PNG).
LOSS_EVERY = 50


class Pretext(Protocol):
    """What an adapter factory's ``pretext()`` returns: the network to pretrain and how its file is written.

    ``network(image_size=, size=)`` returns a module with ``features(rgb [B, 1, T, 3, H, W]) -> [B, 1, T,
    N, dim]`` and ``cfg.dim`` / ``cfg.patch``; ``targets(depth, patch)`` the per-token regression target
    ``[B, 1, T, N, 1]``; ``state(network)`` the tensors the file keeps, under the names the adapter's
    loader reads; ``format`` the tag stored beside them; ``attention`` the recipe's name for the network.
    """

    attention: str
    format: str
    description: str

    def network(self, *, image_size: int, size: str) -> nn.Module: ...

    def targets(self, depth: Tensor, patch: int) -> Tensor: ...

    def state(self, network: nn.Module) -> dict[str, Tensor]: ...


@dataclass(frozen=True, kw_only=True)
class PretextConfig:
    """The pretraining recipe: AdamW with the ``cpu`` protocol's warm-up + cosine schedule;
    ``attention`` names the network (the pretext's)."""

    steps: int = 2400
    batch: int = 16
    lr: float = 1.0e-3
    weight_decay: float = 0.05
    warmup_fraction: float = 0.05
    seed: int = 0
    size: str = "cpu"
    image_size: int = 64
    attention: str = "divided"
    #: The fraction of clips whose RGB channels are permuted (``benchmark.train.augment``; 0: none,
    #: as the shipped files were made), so the depth features cannot lean on the scenes' colours.
    shuffle: float = 0.0


class ClipSampler:
    """Random (window, view) pairs of one or more pools (a dataset's subset each), one view of a
    window per clip, drawn with replacement from a seeded generator, so a pretraining is
    reproducible; with one pool the draws are those of the shipped files."""

    def __init__(self, pools: Sequence[tuple[Dataset, Split, str]], *, seed: int) -> None:
        self.rgb = [[WindowDataset(d, split, subset, views=[v], modality="rgb") for v in VIEWS]
                    for d, split, subset in pools]
        self.depth = [[WindowDataset(d, split, subset, views=[v], modality="depth") for v in VIEWS]
                      for d, split, subset in pools]
        sizes = [len(views[0]) for views in self.rgb]
        for (d, _, subset), n in zip(pools, sizes):
            if not n:
                raise BenchmarkError(f"subset {subset!r} of {d.path} has no windows to pretrain on")
        self.sizes = sizes
        self._starts = list(itertools.accumulate(sizes, initial=0))
        self.generator = torch.Generator().manual_seed(seed)

    def __len__(self) -> int:
        return self._starts[-1]

    def clip(self, window: int, view: int) -> tuple[Tensor, Tensor]:
        """RGB and depth of pooled window ``window`` (pools in order) seen from ``VIEWS[view]``."""
        pool = bisect.bisect_right(self._starts, window) - 1
        i = window - self._starts[pool]
        return self.rgb[pool][view].frames(i), self.depth[pool][view].frames(i)

    def batch(self, size: int) -> tuple[Tensor, Tensor]:
        """``(rgb [B, 1, T, 3, H, W], depth [B, 1, T, 1, H, W])``."""
        windows = torch.randint(len(self), (size,), generator=self.generator).tolist()
        views = torch.randint(len(VIEWS), (size,), generator=self.generator).tolist()
        rgb, depth = zip(*(self.clip(i, v) for i, v in zip(windows, views)))
        return torch.stack(rgb), torch.stack(depth)


def generator_seed(dataset: Dataset) -> int | None:
    """The simulator seed a dataset was generated with (None for an imported one)."""
    return (dataset.meta.get("generator") or {}).get("seed")


def check_corpus(corpus: Dataset, dataset: Dataset) -> None:
    """A corpus made with ``dataset``'s generator seed holds ``dataset``'s own scenes (each is fixed by
    (seed, index)), its test scenes included: the pretext would see what the benchmark holds out.
    Two imported datasets (no seed) are told apart by name only."""
    seed = generator_seed(corpus)
    if corpus.name == dataset.name or (seed is not None and seed == generator_seed(dataset)):
        raise BenchmarkError(
            f"pretrain.corpus {corpus.path} ({corpus.name!r}, generator seed {seed}) would repeat the scenes of "
            f"data={dataset.name}, its held-out ones included; name a corpus generated with another seed, e.g. "
            f"pretrain.corpus=synth_pretrain (`copilot-bench generate data=synth_pretrain`)")


def pretrain(sampler: ClipSampler, cfg: PretextConfig, pretext: Pretext, *,
             progress: bool = True) -> tuple[nn.Module, list[float]]:
    """Train the pretext's network to regress its per-patch targets from RGB; returns it and every step's loss."""
    from tqdm import tqdm

    torch.manual_seed(cfg.seed)
    model = pretext.network(image_size=cfg.image_size, size=cfg.size)
    readout = nn.Linear(model.cfg.dim, 1)
    params = parameter_groups(nn.ModuleList([model, readout]), weight_decay=cfg.weight_decay, decay_all=True)
    opt = torch.optim.AdamW(params, lr=cfg.lr)
    warmup = min(int(cfg.warmup_fraction * cfg.steps), cfg.steps - 1)
    schedule = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: warmup_cosine(s, warmup, cfg.steps))
    recolour = ColorAugment(shuffle=cfg.shuffle)   # off at 0: draws nothing, so the shipped files re-make
    model.train()
    losses: list[float] = []
    bar = tqdm(range(cfg.steps), desc="pretrain", unit="step", disable=not progress)
    for step in bar:
        rgb, depth = sampler.batch(cfg.batch)
        if recolour.active:
            rgb = recolour(rgb, sampler.generator)
        loss = F.mse_loss(readout(model.features(rgb)), pretext.targets(depth, model.cfg.patch))
        if not math.isfinite(loss.item()):
            raise BenchmarkError(f"pretraining diverged at step {step}: loss {loss.item()}; "
                                 f"try a lower pretrain.lr than {cfg.lr}")
        opt.zero_grad()
        loss.backward()
        opt.step()
        schedule.step()
        losses.append(loss.item())
        if step % LOSS_EVERY == 0:
            bar.set_postfix(mse=f"{sum(losses[-LOSS_EVERY:]) / len(losses[-LOSS_EVERY:]):.3f}")
    return model, losses


def curve(losses: list[float], every: int = LOSS_EVERY) -> list[float]:
    """The mean loss of each run of ``every`` steps (what the record and the PNG keep)."""
    return [round(sum(chunk) / len(chunk), 5) for chunk in (losses[i:i + every] for i in range(0, len(losses), every))]


def plot(points: list[float], every: int, path: Path, title: str) -> None:
    from benchmark.results.plots import plt, save_png  # plots chooses the headless backend first

    fig, ax = plt.subplots(figsize=(5, 3.2), dpi=120)
    ax.plot([every * (i + 0.5) for i in range(len(points))], points)
    ax.set(xlabel="step", ylabel=f"depth MSE (mean of {every} steps)")
    ax.set_title(title, fontsize=8)   # a long file name stays inside the figure
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_png(fig, path)


def save(path: Path, state: dict[str, Tensor], record: dict[str, Any]) -> None:
    """``{"model_state": {"model.<name>": tensor}, "copilot_bench": record}``: TimeSformer's ``.pyth``
    layout, which ``torch.load(weights_only=True)`` reads whole."""
    buffer = io.BytesIO()
    torch.save({"model_state": {f"model.{k}": v.contiguous() for k, v in state.items()}, "copilot_bench": record},
               buffer)
    atomic_write_bytes(path, buffer.getvalue())


def pretrain_backbone(pretext: Pretext, cfg: PretextConfig, *, dataset: Dataset, split: Split,
                      corpus: Dataset | None, out: Path) -> dict[str, Any]:
    """Pretrain on ``dataset``'s training subset (pooled with every window of ``corpus``) and write
    ``out`` with its record, a JSON copy and a PNG beside it; returns the record. ``out`` and its two
    companions are refused before any work when one exists. The recipe's ranges are checked where
    every setting is (``benchmark.validation``, ``pretrain.*``)."""
    for path in (out, out.with_suffix(".json"), out.with_suffix(".png")):
        refuse_overwrite(path, hint="pass out= elsewhere or delete it first")
    pools = [(dataset, split, SUBSET)]
    if corpus is not None:
        check_corpus(corpus, dataset)
        pools.append((corpus, whole_dataset_split(corpus), CORPUS_SUBSET))
    sampler = ClipSampler(pools, seed=cfg.seed)
    started = time.perf_counter()
    model, losses = pretrain(sampler, cfg, pretext)
    from benchmark.results.provenance import provenance

    record = {
        "format": pretext.format, "pretext": pretext.description,
        "recipe": asdict(cfg), "size_options": asdict(model.cfg),
        "data": {"dataset": dataset.name, "dataset_sha256": dataset.dataset_sha256, "split_sha256": split.sha256,
                 "subset": SUBSET, "windows": sampler.sizes[0], "views": list(VIEWS),
                 **({"corpus": {"dataset": corpus.name, "dataset_sha256": corpus.dataset_sha256,
                                "seed": generator_seed(corpus), "subset": CORPUS_SUBSET,
                                "windows": sampler.sizes[1]}} if corpus is not None else {})},
        "loss_every": LOSS_EVERY, "loss_curve": curve(losses), "final_mse": curve(losses[-LOSS_EVERY:])[0],
        "wall_s": round(time.perf_counter() - started, 1), "provenance": provenance(),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    save(out, pretext.state(model), record)
    atomic_write_json(out.with_suffix(".json"), record)
    plot(record["loss_curve"], LOSS_EVERY, out.with_suffix(".png"),
         f"{out.stem}: {cfg.steps} steps x {cfg.batch} clips")
    return record
