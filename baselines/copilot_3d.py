"""TimeSformer baseline (supplement, "Additional Details on Baselines"): joint space-time attention
inside each view; views meet only in the prediction branch (late fusion)."""
from __future__ import annotations

from baselines.common import SHIPPED_FILES, SPACE_TIME, TransformerAdapter
from benchmark.registry import register_adapter


@register_adapter("copilot_3d_st")
class Copilot3DSpaceTime(TransformerAdapter):
    """Per-view joint space-time attention; per-view pooled features are concatenated for prediction."""

    NAME = "copilot_3d_st"
    STAGES = ((SPACE_TIME,),)
    LATE_FUSION = True
    SHIPPED_INIT = SHIPPED_FILES["joint"]
