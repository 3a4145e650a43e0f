import dataclasses

import pytest

from benchmark.data.paths import load_tier_config
from benchmark.errors import BenchmarkError
from benchmark.sim.config import SIM_VERSION, SynthConfig

BASE = {"name": "t", "seed": 1, "num_scenes": 2, "sequences_per_scene": 3}


def test_from_dict_builds_and_converts_lists():
    cfg = SynthConfig.from_dict({**BASE, "rooms": [2, 3]})
    assert cfg.rooms == (2, 3) and cfg.image_size == 64


def test_unknown_key_names_it_and_the_valid_ones():
    with pytest.raises(BenchmarkError, match=r"'room'.*valid: .*rooms"):
        SynthConfig.from_dict({**BASE, "room": [1, 2]})


def test_missing_key_is_named():
    with pytest.raises(BenchmarkError, match="missing seed"):
        SynthConfig.from_dict({k: v for k, v in BASE.items() if k != "seed"})


@pytest.mark.parametrize("bad", [{"image_size": 300}, {"rooms": (0, 2)}, {"rooms": (3, 2)}])
def test_out_of_range_values(bad):
    with pytest.raises(BenchmarkError, match="valid"):
        SynthConfig.from_dict({**BASE, **bad})


def test_sim_version_of_other_code_is_refused():
    assert SynthConfig.from_dict(BASE).sim_version == SIM_VERSION
    with pytest.raises(BenchmarkError, match=f"sim_version 1 cannot be generated.*valid: {SIM_VERSION}"):
        SynthConfig.from_dict({**BASE, "sim_version": 1})


@pytest.mark.parametrize("tier", ["tiny", "small", "full"])
def test_tier_yaml_keys_are_exactly_the_fields(tier):
    """Every field but sim_version, which belongs to the code and is stored with each dataset."""
    doc = load_tier_config(f"synth_{tier}")
    assert doc["kind"] == "synth" and doc["name"] == f"synth_{tier}"
    assert set(doc["generator"]) == {f.name for f in dataclasses.fields(SynthConfig)} - {"sim_version"}
    assert SynthConfig.from_dict(doc["generator"]).image_size == 64
