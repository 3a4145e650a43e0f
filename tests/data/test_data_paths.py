from __future__ import annotations

from pathlib import Path

import pytest

from benchmark.data.paths import benchmark_tiers, check_not_corpus, load_tier_config, resolve_data_root
from benchmark.errors import BenchmarkError


def test_data_root_precedence(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("COPILOT_BENCH_DATA", raising=False)
    assert resolve_data_root(None) == resolve_data_root("") == Path("data")
    monkeypatch.setenv("COPILOT_BENCH_DATA", "")           # empty reads as unset, not as the working directory
    assert resolve_data_root(None) == Path("data")
    monkeypatch.setenv("COPILOT_BENCH_DATA", "/srv/d")
    assert resolve_data_root(None) == Path("/srv/d")
    assert resolve_data_root("/x") == Path("/x")


@pytest.mark.parametrize("value", [None, "", "/srv/d"])
def test_a_command_and_a_script_read_the_same_data_and_pretrained_folders(monkeypatch: pytest.MonkeyPatch,
                                                                          value: str | None) -> None:
    """A command composes ``paths`` (``cfg.paths.data``); a script calls ``default_path``: one answer,
    the environment variable unset, empty or set."""
    from hydra import compose, initialize_config_module

    from benchmark.conf import default_path

    for name in ("COPILOT_BENCH_DATA", "COPILOT_BENCH_PRETRAINED"):
        if value is None:
            monkeypatch.delenv(name, raising=False)
        else:
            monkeypatch.setenv(name, value)
    with initialize_config_module(config_module="benchmark.conf", version_base="1.3"):
        cfg = compose(config_name="config")
    expected = {key: Path(value or key) for key in ("data", "pretrained")}
    assert {key: Path(str(cfg.paths[key])) for key in expected} == expected
    assert {key: default_path(key) for key in expected} == expected
    assert resolve_data_root(cfg.paths.data) == expected["data"]


def test_unknown_tier() -> None:
    with pytest.raises(BenchmarkError, match="unknown dataset 'synth_nope'"):
        load_tier_config("synth_nope")


def test_a_pretraining_corpus_is_refused_before_anything_is_generated(tmp_path: Path) -> None:
    from hydra import compose, initialize_config_module

    from benchmark.eval.context import DataSpec, prepare_data
    from benchmark.validation import validate_command

    assert benchmark_tiers() == ["synth_full", "synth_scenes", "synth_small", "synth_tiny"]
    check_not_corpus({"name": "synth_small", "kind": "synth"})
    message = (r"data=synth_pretrain has no split \(corpus: true: a pretraining corpus or the probe tier\) to train or "
               r"score by split on; `evaluate MODEL data=synth_pretrain subset=all` scores a model on all of it; "
               r"valid: synth_full, synth_scenes, synth_small, synth_tiny$")
    with initialize_config_module("benchmark.conf", version_base="1.3"):
        cfg = compose("config", overrides=["data=synth_pretrain", f"paths.data={tmp_path}"])
    with pytest.raises(BenchmarkError, match=message):
        prepare_data(DataSpec.of(cfg))
    assert not any(tmp_path.iterdir())       # nothing generated
    with pytest.raises(BenchmarkError, match=message):
        validate_command(cfg)


def test_no_split_is_made_for_a_pretraining_corpus(tiny_data_root: Path, tmp_path: Path) -> None:
    import dataclasses

    from benchmark.data.format import open_dataset
    from benchmark.data.splits import write_split

    tiny = open_dataset(tiny_data_root / "synth_tiny")
    corpus = dataclasses.replace(tiny, meta={**tiny.meta, "name": "synth_pretrain"})
    with pytest.raises(BenchmarkError, match=r"data=synth_pretrain has no split .*; valid: synth_full, "):
        write_split(corpus, folder=tmp_path)
    assert not any(tmp_path.iterdir())


def _conf_tree(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, files: dict[str, str]) -> None:
    """A config tree of ``files`` (path -> text) in place of the shipped one."""
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    monkeypatch.setattr("benchmark.conf.conf_dir", lambda: tmp_path)


def test_tier_without_generator_section(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _conf_tree(tmp_path, monkeypatch, {"data/synth_odd.yaml": "name: synth_odd\n"})
    with pytest.raises(BenchmarkError, match="synth_odd.yaml has no 'generator' section"):
        load_tier_config("synth_odd")


def test_tier_extends_its_base_and_must_set_what_the_base_leaves_open(tmp_path: Path,
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    base = "name: ???\ngenerator:\n  seed: ???\n  image_size: 64\n"
    tier = "defaults:\n  - base/synth@_here_\n  - _self_\nname: synth_odd\ngenerator:\n  seed: 5\n"
    _conf_tree(tmp_path, monkeypatch, {"data/base/synth.yaml": base, "data/synth_odd.yaml": tier})
    assert load_tier_config("synth_odd") == {"name": "synth_odd", "generator": {"seed": 5, "image_size": 64}}
    (tmp_path / "data/synth_odd.yaml").write_text(tier.replace("  seed: 5\n", "  image_size: 32\n"))
    with pytest.raises(BenchmarkError, match=r"benchmark/conf/data/synth_odd.yaml does not set data.generator.seed "
                                             r"\(its base leaves it \?\?\?\); set it in that file"):
        load_tier_config("synth_odd")
