"""Gradient probes: which input tokens can one output token of ONE block see?

The shipped adapters are probed through the blocks they build (not their ``STAGES`` restated), so a
model that stopped using its attention pattern fails here."""
import itertools

import pytest
import torch
from torch import nn

from baselines.common import ACROSS_TIME, ACROSS_VIEWS, SPACE_TIME, SPACE_VIEW, WITHIN_FRAME, Block
from benchmark.registry import build_adapter

B, V, T, N = 2, 3, 4, 5
PROBE = (1, 2, 3)  # output token (v, t, p) of batch element 1
ALL = set(itertools.product(range(V), range(T), range(N)))


def reached(module: nn.Module, dim: int) -> set[tuple[int, ...]]:
    """Input tokens (v, t, p) of batch 1 with non-zero gradient from output token PROBE; asserts batch 0 is
    untouched."""
    torch.manual_seed(0)
    module = module.double()
    x = torch.randn(B, V, T, N, dim, dtype=torch.float64, requires_grad=True)
    v, t, p = PROBE
    module(x)[1, v, t, p].sum().backward()
    nonzero = x.grad.abs().sum(-1) > 0
    assert not nonzero[0].any(), "attention leaked across batch elements"
    return {tuple(i.tolist()) for i in nonzero[1].nonzero()}


def block(stages, impl="sdpa") -> Block:
    return Block(dim=8, heads=2, mlp_ratio=2.0, stages=stages, impl=impl)


def adapter_block(name: str, impl: str = "sdpa") -> Block:
    """The first block of the shipped adapter ``name`` as it builds it (tiny size)."""
    model = build_adapter(name, views=["pelvis", "head", "left_wrist"], map=False, image_size=16, size="tiny",
                          attention=impl)
    return model.blocks[0]


def _dim(b: Block) -> int:
    return b.mlp_norm.normalized_shape[0]


@pytest.mark.parametrize("impl", ["sdpa", "manual"])
def test_4d_full_same_time_any_view_plus_same_view_any_time(impl):
    v, t, _ = PROBE
    expected = {(v2, t2, p2) for v2, t2, p2 in ALL if t2 == t or v2 == v}
    b = adapter_block("copilot_4d_stv_full", impl)
    assert reached(b, _dim(b)) == expected
    assert len(expected) < len(ALL)  # e.g. (other view, other time) is excluded


def test_3d_space_time_never_sees_other_views():
    v, _, _ = PROBE
    b = adapter_block("copilot_3d_st")
    assert reached(b, _dim(b)) == {tok for tok in ALL if tok[0] == v}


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
    assert reached(block(stages), 8) == {tok for tok in ALL if rule(tok)}


def test_4d_divided_attends_views_then_time_then_the_frame_and_reaches_every_token():
    """views -> time gives (same patch, any view/time); within-frame then spreads over patches:
    one divided block already reaches every token, through a factorised (cheaper) path."""
    b = adapter_block("copilot_4d_stv_div")
    dim = _dim(b)
    same = [lambda tok: tok[1:] == PROBE[1:], lambda tok: tok[0] == PROBE[0] and tok[2] == PROBE[2],
            lambda tok: tok[:2] == PROBE[:2]]  # each step alone: across views, across time, within the frame
    assert [reached(attn, dim) for attn in b.attns] == [{tok for tok in ALL if rule(tok)} for rule in same]
    assert reached(b, dim) == ALL


def test_frame_then_views_stays_in_its_time_step():
    """The composition depends on which steps are stacked: frame + views never leaves time t."""
    assert reached(block(((WITHIN_FRAME,), (ACROSS_VIEWS,))), 8) == {tok for tok in ALL if tok[1] == PROBE[1]}
