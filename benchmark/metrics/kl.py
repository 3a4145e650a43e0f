"""Heatmap KL of docs/spec.md §3, kept as per-window sums and counts.

Returning sums and counts per window (instead of one mean) lets the runner stream maps in
chunks and lets the bootstrap resample whole sequences: the mean over a resample is the
ratio of the resampled sums. Each window also keeps the KL a uniform map would score on the
same maps, which the gated KL charges for a window whose collision gate stays closed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.errors import BenchmarkError

#: Saliency-benchmark epsilon (docs/spec.md §3).
KL_EPS = 1e-7


@dataclass(frozen=True, kw_only=True)
class KLTerms:
    """Per-window KL sum over its non-empty maps (``sum`` [N]), how many there were (``count`` [N])
    and the uniform map's KL sum over the same maps (``uniform`` [N], for ``gated_kl``)."""

    sum: np.ndarray
    count: np.ndarray
    uniform: np.ndarray

    def __post_init__(self) -> None:
        if self.sum.ndim != 1 or not self.sum.shape == self.count.shape == self.uniform.shape:
            raise BenchmarkError(
                "KLTerms need 1-D sum, count and uniform of equal length, got "
                f"{self.sum.shape}, {self.count.shape} and {self.uniform.shape}"
            )

    def __len__(self) -> int:
        return len(self.sum)


def kl_terms(target: np.ndarray, pred: np.ndarray, valid: np.ndarray) -> KLTerms:
    """KL(target ‖ pred) = Σ y·log(ε + y/(ŷ+ε)) per (window, view, frame) map, summed per window
    (and the same sum for the uniform map ŷ = 1/(H·W)).

    ``target``/``pred`` are [N, V, T, H, W]; ``valid`` [N, V, T] marks maps that exist. A map
    counts only when it is valid *and* its target is non-empty (an all-zero target means no
    touched point was visible, so there is nothing to localise).
    """
    if target.shape != pred.shape or target.ndim != 5:
        raise BenchmarkError(
            f"heatmap target and prediction must both be [N, V, T, H, W]; got {target.shape} and {pred.shape}"
        )
    if valid.shape != target.shape[:3]:
        raise BenchmarkError(f"heatmap valid mask must be {target.shape[:3]} ([N, V, T]); got {valid.shape}")
    # Only counted maps are scored (most windows are negative and have none): the same sums,
    # computed on a fraction of the pixels.
    counted = valid.astype(bool)  # a copy; then only valid maps' targets are summed
    counted[counted] = target[counted].sum(axis=(1, 2), dtype=np.float64) > 0
    per_map = np.zeros(counted.shape, dtype=np.float64)
    per_map_uniform = np.zeros(counted.shape, dtype=np.float64)
    if counted.any():
        y = target[counted].astype(np.float64, copy=False)
        y_hat = pred[counted].astype(np.float64, copy=False)
        uniform = 1.0 / (target.shape[3] * target.shape[4])
        per_map[counted] = (y * np.log(KL_EPS + y / (y_hat + KL_EPS))).sum(axis=(1, 2))
        per_map_uniform[counted] = (y * np.log(KL_EPS + y / (uniform + KL_EPS))).sum(axis=(1, 2))
    return KLTerms(sum=per_map.sum(axis=(1, 2)), count=counted.sum(axis=(1, 2)).astype(np.int64),
                   uniform=per_map_uniform.sum(axis=(1, 2)))
