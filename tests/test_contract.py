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
