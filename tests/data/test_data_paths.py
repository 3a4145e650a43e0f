from __future__ import annotations

from pathlib import Path

import pytest

from benchmark.data.paths import DATA_ENV, load_tier_config, resolve_data_root
from benchmark.errors import BenchmarkError


def test_data_root_precedence(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(DATA_ENV, raising=False)
    assert resolve_data_root(None) == Path("data")
    monkeypatch.setenv(DATA_ENV, "/srv/d")
    assert resolve_data_root(None) == Path("/srv/d")
    assert resolve_data_root("/x") == Path("/x")


def test_unknown_tier() -> None:
    with pytest.raises(BenchmarkError, match="unknown dataset 'synth_nope'"):
        load_tier_config("synth_nope")


def test_tier_without_generator_section(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "synth_odd.yaml").write_text("name: synth_odd\n")
    monkeypatch.setattr("benchmark.data.paths._tier_dir", lambda: tmp_path)
    with pytest.raises(BenchmarkError, match="synth_odd.yaml has no 'generator' section"):
        load_tier_config("synth_odd")
