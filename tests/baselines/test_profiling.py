import math

import pytest
import torch

from benchmark.errors import BenchmarkError
from benchmark.profiling import format_profile, profile_adapter

TINY = dict(size="tiny", views="root", image_size=16, batch_size=2, steps=1, latency_iters=1)


def test_profile_tiny_adapter():
    r = profile_adapter("copilot_4d_stv_full", **TINY)
    assert r.params > 0 and r.forward_gflops > 0 and r.latency_ms > 0 and r.train_samples_per_s > 0
    assert r.train_gflops_per_s == pytest.approx(3 * r.forward_gflops * r.train_samples_per_s)
    assert (r.views, r.map, r.device) == (1, True, "cpu")
    row = format_profile([r]).splitlines()[-1]
    assert row.startswith("| copilot_4d_stv_full | tiny | 1 | 16 |")


def test_prior_is_not_trained():
    r = profile_adapter("prior", **TINY)
    assert r.params == 0 and math.isnan(r.train_samples_per_s)
    assert format_profile([r]).splitlines()[-1].endswith("| - | - |")


def test_bad_device():
    with pytest.raises(BenchmarkError, match="unknown device 'tpu'. Valid: cpu, cuda"):
        profile_adapter("prior", device="tpu", **TINY)


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the no-GPU path")
def test_cuda_requested_without_gpu():
    with pytest.raises(BenchmarkError, match="device 'cuda' requested but torch.cuda.is_available"):
        profile_adapter("prior", device="cuda", **TINY)


def test_fused_attention_flops_are_counted():
    """The CPU fused-attention kernel is not in FlopCounterMode's table; ours adds it, so both
    implementations of the same maths count the same FLOPs."""
    from benchmark.profiling import forward_flops, random_batch
    from benchmark.registry import build_adapter

    counts = []
    for impl in ("sdpa", "manual"):
        model = build_adapter("copilot_4d_stv_full", size="tiny", views="root", image_size=16, attention=impl)
        counts.append(forward_flops(model.eval(), random_batch(model, batch_size=1, image_size=16,
                                                              device=torch.device("cpu"))))
    assert counts[0] == counts[1] > 0


class _WrongShape(torch.nn.Module):
    """Returns a col logit per view instead of per window."""

    NAME = "wrong_shape"
    views, modality, predicts_map = ("pelvis", "head"), "rgb", False

    def forward(self, frames):
        from benchmark.contract import AdapterOutput

        b = frames.shape[0]
        return AdapterOutput(col_logit=torch.zeros(b, 2), joint_logits=torch.zeros(b, 10))


def test_profile_checks_the_output_before_timing():
    from benchmark.profiling import forward_flops

    with pytest.raises(BenchmarkError, match=r"^adapter 'wrong_shape': col_logit has shape \[1, 2\], expected \[1\]$"):
        forward_flops(_WrongShape(), torch.zeros(1, 2, 5, 3, 8, 8))


class _BatchOne(torch.nn.Module):
    """Right for a batch of one only: always ``[1]``-shaped logits."""

    NAME = "batch_one"
    views, modality, predicts_map = ("pelvis",), "rgb", False

    def __init__(self):
        super().__init__()
        self.weight = torch.nn.Parameter(torch.zeros(1))

    def forward(self, frames):
        from benchmark.contract import AdapterOutput

        return AdapterOutput(col_logit=self.weight.expand(1), joint_logits=self.weight.expand(1, 10))


def test_the_training_timing_checks_its_batch_too():
    from benchmark.profiling import time_train

    frames = torch.zeros(8, 1, 5, 3, 8, 8)
    with pytest.raises(BenchmarkError, match=r"^adapter 'batch_one': col_logit has shape \[1\], expected \[8\]$"):
        time_train(_BatchOne(), frames, steps=1)
