"""Pretrain the backbone that ``protocol=cpu``'s transformers start from (baselines/backbone.py).

A divided (or joint) space-time TimeSformer at ``size=cpu`` learns to regress every patch's depth from RGB on
single-view clips of synth_small's *training* subset (no val or test window is read), then is saved
in TimeSformer's file layout with its provenance (dataset and split hashes, recipe, git revision,
loss curve) under the file's ``copilot_bench`` key, a JSON copy of that record and a PNG of the
loss beside it (``--attention joint``: TimeSformer's joint space-time block instead). ``--corpus``
adds every window of a pretraining corpus generated with another seed (``copilot-bench generate
data=synth_pretrain``: 120 scenes that are none of the benchmark's), so the depth features see more
rooms than the 31 training scenes:

    .venv/bin/python scripts/pretrain_backbone.py --data data/synth_small [--corpus data/synth_pretrain]

An existing file is never overwritten (``--out`` elsewhere, or delete it first).
"""
from __future__ import annotations

import argparse
import bisect
import io
import itertools
import math
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
from torch import Tensor, nn  # noqa: E402
from tqdm import tqdm  # noqa: E402

from baselines.backbone import BACKBONES, FORMAT, PretextNetwork, depth_targets, timesformer_state  # noqa: E402
from baselines.common import SHIPPED_FILES  # noqa: E402
from benchmark.atomic import atomic_write_bytes, atomic_write_json, refuse_overwrite  # noqa: E402
from benchmark.constants import VIEWS  # noqa: E402
from benchmark.data.format import Dataset, open_dataset  # noqa: E402
from benchmark.data.loader import WindowDataset  # noqa: E402
from benchmark.data.splits import CORPUS_SUBSET, Split, split_for_dataset, whole_dataset_split  # noqa: E402
from benchmark.errors import BenchmarkError  # noqa: E402
from benchmark.results.provenance import provenance  # noqa: E402
from benchmark.train.augment import ColorAugment  # noqa: E402
from benchmark.train.module import parameter_groups, warmup_cosine  # noqa: E402

#: The subset the pretext reads: the one every benchmark training already learns from.
SUBSET = "train"


@dataclass(frozen=True, kw_only=True)
class PretextConfig:
    """The pretraining recipe: AdamW with the ``cpu`` protocol's warm-up + cosine schedule;
    ``attention`` names the network (``BACKBONES``: the shipped file is ``divided``)."""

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
        self.rgb = [[WindowDataset(d, split, subset, views=[v], modality="rgb") for v in VIEWS] for d, split, subset in pools]
        self.depth = [[WindowDataset(d, split, subset, views=[v], modality="depth") for v in VIEWS] for d, split, subset in pools]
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
            f"--corpus {corpus.path} ({corpus.name!r}, generator seed {seed}) would repeat the scenes of --data "
            f"{dataset.name!r}, its held-out ones included; pass a corpus generated with another seed, e.g. "
            f"`copilot-bench generate data=synth_pretrain`")


def pretrain(sampler: ClipSampler, cfg: PretextConfig, *, progress: bool = True) -> tuple[PretextNetwork, list[float]]:
    """Train ``cfg.attention``'s network to regress patch depth from RGB; returns it and every step's loss."""
    torch.manual_seed(cfg.seed)
    model = BACKBONES[cfg.attention](image_size=cfg.image_size, size=cfg.size)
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
        loss = F.mse_loss(readout(model.features(rgb)), depth_targets(depth, model.cfg.patch))
        if not math.isfinite(loss.item()):
            raise BenchmarkError(f"pretraining diverged at step {step}: loss {loss.item()}; try a lower --lr than {cfg.lr}")
        opt.zero_grad()
        loss.backward()
        opt.step()
        schedule.step()
        losses.append(loss.item())
        if step % 50 == 0:
            bar.set_postfix(mse=f"{sum(losses[-50:]) / len(losses[-50:]):.3f}")
    return model, losses


def curve(losses: list[float], every: int = 50) -> list[float]:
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


