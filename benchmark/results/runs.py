"""Run folders: where a training and its evaluations live, and how they are written safely.

A run folder is never left looking complete after an interruption: every file is written
to a temporary name and renamed into place, and ``result.json`` is written last.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from benchmark.errors import BenchmarkError


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` so that ``path`` either keeps its old content or has all of the new."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_json(path: Path, payload: Mapping[str, Any]) -> None:
    atomic_write_bytes(path, (json.dumps(payload, indent=2, sort_keys=True, default=str) + "\n").encode())


def write_once_json(path: Path, payload: Mapping[str, Any]) -> None:
    """Write a final file that must never be replaced (a finished result)."""
    if path.exists():
        raise BenchmarkError(f"refusing to overwrite finished file {path}; delete it or choose another run folder")
    atomic_write_json(path, payload)


def model_key(model: Mapping[str, Any], *, size: str) -> str:
    """A readable folder name for one model variant, e.g. ``copilot_4d_stv_full-all-rgb-map-cpu``."""
    views = model["views"]
    views_key = views if isinstance(views, str) else "+".join(views)
    parts = [str(model.get("name") or model.get("_target_")), views_key, str(model["modality"]),
             "map" if model["map"] else "nomap", size]
    options = dict(model.get("options") or {})
    if options:
        digest = hashlib.sha256(json.dumps(options, sort_keys=True).encode()).hexdigest()[:8]
        parts.append(f"opt{digest}")
    return "-".join(parts).replace("/", "_")


def read_json(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise BenchmarkError(f"missing file {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BenchmarkError(f"corrupt JSON in {path}: {exc}") from None
