"""The paper's 4D space-time-viewpoint backbones (Sec. 4.1): full STV attention and a divided variant."""
from __future__ import annotations

from baselines.common import (
    ACROSS_TIME,
    ACROSS_VIEWS,
    SHIPPED_FILES,
    SPACE_TIME,
    SPACE_VIEW,
    WITHIN_FRAME,
    TransformerAdapter,
)
from benchmark.registry import register_adapter


@register_adapter("copilot_4d_stv_full")
class Copilot4DFull(TransformerAdapter):
    """Every block: space-viewpoint and space-time attention with shared q/k/v, aggregations summed (eq. 3-7)."""

    NAME = "copilot_4d_stv_full"
    STAGES = ((SPACE_VIEW, SPACE_TIME),)
    SHIPPED_INIT = SHIPPED_FILES["joint"]


@register_adapter("copilot_4d_stv_div")
class Copilot4DDivided(TransformerAdapter):
    """Divided attention: across views, then across time, then within the frame, each its own residual."""

    NAME = "copilot_4d_stv_div"
    STAGES = ((ACROSS_VIEWS,), (ACROSS_TIME,), (WITHIN_FRAME,))
