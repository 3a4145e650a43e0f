"""A portable checkpoint: the adapter's config and weights, independent of Lightning.

``avoid``, ``predict``, ``figures`` and ``evaluate`` load models from it without knowing how they
were trained. Shipped ``model.pt`` files are passed around, so reading one never runs code: it is
read with ``weights_only=True`` (tensors and plain types only), and its model config may name only
a registered adapter or an entry point, never an import path (``_target_``), unless the caller's
own config names that very target (a training the user started with it).
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from torch import nn

from benchmark.errors import BenchmarkError, exception_line
from benchmark.registry import build_from_config
from benchmark.results.runs import CHECKPOINT_NAME


def save_model(path: Path, *, adapter: nn.Module, model_cfg: Mapping[str, Any], image_size: int,
               meta: Mapping[str, Any]) -> None:
    import io

    from benchmark.atomic import atomic_write_bytes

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


def read_checkpoint(file: Path) -> Any:
    """``torch.load`` of tensors and plain types only: a pickled object (which would run code as it is
    read) is refused in one line, as is a truncated or foreign file."""
    import pickle

    try:
        return torch.load(file, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        raise BenchmarkError(f"refusing to load checkpoint {file}: it holds objects other than tensors and plain "
                             "types (a pickled object runs code when it is read)") from None
    except Exception as exc:  # a truncated or foreign file: say which one
        raise BenchmarkError(f"cannot load checkpoint {file}: it is truncated or not a torch checkpoint "
                             f"({exception_line(exc)})") from None


def load_model(path: str | Path, *, trusted_target: str | None = None) -> tuple[nn.Module, dict[str, Any]]:
    """Rebuild the adapter from a checkpoint; returns ``(adapter in eval mode, checkpoint dict)``.

    ``trusted_target``: the ``_target_`` the caller's own config names (a file may not choose one)."""
    file = resolve_checkpoint(path)
    ckpt = read_checkpoint(file)
    try:
        model = ckpt["model"]
        target = model.get("_target_") if isinstance(model, Mapping) else None
        if target is not None and target != trusted_target:
            from benchmark.registry import list_adapters

            raise BenchmarkError(f"checkpoint {file} names model _target_ {target!r}, an import path a file may not "
                                 f"choose (it would run that code); a checkpoint may name only a registered adapter "
                                 f"({', '.join(list_adapters())} or an entry point, docs/adapters.md)")
        adapter = build_from_config(model, image_size=int(ckpt["image_size"]))
        adapter.load_state_dict(ckpt["state_dict"])
    except BenchmarkError:
        raise
    except Exception as exc:  # a foreign or damaged file: say which one and what it lacks
        raise BenchmarkError(f"cannot load checkpoint {file}: {exception_line(exc)}") from None
    adapter.eval()
    return adapter, ckpt
