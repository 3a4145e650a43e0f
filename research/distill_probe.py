"""Is geometry what the RGB transformers cannot learn from scratch? A controlled probe on ``val``.

Under ``protocol=cpu`` every RGB transformer plateaus near val col AUROC 0.79 whatever its
capacity, learning rate or budget (docs/protocol.md), while the same architecture on depth
reaches 0.92 and Time2Col (a CNN) on RGB 0.92. This probe trains one adapter twice in one process
with the protocol's optimiser, schedule, loss weights and budget: once from scratch (the control)
and once after a short pretraining of the same backbone to regress the depth of every patch from
RGB on the *training* subset (a linear read-out of each token, dropped afterwards). Both arms are
then scored on the whole ``val`` subset; no test subset is read. It is a diagnostic, not a
protocol: a depth-pretrained RGB model has seen depth labels in training.

    .venv/bin/python research/distill_probe.py --model copilot_3d_st --views root --pretrain-steps 600

The report goes to ``--out`` (leaderboards/synth_small/cpu/recipe/ by default).
"""
from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
from sklearn.metrics import roc_auc_score  # noqa: E402
from torch.utils.data import DataLoader, RandomSampler  # noqa: E402

from baselines.backbone import depth_targets  # noqa: E402
from benchmark.conf import compose_option, default_path  # noqa: E402
from benchmark.data.format import open_dataset  # noqa: E402
from benchmark.data.loader import WindowDataset  # noqa: E402
from benchmark.data.splits import split_for_dataset  # noqa: E402
from benchmark.registry import build_adapter  # noqa: E402
from benchmark.results.publish import board_folder  # noqa: E402
from benchmark.train.losses import LossWeights, collision_loss  # noqa: E402
from benchmark.train.module import parameter_groups, warmup_cosine  # noqa: E402

ARMS = ("scratch", "depth_pretrained")


@dataclass(frozen=True)
class Recipe:
    """The settings of ``protocol=cpu`` that both arms share, read from the shipped config."""

    steps: int
    batch: int
    lr: float
    weight_decay: float
    warmup_fraction: float
    weights: LossWeights

    @classmethod
    def cpu(cls) -> Recipe:
        p = compose_option("protocol", "cpu")
        return cls(steps=int(p["max_epochs"]) * int(p["limit_train_batches"]), batch=int(p["batch_size"]),
                   lr=float(p["optimizer"]["lr"]), weight_decay=float(p["optimizer"]["weight_decay"]),
                   warmup_fraction=float(p["scheduler"]["warmup_fraction"]), weights=LossWeights(**p["loss_weights"]))

    def optimizer(self, params: Any, steps: int) -> tuple[torch.optim.Optimizer, torch.optim.lr_scheduler.LambdaLR]:
        """AdamW with the protocol's warm-up + cosine schedule over ``steps``."""
        opt = torch.optim.AdamW(params, lr=self.lr)
        warmup = min(int(self.warmup_fraction * steps), steps - 1)
        return opt, torch.optim.lr_scheduler.LambdaLR(opt, lambda step: warmup_cosine(step, warmup, steps))

    def sampler(self, n: int, steps: int, seed: int) -> RandomSampler:
        return RandomSampler(range(n), replacement=True, num_samples=steps * self.batch,
                             generator=torch.Generator().manual_seed(seed))


def step(opt: torch.optim.Optimizer, scheduler: torch.optim.lr_scheduler.LambdaLR, loss: torch.Tensor) -> None:
    opt.zero_grad()
    loss.backward()
    opt.step()
    scheduler.step()


def pretrain(adapter: torch.nn.Module, rgb: WindowDataset, depth: WindowDataset, recipe: Recipe, steps: int,
             seed: int) -> float:
    """Regress each patch's mean standardised depth from its token; returns the last 50 steps' MSE."""
    readout = torch.nn.Linear(adapter.cfg.dim, 1)
    params = parameter_groups(torch.nn.ModuleList([adapter, readout]), weight_decay=recipe.weight_decay, decay_all=True)
    opt, scheduler = recipe.optimizer(params, steps)
    losses = []
    for idx in DataLoader(range(len(rgb)), batch_size=recipe.batch, sampler=recipe.sampler(len(rgb), steps, seed)):
        frames = torch.stack([rgb.frames(int(i)) for i in idx])
        target = depth_targets(torch.stack([depth.frames(int(i)) for i in idx]), adapter.cfg.patch)
        loss = F.mse_loss(readout(adapter.features(frames)), target)
        step(opt, scheduler, loss)
        losses.append(loss.item())
    return float(np.mean(losses[-50:]))


def finetune(adapter: torch.nn.Module, train: WindowDataset, recipe: Recipe, seed: int) -> None:
    opt, scheduler = recipe.optimizer(parameter_groups(adapter, weight_decay=recipe.weight_decay, decay_all=True),
                                      recipe.steps)
    adapter.train()
    for batch in DataLoader(train, batch_size=recipe.batch, sampler=recipe.sampler(len(train), recipe.steps, seed)):
        step(opt, scheduler, collision_loss(adapter(batch["frames"]), batch, recipe.weights).total)


@torch.no_grad()
def val_auroc(adapter: torch.nn.Module, val: WindowDataset) -> dict[str, float]:
    adapter.eval()
    probs, cols = [], []
    for batch in DataLoader(val, batch_size=32):
        probs.append(torch.sigmoid(adapter(batch["frames"]).col_logit))
        cols.append(batch["col"])
    p, y = torch.cat(probs).numpy(), torch.cat(cols).numpy()
    return {"val_col_auroc": round(float(roc_auc_score(y, p)), 4),
            "val_col_acc": round(float(((p >= 0.5) == y).mean()), 4)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="copilot_3d_st")
    parser.add_argument("--views", default="root")
    parser.add_argument("--data", default="data/synth_small")
    parser.add_argument("--pretrain-steps", type=int, default=600)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--arms", nargs="+", choices=ARMS, default=list(ARMS),
                        help="which arms to train (the control is the costly half for a large model)")
    parser.add_argument("--out", type=Path,
                        default=board_folder(default_path("leaderboards"), "synth_small", "cpu") / "recipe",
                        help="folder of the JSON report (distill_probe__<model>-<views>__<steps>.json)")
    args = parser.parse_args()
    if args.pretrain_steps < 1:
        parser.error(f"--pretrain-steps must be at least 1, got {args.pretrain_steps}")
    dataset = open_dataset(args.data)
    split = split_for_dataset(dataset)
    sets = {name: WindowDataset(dataset, split, subset, views=args.views, modality=modality)
            for name, subset, modality in (("train", "train", "rgb"), ("train_depth", "train", "depth"),
                                           ("val", "val", "rgb"))}
    recipe = Recipe.cpu()
    report = {"model": args.model, "arms": args.arms, "views": args.views, "pretrain_steps": args.pretrain_steps,
              "seed": args.seed}
    for arm in args.arms:
        torch.manual_seed(args.seed)
        adapter = build_adapter(args.model, views=args.views, modality="rgb", map=True, image_size=64, size="cpu")
        started = time.perf_counter()
        if arm == "depth_pretrained":
            report["pretrain_mse_last50"] = round(pretrain(adapter, sets["train"], sets["train_depth"], recipe,
                                                           args.pretrain_steps, args.seed), 4)
        finetune(adapter, sets["train"], recipe, args.seed)
        report[arm] = {**val_auroc(adapter, sets["val"]), "wall_s": round(time.perf_counter() - started, 1)}
        print(json.dumps(report), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"distill_probe__{args.model}-{args.views}__{args.pretrain_steps}.json").write_text(
        json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
