import json

import pytest

from benchmark.atomic import atomic_write_json, read_json, write_once_json
from benchmark.errors import BenchmarkError
from benchmark.results.provenance import provenance
from benchmark.results.runs import model_key


def test_atomic_write_leaves_no_temporary_files(tmp_path):
    target = tmp_path / "a" / "result.json"
    atomic_write_json(target, {"x": 1})
    atomic_write_json(target, {"x": 2})
    assert json.loads(target.read_text()) == {"x": 2}
    assert [p.name for p in target.parent.iterdir()] == ["result.json"]


def test_write_once_refuses_to_overwrite(tmp_path):
    target = tmp_path / "result.json"
    write_once_json(target, {"done": True})
    with pytest.raises(BenchmarkError, match="refusing to overwrite finished file .*result.json"):
        write_once_json(target, {"done": False})
    assert json.loads(target.read_text()) == {"done": True}


def test_interrupted_write_keeps_old_content(tmp_path, monkeypatch):
    target = tmp_path / "result.json"
    atomic_write_json(target, {"v": 1})

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("os.replace", boom)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_json(target, {"v": 2})
    assert json.loads(target.read_text()) == {"v": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]


def test_read_json_errors_name_the_file(tmp_path):
    with pytest.raises(BenchmarkError, match="file missing: .*nope.json"):
        read_json(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(BenchmarkError, match="corrupt file .*bad.json"):
        read_json(bad)


def test_model_key_is_readable_and_distinguishes_variants():
    base = {"name": "copilot_4d_stv_full", "views": "all", "modality": "rgb", "map": True, "options": {}}
    assert model_key(base, size="cpu") == "copilot_4d_stv_full-all-rgb-map-cpu"
    assert model_key({**base, "map": False}, size="cpu").endswith("-nomap-cpu")
    assert model_key({**base, "views": ["pelvis", "head"]}, size="cpu").startswith("copilot_4d_stv_full-pelvis+head-")
    a = model_key({**base, "options": {"dim": 64}}, size="cpu")
    b = model_key({**base, "options": {"dim": 96}}, size="cpu")
    assert a != b and a.startswith("copilot_4d_stv_full-all-rgb-map-cpu-opt")


def test_provenance_has_revision_packages_and_hardware():
    info = provenance()
    assert {"git_revision", "git_dirty", "packages", "hardware", "python"} <= set(info)
    assert info["packages"]["torch"]
    assert info["hardware"]["cpu_count"] >= 1
    # Which CPU and kernel set made a number: fp32 trainings are bit-identical only on the same kernels.
    assert info["hardware"]["cpu_capability"] in {"DEFAULT", "VSX", "Z VECTOR", "NO AVX", "AVX2", "AVX512", "SVE256"}
    model = info["hardware"]["cpu_model"]
    assert model is None or (isinstance(model, str) and model and model != "x86_64")
