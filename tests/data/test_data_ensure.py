"""ensure_dataset with the real simulator on a minimal config: generate once, then validate."""
from __future__ import annotations

from pathlib import Path

import pytest

from benchmark.data import generate
from benchmark.data.format import open_dataset
from benchmark.errors import BenchmarkError

GEN = {"name": "synth_micro", "seed": 3, "num_scenes": 2, "sequences_per_scene": 1, "image_size": 16}


def test_generates_then_validates(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("benchmark.sim.simulate")
    monkeypatch.setattr(generate, "load_tier_config", lambda name: {"name": name, "generator": dict(GEN)})
    out = generate.ensure_dataset("synth_micro", tmp_path, workers=1)
    assert "dataset synth_micro not found" in capsys.readouterr().out
    stamp = (out / "dataset.json").stat().st_mtime_ns
    assert generate.ensure_dataset("synth_micro", tmp_path, workers=1) == out
    assert (out / "dataset.json").stat().st_mtime_ns == stamp
    open_dataset(out, verify=True)
    monkeypatch.setattr(generate, "load_tier_config", lambda name: {"generator": {**GEN, "seed": 4}})
    with pytest.raises(BenchmarkError, match=r"different generator config than this command's data.generator "
                                             r"\(benchmark/conf/data/synth_micro.yaml and overrides\) "
                                             r"\(differs in seed\)"):
        generate.ensure_dataset("synth_micro", tmp_path, workers=1)
    # The composed config of a command wins over the YAML: the same seed-4 change, passed in.
    monkeypatch.setattr(generate, "load_tier_config", lambda name: pytest.fail("the YAML must not be re-read"))
    with pytest.raises(BenchmarkError, match=r"differs in seed"):
        generate.ensure_dataset("synth_micro", tmp_path, workers=1, generator={**GEN, "seed": 4})
    assert generate.ensure_dataset("synth_micro", tmp_path, workers=1, generator=dict(GEN)) == out


def test_unknown_tier(tmp_path: Path) -> None:
    with pytest.raises(BenchmarkError, match="unknown dataset 'synth_nope'"):
        generate.ensure_dataset("synth_nope", tmp_path, workers=1)
