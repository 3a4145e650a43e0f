"""Small shared helpers of training: experiment entries, map probabilities, provenance records."""
from __future__ import annotations

import pytest
import torch

from benchmark.contract import map_log_probs, map_probs
from benchmark.errors import BenchmarkError
from benchmark.eval.context import adapter_name
from benchmark.eval.evaluate import model_provenance
from benchmark.train.experiments import entry_overrides


def test_experiment_entry_overrides_and_errors():
    assert entry_overrides({"model": "time2col", "modality": "depth"}) == ["model=time2col", "model.modality=depth"]
    with pytest.raises(BenchmarkError, match=r"has unknown keys \['maps'\]; valid keys: model, views, modality, map"):
        entry_overrides({"model": "time2col", "maps": True})
    with pytest.raises(BenchmarkError, match=r"experiment entry \{'views': 'root'\} has no 'model'.*valid keys: model"):
        entry_overrides({"views": "root"})


def test_map_probs_keeps_the_shape_and_matches_the_log_probs():
    logits = torch.randn(2, 3, 5, 4, 6, dtype=torch.float16)
    probs = map_probs(logits)
    assert probs.shape == logits.shape and probs.dtype == torch.float32
    torch.testing.assert_close(probs.flatten(-2).sum(-1), torch.ones(2, 3, 5))
    torch.testing.assert_close(probs.flatten(-2), map_log_probs(logits).exp())


def test_model_provenance_names_the_adapter_by_name_or_target():
    cfg = {"name": "time2col", "views": "root", "modality": "rgb", "map": True, "size": "tiny", "options": {}}
    assert model_provenance(cfg) == {"name": "time2col", "views": "root", "modality": "rgb", "map": True,
                                     "size": "tiny"}
    assert adapter_name({"_target_": "my.pkg:Model"}) == "my.pkg:Model"
    assert model_provenance({"_target_": "my.pkg:Model"})["map"] is True     # the registry's default
