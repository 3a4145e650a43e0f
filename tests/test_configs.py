"""The shipped config tree: tiers and models extend one base each and compose to the values they had
before (issue 12), and every combination of config groups composes and passes the up-front checks."""
from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from benchmark.cli import rewrite_overrides
from benchmark.conf import compose_option, default_path, option_names
from benchmark.errors import BenchmarkError
from benchmark.train.experiments import entry_overrides
from benchmark.validation import check_overrides, check_settings

#: What every tier's generator shares, as the tier YAMLs spelled it out before they extended a base.
SHARED_GENERATOR: dict[str, Any] = {
    "image_size": 64, "fov_deg": 90.0, "rooms": [1, 4], "furniture": [15, 40], "speed": [0.6, 1.6],
    "height": [1.5, 1.95], "girth": [0.85, 1.2], "aim_fraction": 0.85, "aim_seconds": [1.5, 10.0],
    "turn_rate_deg": 30.0, "contact_samples": 12, "contact_sample_radius": 0.08, "visibility_tolerance": 0.08,
}
#: Tier -> (seed, num_scenes, sequences_per_scene) before the base.
TIERS = {"synth_tiny": (7, 8, 2), "synth_small": (11, 40, 60), "synth_full": (13, 100, 60),
         "synth_pretrain": (17, 120, 12), "synth_scenes": (19, 160, 16), "synth_probe": (23, 40, 12)}
#: Tier -> its keys beyond the base's: no split (a pretraining corpus, the probe tier), a split version.
TIER_EXTRAS: dict[str, dict[str, Any]] = {"synth_pretrain": {"corpus": True}, "synth_probe": {"corpus": True},
                                          "synth_scenes": {"split_version": 2}}
#: Tier -> the generation size and time its YAML records as measured.
EXPECTED = {"synth_scenes": "5.1 GB, 4 min 24 s to 8 min 26 s at 2 workers on a 2-core AMD EPYC "
                            "with nothing else running",
            "synth_small": "4.8 GB, 12 min 54 s at 2 workers on a 2-core AMD EPYC (5 min 45 s on a 2-core Intel Xeon)",
            "synth_tiny": "33 MB, 14 s on a busy 2-core AMD EPYC",
            "synth_pretrain": "2.8 GB, 6 min 49 s at 2 workers on a 2-core AMD EPYC",
            "synth_probe": "1.0 GB, 2 min 57 s at 1 worker on a busy 2-core AMD EPYC"}
#: Model -> views before the base (everything else was the same in every model YAML).
MODELS = {"copilot_3d_st": "all", "copilot_4d_stv_div": "all", "copilot_4d_stv_full": "all", "prior": "all",
          "time2col": "root"}
#: Groups whose every option combines with every other (hydra/ and experiment/ are checked apart).
COMBINED = ("model", "split", "protocol", "data", "trainer", "paths")


def _ordered(tree: dict[str, Any]) -> str:
    """Key order included: a run's saved config.yaml lists the keys in composed order."""
    return json.dumps(tree)


@pytest.mark.parametrize("tier", TIERS)
def test_tier_composes_to_its_values_before_the_base(tier: str) -> None:
    seed, scenes, per_scene = TIERS[tier]
    expected = {"name": tier, "kind": "synth", "generator": {
        "name": tier, "seed": seed, "num_scenes": scenes, "sequences_per_scene": per_scene, **SHARED_GENERATOR},
        **({"expected": EXPECTED[tier]} if tier in EXPECTED else {}), **TIER_EXTRAS.get(tier, {})}
    assert _ordered(compose_option("data", tier)) == _ordered(expected)


@pytest.mark.parametrize("model", MODELS)
def test_model_composes_to_its_values_before_the_base(model: str) -> None:
    expected = {"name": model, "views": MODELS[model], "modality": "rgb", "map": True, "size": None, "options": {},
                "init": None}
    assert _ordered(compose_option("model", model)) == _ordered(expected)


def test_the_shipped_options_are_the_ones_pinned_here() -> None:
    """A new tier or model gets its own pinned values above; the bases are no options."""
    assert set(option_names("data")) == set(TIERS) and set(option_names("model")) == set(MODELS)


def test_default_path_reads_the_shipped_folders_with_their_environment_fallbacks(monkeypatch, tmp_path) -> None:
    monkeypatch.delenv("COPILOT_BENCH_DATA", raising=False)
    assert (default_path("leaderboards"), default_path("runs"), default_path("data")) == (
        Path("leaderboards"), Path("runs"), Path("data"))
    monkeypatch.setenv("COPILOT_BENCH_DATA", str(tmp_path))
    assert default_path("data") == tmp_path


def test_default_path_names_the_valid_keys_for_an_unknown_one() -> None:
    with pytest.raises(BenchmarkError, match=r"unknown paths key 'board'.*leaderboards"):
        default_path("board")


def test_every_group_combination_composes_and_validates() -> None:
    options = {group: option_names(group) for group in COMBINED}
    assert all(options.values()), options
    combinations = [[f"{g}={o}" for g, o in zip(options, combo)] for combo in itertools.product(*options.values())]
    with initialize_config_module(config_module="benchmark.conf", version_base="1.3"):
        for overrides in combinations:
            assert rewrite_overrides(overrides) == overrides and check_overrides(overrides) == overrides
            cfg = compose(config_name="config", overrides=overrides)
            check_settings(cfg, "run")
            assert cfg.data.generator.name == cfg.data.name and cfg.model.name and cfg.split.subset


def test_every_experiment_run_composes_and_validates() -> None:
    with initialize_config_module(config_module="benchmark.conf", version_base="1.3"):
        experiments = [compose(config_name="config", overrides=[f"experiment={name}"]).experiment
                       for name in option_names("experiment")]
    runs = [[*entry_overrides(entry), f"split={split}"] for exp in experiments for entry in exp.runs
            for split in exp.splits]
    assert runs
    for overrides in runs:
        assert check_overrides(overrides) == overrides  # composes on its own, so outside the block below
    with initialize_config_module(config_module="benchmark.conf", version_base="1.3"):
        for overrides in runs:
            cfg = compose(config_name="config", overrides=overrides)
            check_settings(cfg, "run")
            assert OmegaConf.select(cfg, "model.name") == overrides[0].removeprefix("model=")
