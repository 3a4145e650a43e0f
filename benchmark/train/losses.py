"""The training loss of docs/spec.md §2: KL(map) + BCE(col) + Σ_j BCE(joint_j), joints on positives only."""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from benchmark.contract import AdapterOutput, map_log_probs
from benchmark.metrics.kl import KL_EPS  # the saliency-benchmark epsilon; here it keeps log(0) out of the target term


@dataclass
class LossTerms:
    total: torch.Tensor
    col: torch.Tensor
    joint: torch.Tensor
    map: torch.Tensor | None


def map_kl(map_logits: torch.Tensor, target: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Mean KL(target ‖ prediction) over the maps whose target is non-empty (0 when none is)."""
    if not bool(valid.any()):
        return map_logits.sum() * 0.0  # keeps the graph (and DDP's gradient buckets) connected
    log_pred = map_log_probs(map_logits)[valid]
    y = target.flatten(-2)[valid]
    return (y * (torch.log(y.clamp_min(KL_EPS)) - log_pred)).sum(-1).mean()


@dataclass(frozen=True)
class LossWeights:
    """Weights of the three terms (the protocol's ``loss_weights``); 1/1/1 is docs/spec.md §2's plain sum.

    ``joint_pos`` weighs a colliding joint's BCE against a free joint's (``pos_weight``; 1 is the
    plain BCE). F1@N thresholds each joint at 0.5, while no single joint collides in more than about
    a third of the positive windows, so a calibrated joint head predicts no joint at all; weighing
    the colliding joints moves the probability at which the head's optimum crosses 0.5 (p > 1 / (1 +
    joint_pos)) without changing what it ranks."""

    col: float = 1.0
    joint: float = 1.0
    map: float = 1.0
    joint_pos: float = 1.0


def collision_loss(out: AdapterOutput, batch: dict[str, torch.Tensor],
                   weights: LossWeights = LossWeights()) -> LossTerms:
    """The weighted sum of the terms; ``LossTerms`` holds the unweighted terms for logging."""
    col = batch["col"].float()
    col_term = F.binary_cross_entropy_with_logits(out.col_logit.float(), col)
    positive = col > 0.5
    if bool(positive.any()):
        pos_weight = None if weights.joint_pos == 1.0 else out.joint_logits.new_tensor(weights.joint_pos)
        joint_term = F.binary_cross_entropy_with_logits(
            out.joint_logits[positive].float(), batch["joint"][positive].float(), reduction="none",
            pos_weight=pos_weight,
        ).sum(-1).mean()
    else:
        joint_term = out.joint_logits.sum() * 0.0
    map_term = None
    total = weights.col * col_term + weights.joint * joint_term
    if out.map_logits is not None:
        map_term = map_kl(out.map_logits, batch["map"], batch["map_valid"])
        total = total + weights.map * map_term
    return LossTerms(total=total, col=col_term, joint=joint_term, map=map_term)
