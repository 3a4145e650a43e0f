"""Is geometry what the RGB transformers cannot learn from scratch? A controlled probe on ``val``.

Under ``protocol=cpu`` every RGB transformer plateaus near val col AUROC 0.79 whatever its
capacity, learning rate or budget (docs/protocol.md), while the same architecture on depth
reaches 0.92 and Time2Col (a CNN) on RGB 0.92. This probe trains one adapter twice in one process
with the protocol's optimiser, schedule, loss weights and budget: once from scratch (the control)
and once after a short pretraining of the same backbone to regress the depth of every patch from
RGB on the *training* subset (a linear read-out of each token, dropped afterwards). Both arms are
then scored on the whole ``val`` subset; no test subset is read. It is a diagnostic, not a
protocol: a depth-pretrained RGB model has seen depth labels in training.

    .venv/bin/python scripts/distill_probe.py --model copilot_3d_st --views root --pretrain-steps 600

The report goes to ``--out`` (leaderboards/synth_small/cpu/recipe/ by default).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
from einops import rearrange  # noqa: E402
from sklearn.metrics import roc_auc_score  # noqa: E402
from torch.utils.data import DataLoader, RandomSampler  # noqa: E402

from baselines.common import standardize  # noqa: E402
from benchmark.data.format import open_dataset  # noqa: E402
from benchmark.data.loader import WindowDataset  # noqa: E402
from benchmark.data.splits import split_for_dataset  # noqa: E402
from benchmark.registry import build_adapter  # noqa: E402
from benchmark.train.losses import LossWeights, collision_loss  # noqa: E402
from benchmark.train.module import parameter_groups  # noqa: E402

#: protocol=cpu (benchmark/conf/protocol/cpu.yaml): 6 epochs x 100 batches of 8, AdamW 1e-3, wd 0.05,
#: 5 % warm-up then cosine, col term x 5.
STEPS, BATCH, LR, WD, WARMUP = 600, 8, 1e-3, 0.05, 0.05
WEIGHTS = LossWeights(col=5.0, joint=1.0, map=1.0)
ARMS = ("scratch", "depth_pretrained")


def schedule(step: int, total: int) -> float:
    warm = int(WARMUP * total)
    return (step + 1) / warm if step < warm else 0.5 * (1 + math.cos(math.pi * (step - warm) / max(total - warm, 1)))


def batches(dataset: WindowDataset, steps: int, seed: int) -> DataLoader:
    sampler = RandomSampler(dataset, replacement=True, num_samples=steps * BATCH,
                            generator=torch.Generator().manual_seed(seed))
    return DataLoader(dataset, batch_size=BATCH, sampler=sampler)


def tokens(adapter: torch.nn.Module, frames: torch.Tensor) -> torch.Tensor:
    """The backbone's output tokens ``[B, V, T, N, D]`` (the adapter's forward up to pooling)."""
    x = adapter.embed(standardize(frames, adapter.modality))
    for block in adapter.blocks:
        x = block(x)
    return adapter.norm(x)


def pretrain(adapter: torch.nn.Module, rgb: WindowDataset, depth: WindowDataset, steps: int, seed: int) -> float:
    """Regress each patch's mean standardised depth from its token; returns the last 50 steps' MSE."""
    readout = torch.nn.Linear(adapter.cfg.dim, 1)
    params = [*adapter.parameters(), *readout.parameters()]
    opt = torch.optim.AdamW(params, lr=LR, weight_decay=WD)
    p = adapter.cfg.patch
    losses = []
    for step, idx in enumerate(DataLoader(range(len(rgb)), batch_size=BATCH, sampler=RandomSampler(
            range(len(rgb)), replacement=True, num_samples=steps * BATCH, generator=torch.Generator().manual_seed(seed)))):
        frames = torch.stack([rgb.frames(int(i)) for i in idx])
        target = standardize(torch.stack([depth.frames(int(i)) for i in idx]), "depth")
        target = rearrange(F.avg_pool2d(target.flatten(0, 2), p), "(b v t) 1 gh gw -> b v t (gh gw) 1",
                           b=len(idx), v=frames.shape[1])
        for group in opt.param_groups:
            group["lr"] = LR * schedule(step, steps)
        loss = F.mse_loss(readout(tokens(adapter, frames)), target)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return float(np.mean(losses[-50:]))


def finetune(adapter: torch.nn.Module, train: WindowDataset, seed: int) -> None:
    opt = torch.optim.AdamW(parameter_groups(adapter, weight_decay=WD, decay_all=True), lr=LR)
    adapter.train()
    for step, batch in enumerate(batches(train, STEPS, seed)):
        for group in opt.param_groups:
            group["lr"] = LR * schedule(step, STEPS)
        loss = collision_loss(adapter(batch["frames"]), batch, WEIGHTS).total
        opt.zero_grad()
        loss.backward()
        opt.step()


@torch.no_grad()
def val_auroc(adapter: torch.nn.Module, val: WindowDataset) -> dict[str, float]:
    adapter.eval()
    probs, cols = [], []
    for batch in DataLoader(val, batch_size=32):
        probs.append(torch.sigmoid(adapter(batch["frames"]).col_logit))
        cols.append(batch["col"])
    p, y = torch.cat(probs).numpy(), torch.cat(cols).numpy()
    return {"val_col_auroc": round(float(roc_auc_score(y, p)), 4), "val_col_acc": round(float(((p >= 0.5) == y).mean()), 4)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="copilot_3d_st")
    parser.add_argument("--views", default="root")
    parser.add_argument("--data", default="data/synth_small")
    parser.add_argument("--pretrain-steps", type=int, default=600)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--arms", nargs="+", choices=ARMS, default=list(ARMS),
                        help="which arms to train (the control is the costly half for a large model)")
    parser.add_argument("--out", type=Path, default=Path("leaderboards/synth_small/cpu/recipe"),
                        help="folder of the JSON report (distill_probe__<model>-<views>__<steps>.json)")
    args = parser.parse_args()
    if args.pretrain_steps < 1:
        parser.error(f"--pretrain-steps must be at least 1, got {args.pretrain_steps}")
    dataset = open_dataset(args.data)
    split = split_for_dataset(dataset)
    sets = {name: WindowDataset(dataset, split, subset, views=args.views, modality=modality)
            for name, subset, modality in (("train", "train", "rgb"), ("train_depth", "train", "depth"),
                                           ("val", "val", "rgb"))}
    report = {"model": args.model, "arms": args.arms, "views": args.views, "pretrain_steps": args.pretrain_steps, "seed": args.seed}
    for arm in args.arms:
        torch.manual_seed(args.seed)
        adapter = build_adapter(args.model, views=args.views, modality="rgb", map=True, image_size=64, size="cpu")
        started = time.perf_counter()
        if arm == "depth_pretrained":
            report["pretrain_mse_last50"] = round(pretrain(adapter, sets["train"], sets["train_depth"],
                                                           args.pretrain_steps, args.seed), 4)
        finetune(adapter, sets["train"], args.seed)
        report[arm] = {**val_auroc(adapter, sets["val"]), "wall_s": round(time.perf_counter() - started, 1)}
        print(json.dumps(report), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"distill_probe__{args.model}-{args.views}__{args.pretrain_steps}.json").write_text(
        json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
