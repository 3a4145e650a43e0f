"""A portable checkpoint: the adapter's config and weights, independent of Lightning.

``avoid``, ``predict`` and ``figures`` load models from it without knowing how they were trained.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from torch import nn

from benchmark.errors import BenchmarkError
from benchmark.registry import build_from_config

CHECKPOINT_NAME = "model.pt"


def save_model(path: Path, *, adapter: nn.Module, model_cfg: Mapping[str, Any], image_size: int,
               meta: Mapping[str, Any]) -> None:
    from benchmark.atomic import atomic_write_bytes
    import io

    buffer = io.BytesIO()
    torch.save({"model": dict(model_cfg), "image_size": image_size, "meta": dict(meta),
                "state_dict": adapter.state_dict()}, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def resolve_checkpoint(path: str | Path) -> Path:
    """Accept a run folder (or its split sub-folder) or a ``model.pt`` file."""
    p = Path(path)
    for candidate in (p, p / CHECKPOINT_NAME, p.parent / CHECKPOINT_NAME):
        if candidate.is_file():
            return candidate
    raise BenchmarkError(f"no checkpoint at {p}: expected a run folder containing {CHECKPOINT_NAME} or the file itself")


def load_model(path: str | Path) -> tuple[nn.Module, dict[str, Any]]:
    """Rebuild the adapter from a checkpoint; returns ``(adapter in eval mode, checkpoint dict)``."""
    file = resolve_checkpoint(path)
    try:
        ckpt = torch.load(file, map_location="cpu", weights_only=False)
        adapter = build_from_config(ckpt["model"], image_size=int(ckpt["image_size"]))
        adapter.load_state_dict(ckpt["state_dict"])
    except BenchmarkError:
        raise
    except Exception as exc:  # a truncated or foreign file: say which one
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise BenchmarkError(f"cannot load checkpoint {file}: {type(exc).__name__}: {first}") from None
    adapter.eval()
    return adapter, ckpt
