"""The LightningModule: an adapter, the docs/spec.md §2 loss, the protocol's optimiser and schedule.

The harness owns losses and activations; the adapter owns only its network, so any
registered adapter trains here unchanged.
"""
from __future__ import annotations

import hashlib
from collections.abc import Collection, Mapping
from typing import Any

import lightning as L
import numpy as np
import torch
from torch import nn

from benchmark.contract import AdapterOutput, validate_output
from benchmark.errors import BenchmarkError
from benchmark.train.augment import ColorAugment
from benchmark.train.losses import LossWeights, collision_loss

OPTIMIZERS = ("adamw", "sgd")
SCHEDULERS = ("constant", "cosine", "multistep")
#: What each epoch's validation logs besides the loss terms (computed on the whole val pass).
VAL_METRICS = {"val/col_auroc": "col_auroc", "val/col_acc": "col_acc", "val/f1@4": "f1@4"}
#: Parameters that never get weight decay: biases, norm scales and the learned embeddings.
NO_DECAY_MARKERS = ("pos_",)


class CollisionModule(L.LightningModule):
    def __init__(self, *, adapter: nn.Module, adapter_name: str, optimizer: Mapping[str, Any],
                 scheduler: Mapping[str, Any], image_size: int,
                 loss_weights: Mapping[str, float] | None = None, loaded: Collection[str] = (),
                 augment: Mapping[str, float] | None = None) -> None:
        super().__init__()
        self.adapter = adapter
        #: The adapter's tensors its init file gave it (``optimizer.init_lr_scale`` scales their lr).
        self.loaded = frozenset(loaded)
        self.adapter_name = adapter_name
        self.optimizer_cfg = dict(optimizer)
        self.scheduler_cfg = dict(scheduler)
        self.image_size = image_size
        self.loss_weights = LossWeights(**dict(loss_weights or {}))
        #: Recolours training clips only (the protocol's ``augment``; off when absent).
        self.augment = ColorAugment.from_config(augment)
        self._val_outputs: list[dict[str, torch.Tensor]] = []
        check_optim_names(self.optimizer_cfg, self.scheduler_cfg)

    def forward(self, frames: torch.Tensor) -> AdapterOutput:
        return self.adapter(frames)

    def _step(self, batch: dict[str, Any], stage: str) -> tuple[torch.Tensor, AdapterOutput]:
        frames = batch["frames"]
        out = self.adapter(frames)
        # Every batch is checked, as evaluation checks every batch (0.2 % of predict's time,
        # docs/protocol.md "Evaluation speed"): a wrong shape or a NaN in a later batch — a map of a
        # window the loss never reads, the last short batch — is one line naming the adapter.
        validate_output(out, adapter_name=self.adapter_name, batch_size=frames.shape[0],
                        num_views=frames.shape[1], num_frames=frames.shape[2],
                        image_size=self.image_size, expects_map=bool(self.adapter.predicts_map))
        terms = collision_loss(out, batch, self.loss_weights)
        if not torch.isfinite(terms.total):
            raise BenchmarkError(f"adapter {self.adapter_name!r}: {stage} loss became {terms.total.item()} "
                                 f"(col {terms.col.item():.4g}, joint {terms.joint.item():.4g}); "
                                 "lower the learning rate")
        logged = {"loss": terms.total, "col": terms.col, "joint": terms.joint, "map": terms.map}
        for name, value in logged.items():
            if value is not None:
                # Training terms are logged per step and as epoch means, so the curves show both.
                self.log(f"{stage}/{name}", value, prog_bar=name == "loss", batch_size=frames.shape[0],
                         sync_dist=stage != "train", on_step=stage == "train", on_epoch=True)
        return terms.total, out

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        if self.augment.active:
            batch = {**batch, "frames": self.augment(batch["frames"])}
        return self._step(batch, "train")[0]

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        loss, out = self._step(batch, "val")
        self._val_outputs.append({
            "col_prob": torch.sigmoid(out.col_logit.detach().float()), "col": batch["col"].float(),
            "joint_prob": torch.sigmoid(out.joint_logits.detach().float()), "joint": batch["joint"].float(),
            "sequence": torch.tensor([_sequence_code(s) for s in batch["sequence_id"]], dtype=torch.int64),
        })
        return loss

    def on_validation_epoch_end(self) -> None:
        """Decision metrics over the whole val pass (gathered across ranks): the loss alone does not
        show whether a model separates collisions, and model selection may monitor these."""
        from benchmark.metrics.core import WindowLabels, WindowPredictions, evaluate

        outputs, self._val_outputs = self._val_outputs, []
        if not outputs:
            return
        cat = {k: torch.cat([o[k] for o in outputs]) for k in outputs[0]}
        if self.trainer.world_size > 1:
            cat = {k: v.flatten(0, 1) for k, v in self.all_gather(cat).items()}  # [W, N, ...] -> [W*N, ...]
        labels = WindowLabels(col=cat["col"].cpu().numpy().round().astype(np.int64),
                              joint=cat["joint"].cpu().numpy().round().astype(np.int64),
                              sequence=cat["sequence"].cpu().numpy())
        preds = WindowPredictions(col_prob=cat["col_prob"].cpu().numpy().astype(np.float64),
                                  joint_prob=cat["joint_prob"].cpu().numpy().astype(np.float64))
        metrics = evaluate(labels, preds, n_boot=0).metrics
        for log_name, name in VAL_METRICS.items():
            value = metrics.get(name)
            # Undefined (e.g. AUROC on a one-class val pass) logs NaN; checkpointing treats it as worst.
            self.log(log_name, float("nan") if value is None else float(value.value), rank_zero_only=True)

    def configure_optimizers(self) -> Any:
        opt = self.optimizer_cfg
        params = parameter_groups(self.adapter, weight_decay=float(opt.get("weight_decay", 0.0)),
                                  decay_all=bool(opt.get("decay_all", True)))
        params = scale_loaded(params, self.adapter, loaded=self.loaded, lr=float(opt["lr"]),
                              scale=float(opt.get("init_lr_scale", 1.0)))
        if opt["name"] == "sgd":
            optimizer = torch.optim.SGD(params, lr=opt["lr"], momentum=opt.get("momentum", 0.0))
        else:
            optimizer = torch.optim.AdamW(params, lr=opt["lr"])
        sched = self.scheduler_cfg
        if sched["name"] == "constant":
            return optimizer
        if sched["name"] == "multistep":
            scheduler = torch.optim.lr_scheduler.MultiStepLR(optimizer, milestones=list(sched["milestones"]),
                                                             gamma=sched.get("gamma", 0.1))
            return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "epoch"}}
        total = max(int(self.trainer.estimated_stepping_batches), 1)
        warmup = min(int(sched.get("warmup_fraction", 0.0) * total), total - 1)
        scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: warmup_cosine(step, warmup, total))
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}


