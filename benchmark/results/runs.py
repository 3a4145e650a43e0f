"""Run folder names: one readable key per model variant (writes go through benchmark.atomic)."""
from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any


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
