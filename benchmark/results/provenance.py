"""Where a number came from: git revision, package versions, hardware.

Every result carries this so a table cell can be traced back to code and machine.
"""
from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

import benchmark

_PACKAGES = ("copilot-bench", "torch", "lightning", "numpy", "pandas", "scikit-learn", "mujoco", "hydra-core", "einops")
_REPO = Path(benchmark.__file__).resolve().parent.parent


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(_REPO), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def git_state() -> dict[str, object]:
    """The revision of the checkout this package runs from, and whether tracked files differ from it."""
    revision = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"git_revision": revision, "git_dirty": bool(status) if status is not None else None}


def package_versions() -> dict[str, str | None]:
    versions: dict[str, str | None] = {}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def cpu_model() -> str | None:
    """The CPU's model name (Linux ``/proc/cpuinfo``; ``platform.processor()`` says only "x86_64" there)."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return platform.processor() or None
    return next((line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")), None)


def hardware() -> dict[str, object]:
    """The machine, with what decides fp32 CPU results: the same seed and data re-make a training bit
    for bit on the same ``cpu_capability`` (torch's kernel set, e.g. AVX2 / AVX512) and thread count,
    only to float rounding otherwise (README, the main job)."""
    import torch

    info: dict[str, object] = {
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": cpu_model(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "cuda": torch.cuda.is_available(),
    }
    if torch.cuda.is_available():
        info["cuda_device"] = torch.cuda.get_device_name(0)
    return info


def provenance() -> dict[str, object]:
    return {**git_state(), "packages": package_versions(), "hardware": hardware(), "python": platform.python_version()}