def _sequence_code(sequence_id: str) -> int:
    """A stable integer per sequence id (tensors cannot carry strings across ranks)."""
    return int.from_bytes(hashlib.blake2b(sequence_id.encode(), digest_size=7).digest(), "little")


def parameter_groups(module: nn.Module, *, weight_decay: float, decay_all: bool = False) -> list[dict[str, Any]]:
    """``decay_all`` (the protocols' default, ``optimizer.decay_all``): one group, decay on every
    parameter. Otherwise decay on weight matrices and kernels only, as ViT/TimeSformer train (biases,
    norm scales and position embeddings kept out); on val the two did equally well (docs/protocol.md)."""
    trainable = [(n, p) for n, p in module.named_parameters() if p.requires_grad]
    if decay_all:
        return [{"params": [p for _, p in trainable], "weight_decay": weight_decay}]
    plain = [p for n, p in trainable if p.dim() <= 1 or any(m in n for m in NO_DECAY_MARKERS)]
    plain_ids = {id(p) for p in plain}
    decayed = [p for _, p in trainable if id(p) not in plain_ids]
    return [{"params": decayed, "weight_decay": weight_decay}, {"params": plain, "weight_decay": 0.0}]


def scale_loaded(groups: list[dict[str, Any]], module: nn.Module, *, loaded: Collection[str], lr: float,
                 scale: float) -> list[dict[str, Any]]:
    """``optimizer.init_lr_scale``: the tensors a training loaded from its init file (``model.init`` or
    the protocol's ``pretrained``) train at ``lr * scale``, the rest (heads, view embeddings, stages the
    file lacks) at ``lr`` — the usual way to fine-tune a pretrained start without erasing it while the
    new parts still learn at the full rate. Each group is split in two; empty halves are dropped."""
    if scale == 1.0 or not loaded:
        return groups
    ids = {id(p) for n, p in module.named_parameters() if n in loaded}
    out = []
    for group in groups:
        kept = [p for p in group["params"] if id(p) in ids]
        new = [p for p in group["params"] if id(p) not in ids]
        out += [{**group, "params": new}] if new else []
        out += [{**group, "params": kept, "lr": lr * scale}] if kept else []
    return out


def warmup_cosine(step: int, warmup: int, total: int) -> float:
    """The ``cosine`` scheduler's factor on the base lr: linear warm-up over ``warmup`` steps, then cosine to 0."""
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
