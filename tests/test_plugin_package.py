"""Issue 27.4: the plug-in package in docs/adapters.md is real: copied into two files, pip-installed
(into a folder of its own, not this environment) and run through the CLI."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "adapters.md"


def _block(name: str) -> str:
    match = re.search(rf"<!-- plugin: {re.escape(name)} -->\s*```\w*\n(.*?)```", DOC.read_text(), re.S)
    assert match, f"docs/adapters.md lost its plug-in file {name}"
    return match.group(1)


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    package = tmp_path_factory.mktemp("my-copilot-model")
    (package / "my_copilot_model").mkdir()
    (package / "pyproject.toml").write_text(_block("pyproject.toml"))
    (package / "my_copilot_model" / "__init__.py").write_text(_block("my_copilot_model/__init__.py"))
    target = tmp_path_factory.mktemp("site")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(target),
                    str(package)], check=True, capture_output=True)
    return target


def _cli(target: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(target), "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "benchmark.cli", *args], env=env, capture_output=True, text=True,
                          timeout=600)


def test_the_documented_plugin_package_installs_validates_and_runs(installed, tiny_data_root, tmp_path):
    listed = _cli(installed, "ls", "adapters")
    assert listed.returncode == 0 and "mean_color" in listed.stdout, listed.stderr
    checked = _cli(installed, "validate", "model=mean_color", "data=synth_tiny", f"paths.runs={tmp_path}")
    assert checked.returncode == 0 and checked.stdout.startswith("ok: model mean_color"), checked.stderr
    ran = _cli(installed, "run", "model=mean_color", "data=synth_tiny", "protocol=smoke", "bootstrap.replicates=10",
               f"paths.data={tiny_data_root}", f"paths.runs={tmp_path}")
    assert ran.returncode == 0, ran.stderr[-2000:]
    result = json.loads((Path(ran.stdout.strip().splitlines()[-1]) / "result.json").read_text())
    code = result["settings"]["adapter_code"]
    assert (code["distribution"], code["version"], code["module"]) == ("my-copilot-model", "0.1.0", "my_copilot_model")
