"""The LightningModule: an adapter, the DESIGN §2 loss, the protocol's optimiser and schedule.

The harness owns losses and activations; the adapter owns only its network, so any
registered adapter trains here unchanged.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import lightning as L
import torch
from torch import nn

from benchmark.contract import AdapterOutput, validate_output
from benchmark.errors import BenchmarkError
from benchmark.train.losses import collision_loss

OPTIMIZERS = ("adamw", "sgd")
SCHEDULERS = ("constant", "cosine", "multistep")


class CollisionModule(L.LightningModule):
    def __init__(self, *, adapter: nn.Module, adapter_name: str, optimizer: Mapping[str, Any],
                 scheduler: Mapping[str, Any], image_size: int) -> None:
        super().__init__()
        self.adapter = adapter
        self.adapter_name = adapter_name
        self.optimizer_cfg = dict(optimizer)
        self.scheduler_cfg = dict(scheduler)
        self.image_size = image_size
        self._validated = False
        check_optim_names(self.optimizer_cfg, self.scheduler_cfg)

    def forward(self, frames: torch.Tensor) -> AdapterOutput:
        return self.adapter(frames)

    def _step(self, batch: dict[str, Any], stage: str) -> torch.Tensor:
        frames = batch["frames"]
        out = self.adapter(frames)
        if not self._validated:
            # The first batch is checked once: a wrong adapter fails with its name, not deep in a loss.
            validate_output(out, adapter_name=self.adapter_name, batch_size=frames.shape[0],
                            num_views=frames.shape[1], num_frames=frames.shape[2],
                            image_size=self.image_size, expects_map=bool(self.adapter.predicts_map))
            self._validated = True
        terms = collision_loss(out, batch)
        if not torch.isfinite(terms.total):
            raise BenchmarkError(f"adapter {self.adapter_name!r}: {stage} loss became {terms.total.item()} "
                                 f"(col {terms.col.item():.4g}, joint {terms.joint.item():.4g}); lower the learning rate")
        batch_size = frames.shape[0]
        self.log(f"{stage}/loss", terms.total, prog_bar=True, batch_size=batch_size, sync_dist=stage != "train")
        self.log(f"{stage}/col", terms.col, batch_size=batch_size, sync_dist=stage != "train")
        self.log(f"{stage}/joint", terms.joint, batch_size=batch_size, sync_dist=stage != "train")
        if terms.map is not None:
            self.log(f"{stage}/map", terms.map, batch_size=batch_size, sync_dist=stage != "train")
        return terms.total

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        return self._step(batch, "val")

    def configure_optimizers(self) -> Any:
        opt = self.optimizer_cfg
        params = [p for p in self.adapter.parameters() if p.requires_grad]
        if opt["name"] == "sgd":
            optimizer = torch.optim.SGD(params, lr=opt["lr"], momentum=opt.get("momentum", 0.0),
                                        weight_decay=opt.get("weight_decay", 0.0))
        else:
            optimizer = torch.optim.AdamW(params, lr=opt["lr"], weight_decay=opt.get("weight_decay", 0.0))
        sched = self.scheduler_cfg
        if sched["name"] == "constant":
            return optimizer
        if sched["name"] == "multistep":
            scheduler = torch.optim.lr_scheduler.MultiStepLR(optimizer, milestones=list(sched["milestones"]),
                                                             gamma=sched.get("gamma", 0.1))
            return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "epoch"}}
        total = max(int(self.trainer.estimated_stepping_batches), 1)
        warmup = min(int(sched.get("warmup_fraction", 0.0) * total), total - 1)
        scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: _warmup_cosine(step, warmup, total))
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}


def _warmup_cosine(step: int, warmup: int, total: int) -> float:
    import math

    if step < warmup:
        return (step + 1) / warmup
    progress = min((step - warmup) / max(total - warmup, 1), 1.0)
    return 0.5 * (1.0 + math.cos(math.pi * progress))


def check_optim_names(optimizer: Mapping[str, Any], scheduler: Mapping[str, Any]) -> None:
    from benchmark.errors import unknown_name

    if optimizer.get("name") not in OPTIMIZERS:
        raise unknown_name("optimizer", optimizer.get("name"), OPTIMIZERS)
    if scheduler.get("name") not in SCHEDULERS:
        raise unknown_name("scheduler", scheduler.get("name"), SCHEDULERS)
