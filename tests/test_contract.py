import pytest
import torch

from benchmark.contract import AdapterOutput, validate_output
from benchmark.errors import BenchmarkError

B, V, T, S = 2, 3, 5, 8
ARGS = dict(adapter_name="mine", batch_size=B, num_views=V, num_frames=T, image_size=S)


def good(with_map: bool = True) -> AdapterOutput:
    return AdapterOutput(
        col_logit=torch.zeros(B), joint_logits=torch.zeros(B, 10),
        map_logits=torch.zeros(B, V, T, S, S) if with_map else None,
    )


def test_valid_outputs_pass():
    validate_output(good(), expects_map=True, **ARGS)
    validate_output(good(False), expects_map=False, **ARGS)


def test_large_finite_values_whose_sum_overflows_pass():
    out = good()
    out.map_logits = torch.full((B, V, T, S, S), 3e38)  # the sum is inf; every value is finite
    validate_output(out, expects_map=True, **ARGS)


def test_not_an_adapter_output():
    with pytest.raises(BenchmarkError, match="'mine'.*must return AdapterOutput, got dict"):
        validate_output({"col_logit": 1}, expects_map=False, **ARGS)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("col_logit", [0.0, 0.0], "col_logit must be a torch.Tensor, got list"),
        ("col_logit", torch.zeros(B, 1), r"col_logit has shape \[2, 1\], expected \[2\]"),
        ("joint_logits", torch.zeros(B, 9), r"joint_logits has shape \[2, 9\], expected \[2, 10\]"),
        ("joint_logits", torch.zeros(B, 10, dtype=torch.long), "dtype torch.int64, expected a floating"),
        ("col_logit", torch.tensor([0.0, float("nan")]), "col_logit contains non-finite"),
        ("map_logits", torch.full((B, V, T, S, S), float("inf")), "map_logits contains non-finite"),
        ("map_logits", torch.zeros(B, V, T, S, S + 1), r"map_logits has shape \[2, 3, 5, 8, 9\]"),
        ("map_logits", None, "map_logits is None but the adapter predicts maps"),
    ],
)
def test_each_violation_is_named(field, value, message):
    out = good()
    setattr(out, field, value)
    with pytest.raises(BenchmarkError, match=f"adapter 'mine': .*{message}"):
        validate_output(out, expects_map=True, **ARGS)


def test_map_present_when_not_expected():
    with pytest.raises(BenchmarkError, match="'mine': map_logits must be None"):
        validate_output(good(), expects_map=False, **ARGS)


class _Broken(torch.nn.Module):
    """Finite for the first ``good`` calls, then NaN: a fault that a first-batch check misses."""

    NAME = "broken"
    predicts_map = False
    views, modality = ("pelvis",), "rgb"

    def __init__(self, good: int = 1) -> None:
        super().__init__()
        self.calls, self.good = 0, good

    def forward(self, frames):
        self.calls += 1
        b = frames.shape[0]
        value = 0.0 if self.calls <= self.good else float("nan")
        return AdapterOutput(col_logit=torch.full((b,), value), joint_logits=torch.zeros(b, 10))


def test_call_adapter_checks_every_call_against_its_input():
    from benchmark.contract import call_adapter

    adapter = _Broken(good=1)
    frames = torch.zeros(2, 1, 5, 3, 8, 8)
    assert call_adapter(adapter, frames).col_logit.shape == (2,)
    with pytest.raises(BenchmarkError, match="adapter 'broken': col_logit contains non-finite values"):
        call_adapter(adapter, frames)


def test_evaluation_refuses_a_nan_in_a_later_batch():
    from torch.utils.data import DataLoader

    from benchmark.eval.evaluate import predict

    items = [{"frames": torch.zeros(1, 5, 3, 8, 8), "sample_id": f"s{i}", "map": torch.zeros(1, 5, 8, 8),
              "map_valid": torch.zeros(1, 5, dtype=torch.bool)} for i in range(4)]
    with pytest.raises(BenchmarkError, match="adapter 'broken': col_logit contains non-finite values"):
        predict(_Broken(good=1), DataLoader(items, batch_size=2), maps_path=None)


# ----------------------------------------------------------------------------- the attention rollout hook

class _Hooked(torch.nn.Module):
    """An adapter whose ``attention_stages`` returns whatever the test gives it."""

    NAME = "hooked"

    def __init__(self, stages) -> None:
        super().__init__()
        self.stages = stages

    def attention_stages(self, frames):
        return self.stages


def _stage(tokens=(1, 1, 5, 4), groups=5, length=4, *, weights=None, index=None):
    from benchmark.contract import AttentionStage

    return AttentionStage(tokens=tokens, weights=(torch.ones(groups, length, length),) if weights is None else weights,
                          index=(torch.arange(groups * length).reshape(groups, length),) if index is None else index)


def test_attention_stages_returns_the_checked_stages():
    from benchmark.contract import attention_stages

    stages = [_stage(), _stage()]
    assert attention_stages(_Hooked(stages), torch.zeros(1)) == stages


@pytest.mark.parametrize(
    ("stages", "message"),
    [
        ([], "attention_stages returned no attention stage"),
        (["x"], "stage 0 must be an AttentionStage, got str"),
        ([_stage(tokens=(1, 5, 4))], r"stage 0 has tokens \[1, 5, 4\], expected the four sizes \(B, V, T, N\)"),
        ([_stage(), _stage(tokens=(1, 1, 5, 9), groups=5, length=9)],
         r"stage 1 has tokens \[1, 1, 5, 9\], but the first stage has \[1, 1, 5, 4\]"),
        ([_stage(index=())], "stage 0 needs one index per weights tensor and at least one, got 1 and 0"),
        ([_stage(weights=(torch.ones(5, 4, 3),))],
         r"stage 0 weights \[5, 4, 3\] and index \[5, 4\] do not form \[G, L, L\] and \[G, L\] sequences "
         r"covering the 20"),
        ([_stage(groups=4, length=4)], r"weights \[4, 4, 4\] and index \[4, 4\] do not form .* covering the 20 tokens"),
    ],
)
def test_attention_stages_that_rollout_cannot_use_are_named(stages, message):
    from benchmark.contract import attention_stages

    with pytest.raises(BenchmarkError, match=f"^adapter 'hooked': .*{message}"):
        attention_stages(_Hooked(stages), torch.zeros(1))


def test_an_adapter_without_the_hook_is_one_line_naming_it_and_the_hook():
    from benchmark.contract import attention_stages

    with pytest.raises(BenchmarkError, match=r"^adapter 'broken' has no attention_stages\(frames\) method, which "
                                             r"attention rollout needs \(docs/adapters.md\)$"):
        attention_stages(_Broken(), torch.zeros(1))
