"""Gradient probes: which input tokens can one output token of ONE block see?"""
import itertools

import pytest
import torch

from baselines.common import ACROSS_TIME, ACROSS_VIEWS, SPACE_TIME, SPACE_VIEW, WITHIN_FRAME, Block
from baselines.copilot_3d import Copilot3DSpaceTime
from baselines.copilot_4d import Copilot4DDivided, Copilot4DFull

B, V, T, N, D = 2, 3, 4, 5, 8
PROBE = (1, 2, 3)  # output token (v, t, p) of batch element 1
ALL = set(itertools.product(range(V), range(T), range(N)))


def reached(stages, impl="sdpa"):
    """Input tokens (v, t, p) of batch 1 with non-zero gradient from output token PROBE; asserts batch 0 is untouched."""
    torch.manual_seed(0)
    block = Block(dim=D, heads=2, mlp_ratio=2.0, stages=stages, impl=impl).double()
    x = torch.randn(B, V, T, N, D, dtype=torch.float64, requires_grad=True)
    v, t, p = PROBE
    block(x)[1, v, t, p].sum().backward()
    nonzero = x.grad.abs().sum(-1) > 0
    assert not nonzero[0].any(), "attention leaked across batch elements"
    return {tuple(i.tolist()) for i in nonzero[1].nonzero()}


@pytest.mark.parametrize("impl", ["sdpa", "manual"])
def test_4d_full_same_time_any_view_plus_same_view_any_time(impl):
    v, t, _ = PROBE
    expected = {(v2, t2, p2) for v2, t2, p2 in ALL if t2 == t or v2 == v}
    assert reached(Copilot4DFull.STAGES, impl) == expected
    assert len(expected) < len(ALL)  # e.g. (other view, other time) is excluded


def test_3d_space_time_never_sees_other_views():
    v, _, _ = PROBE
    assert reached(Copilot3DSpaceTime.STAGES) == {tok for tok in ALL if tok[0] == v}


@pytest.mark.parametrize(
    ("stages", "rule"),
    [
        (((ACROSS_VIEWS,),), lambda tok: tok[1:] == PROBE[1:]),  # same time, same patch
        (((ACROSS_TIME,),), lambda tok: tok[0] == PROBE[0] and tok[2] == PROBE[2]),  # same view, same patch
        (((WITHIN_FRAME,),), lambda tok: tok[:2] == PROBE[:2]),  # same view, same time
        (((SPACE_VIEW,),), lambda tok: tok[1] == PROBE[1]),
        (((SPACE_TIME,),), lambda tok: tok[0] == PROBE[0]),
        # views then time: same patch anywhere; the first two divided steps compose to this
        (((ACROSS_VIEWS,), (ACROSS_TIME,)), lambda tok: tok[2] == PROBE[2]),
    ],
)
def test_single_patterns(stages, rule):
    assert reached(stages) == {tok for tok in ALL if rule(tok)}


def test_4d_divided_composes_to_every_token():
    """views -> time gives (same patch, any view/time); within-frame then spreads over patches:
    one divided block already reaches every token, through a factorised (cheaper) path."""
    assert Copilot4DDivided.STAGES == ((ACROSS_VIEWS,), (ACROSS_TIME,), (WITHIN_FRAME,))
    assert reached(Copilot4DDivided.STAGES) == ALL


def test_frame_then_views_stays_in_its_time_step():
    """The composition depends on which steps are stacked: frame + views never leaves time t."""
    assert reached(((WITHIN_FRAME,), (ACROSS_VIEWS,))) == {tok for tok in ALL if tok[1] == PROBE[1]}
