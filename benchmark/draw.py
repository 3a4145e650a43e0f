"""Drawing helpers in one place: heatmap overlays and depth display, shared by `predict` (overlay
videos), `eval.figures` (paper panels) and anything else that draws model outputs."""
from __future__ import annotations

import cv2
import numpy as np

#: Opacity of the hottest pixel; colder pixels fade out so the scene stays visible.
HEAT_ALPHA = 0.6


def blend_heatmap(rgb: np.ndarray, heat: np.ndarray, *, alpha: float = HEAT_ALPHA) -> np.ndarray:
    """Blend ``heat [h, w]`` (any non-negative scale; scaled by its max) in the jet colour map onto
    ``rgb [H, W, 3] uint8`` (resized to it); an all-zero map leaves the image unchanged."""
    height, width = rgb.shape[:2]
    heat = np.asarray(heat, dtype=np.float32)
    peak = float(heat.max()) if heat.size else 0.0
    if peak <= 0:
        return rgb.copy()
    heat = cv2.resize(heat / peak, (width, height), interpolation=cv2.INTER_LINEAR).clip(0, 1)
    colour = cv2.applyColorMap((heat * 255).astype(np.uint8), cv2.COLORMAP_JET)[..., ::-1]  # BGR -> RGB
    weight = (alpha * heat)[..., None]
    return (rgb * (1 - weight) + colour * weight).round().astype(np.uint8)


def depth_to_rgb(depth: np.ndarray, *, max_m: float) -> np.ndarray:
    """Depth in metres ``[H, W]`` as a grey ``uint8`` RGB image (near = dark), for display."""
    grey = (np.clip(np.asarray(depth, dtype=np.float32) / max_m, 0, 1) * 255).astype(np.uint8)
    return np.repeat(grey[..., None], 3, axis=-1)
