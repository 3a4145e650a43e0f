"""Sequence-level bootstrap: multinomial replicate weights and percentile intervals.

Windows of one sequence are correlated, so the resampling unit is the sequence. Every
metric here is a function of per-sequence sums, so a replicate is ``weights @ sums`` with
``weights`` the multinomial counts of each sequence in that replicate ([B, S]); nothing is
recomputed per window. Weights are drawn one replicate at a time (a draw of S indices and a
bincount, both cache-resident) and handed out in chunks of ``CHUNK`` rows for the matrix
products.
"""
from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pandas as pd
from tqdm import tqdm

#: Replicates per weight chunk: large enough for fast matrix products, small enough for memory.
CHUNK = 64
#: Two-sided 95 % percentile interval.
CI_LEVEL = 0.95


def sequence_codes(sequence_ids: np.ndarray) -> tuple[np.ndarray, int]:
    """Map arbitrary sequence ids to codes 0..S-1 (sorted id order, so row order does not matter)."""
    codes, uniques = pd.factorize(np.asarray(sequence_ids), sort=True)
    return codes.astype(np.intp), len(uniques)


def replicate_weights(n_sequences: int, *, n_boot: int, seed: int) -> Iterator[np.ndarray]:
    """Yield float32 chunks [b, S] of multinomial counts (S draws with replacement per replicate).

    The stream depends only on (n_sequences, n_boot, seed), so two prediction sets scored with
    the same seed see the same resampled sequences (the paired bootstrap relies on it).
    """
    rng = np.random.default_rng(seed)
    starts = range(0, n_boot, CHUNK)
    for start in tqdm(starts, desc="bootstrap", unit="chunk", leave=False, disable=None):
        rows = min(CHUNK, n_boot - start)
        chunk = np.empty((rows, n_sequences), dtype=np.float32)
        for r in range(rows):
            chunk[r] = np.bincount(rng.integers(0, n_sequences, size=n_sequences), minlength=n_sequences)
        yield chunk


def percentile_interval(replicates: np.ndarray) -> tuple[float, float] | None:
    """Percentile interval over the replicates where the metric is defined (NaN = undefined).

    A resample can lose every positive window (say) and leave a metric undefined; those
    replicates are dropped rather than counted as 0. None when no replicate is defined.
    """
    finite = replicates[np.isfinite(replicates)]
    if finite.size == 0:
        return None
    tail = 100 * (1 - CI_LEVEL) / 2
    low, high = np.percentile(finite, [tail, 100 - tail])
    return float(low), float(high)
