"""The production loss (benchmark/train/losses.py) against values computed by hand on tiny tensors."""
from __future__ import annotations

import math

import pytest
import torch

from benchmark.contract import AdapterOutput
from benchmark.train.losses import collision_loss, map_kl

LOG2, LOG3 = math.log(2.0), math.log(3.0)


def _maps() -> tuple[torch.Tensor, torch.Tensor]:
    """Three 2x2 maps of one window and view: logits with softmax (1/8, 1/8, 2/8, 4/8) everywhere."""
    logits = torch.log(torch.tensor([1.0, 1.0, 2.0, 4.0])).reshape(2, 2).expand(1, 1, 3, 2, 2).clone()
    target = torch.zeros(1, 1, 3, 2, 2)
    target[0, 0, 0] = torch.tensor([[0.5, 0.0], [0.5, 0.0]])  # KL = .5 log(.5 / (1/8)) + .5 log(.5 / (2/8)) = 1.5 log 2
    target[0, 0, 1, 1, 1] = 1.0                                 # KL = log(1 / (4/8)) = log 2
    target[0, 0, 2, 0, 0] = 1.0                                 # would be log 8, but the map is not valid
    return logits, target


def test_map_kl_is_the_mean_over_valid_maps_and_zero_targets_add_nothing() -> None:
    logits, target = _maps()
    valid = torch.tensor([[[True, True, False]]])
    assert map_kl(logits, target, valid).item() == pytest.approx((1.5 * LOG2 + LOG2) / 2)
    assert map_kl(logits, target, torch.tensor([[[True, False, False]]])).item() == pytest.approx(1.5 * LOG2)


def test_map_kl_without_a_valid_map_is_zero_and_keeps_the_graph() -> None:
    logits, target = _maps()
    logits.requires_grad_(True)
    loss = map_kl(logits, target, torch.zeros(1, 1, 3, dtype=torch.bool))
    assert loss.item() == 0.0
    loss.backward()
    assert logits.grad is not None and torch.all(logits.grad == 0)


def test_collision_loss_terms_by_hand() -> None:
    joint_logits = torch.zeros(3, 10)
    joint_logits[0, 0] = LOG3   # p = 3/4 on a true joint: BCE -log(3/4); the other nine logits 0: log 2 each
    joint_logits[2] = 100.0     # a negative window: its joints do not count, however wrong
    logits, target = _maps()
    out = AdapterOutput(col_logit=torch.tensor([LOG3, 0.0, -LOG3]), joint_logits=joint_logits,
                        map_logits=logits.expand(3, 1, 3, 2, 2))
    joint = torch.zeros(3, 10)
    joint[0, 0] = 1.0
    batch = {"col": torch.tensor([1.0, 1.0, 0.0]), "joint": joint, "map": target.expand(3, 1, 3, 2, 2),
             "map_valid": torch.tensor([[[True, True, False]], [[False, False, False]], [[False, False, False]]])}
    terms = collision_loss(out, batch)
    col = (-math.log(0.75) + LOG2 - math.log(0.75)) / 3       # BCE of p=3/4 on 1, p=1/2 on 1, p=1/4 on 0
    joint_term = ((-math.log(0.75) + 9 * LOG2) + 10 * LOG2) / 2  # per-window sums over joints, mean over positives
    kl = (1.5 * LOG2 + LOG2) / 2
    assert terms.col.item() == pytest.approx(col)
    assert terms.joint.item() == pytest.approx(joint_term)
    assert terms.map is not None and terms.map.item() == pytest.approx(kl)
    assert terms.total.item() == pytest.approx(col + joint_term + kl)


def test_collision_loss_without_positives_or_maps() -> None:
    joint_logits = torch.full((2, 10), 3.0, requires_grad=True)
    out = AdapterOutput(col_logit=torch.zeros(2), joint_logits=joint_logits, map_logits=None)
    terms = collision_loss(out, {"col": torch.zeros(2), "joint": torch.ones(2, 10)})
    assert terms.map is None and terms.joint.item() == 0.0
    assert terms.total.item() == pytest.approx(LOG2)  # BCE of p=1/2 on 0, nothing else
    terms.total.backward()
    assert joint_logits.grad is not None and torch.all(joint_logits.grad == 0)  # connected, and no joint gradient