def save(path: Path, model: PretextNetwork, record: dict[str, Any]) -> None:
    """``{"model_state": {"model.<name>": tensor}, "copilot_bench": record}``: TimeSformer's ``.pyth``
    layout, which ``torch.load(weights_only=True)`` reads whole."""
    buffer = io.BytesIO()
    state = {f"model.{k}": v.contiguous() for k, v in timesformer_state(model).items()}
    torch.save({"model_state": state, "copilot_bench": record}, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    defaults = PretextConfig()
    parser.add_argument("--data", type=Path, default=Path("data/synth_small"))
    parser.add_argument("--corpus", type=Path, default=None,
                        help="a pretraining corpus (another generator seed) whose every window joins the pool")
    parser.add_argument("--steps", type=int, default=defaults.steps)
    parser.add_argument("--batch", type=int, default=defaults.batch)
    parser.add_argument("--lr", type=float, default=defaults.lr)
    parser.add_argument("--seed", type=int, default=defaults.seed)
    parser.add_argument("--attention", choices=sorted(BACKBONES), default=defaults.attention,
                        help="divided space-time (the shipped file) or joint space-time attention")
    parser.add_argument("--shuffle", type=float, default=defaults.shuffle,
                        help="fraction of clips whose RGB channels are permuted (default 0: none)")
    parser.add_argument("--out", type=Path, default=None,
                        help="the .pyth to write (never overwritten); default: the shipped file of --attention")
    args = parser.parse_args()
    args.out = args.out or SHIPPED_FILES[args.attention]
    for name in ("steps", "batch"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1, got {getattr(args, name)}")
    if not args.lr > 0:
        parser.error(f"--lr must be > 0, got {args.lr}")
    if not 0 <= args.shuffle <= 1:
        parser.error(f"--shuffle must lie in [0, 1], got {args.shuffle}")
    try:
        refuse_overwrite(args.out, hint="pass --out elsewhere or delete it first")
        dataset = open_dataset(args.data)
        split = split_for_dataset(dataset)
        cfg = PretextConfig(steps=args.steps, batch=args.batch, lr=args.lr, seed=args.seed, attention=args.attention,
                           shuffle=args.shuffle)
        pools = [(dataset, split, SUBSET)]
        if args.corpus is not None:
            corpus = open_dataset(args.corpus)
            check_corpus(corpus, dataset)
            pools.append((corpus, whole_dataset_split(corpus), CORPUS_SUBSET))
        sampler = ClipSampler(pools, seed=cfg.seed)
    except BenchmarkError as exc:
        parser.exit(2, f"error: {exc}\n")
    started = time.perf_counter()
    model, losses = pretrain(sampler, cfg)
    every = 50
    record = {
        "format": FORMAT, "pretext": "per-patch mean standardised depth from RGB, MSE, linear read-out dropped",
        "recipe": asdict(cfg), "size_options": asdict(model.cfg),
        "data": {"dataset": dataset.name, "dataset_sha256": dataset.dataset_sha256, "split_sha256": split.sha256,
                 "subset": SUBSET, "windows": sampler.sizes[0], "views": list(VIEWS),
                 **({"corpus": {"dataset": corpus.name, "dataset_sha256": corpus.dataset_sha256,
                                "seed": generator_seed(corpus), "subset": CORPUS_SUBSET,
                                "windows": sampler.sizes[1]}} if args.corpus is not None else {})},
        "loss_every": every, "loss_curve": curve(losses, every), "final_mse": curve(losses[-every:], every)[0],
        "wall_s": round(time.perf_counter() - started, 1), "provenance": provenance(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save(args.out, model, record)
    atomic_write_json(args.out.with_suffix(".json"), record)
    plot(record["loss_curve"], every, args.out.with_suffix(".png"),
         f"{args.out.stem}: {cfg.steps} steps x {cfg.batch} clips")
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB), final depth MSE {record['final_mse']}, "
          f"{record['wall_s']} s", flush=True)


if __name__ == "__main__":
    main()
