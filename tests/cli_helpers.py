"""Shared test helpers: CLI error paths (``from tests.cli_helpers import cli_fails`` in every test folder) and
loading a script of ``scripts/`` or ``research/`` as a module."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from benchmark.cli import main


def cli_fails(capsys, args, *fragments) -> str:
    """Run ``copilot-bench args``: it must exit 2 with one error line holding every fragment."""
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("copilot-bench: error: ") and err.count("\n") == 1, err
    for fragment in fragments:
        assert fragment in err, err
    return err


def load_script(path: Path) -> ModuleType:
    """A script file as a module, called in-process (a subprocess would re-import torch)."""
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def script_refuses(script: Path, *args: str) -> str:
    """Run ``script`` (of ``scripts/`` or ``research/``) from the repository root: it must exit 2 before
    measuring anything; returns its standard error."""
    out = subprocess.run([sys.executable, str(script), *args], cwd=Path(__file__).resolve().parents[1],
                         capture_output=True, text=True)
    assert out.returncode == 2, out.stderr
    return out.stderr
