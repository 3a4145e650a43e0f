"""Sequence- or scene-level bootstrap: multinomial replicate weights and percentile intervals.

Windows of one sequence are correlated, so the resampling unit is at least the sequence. On
unseen scenes the sequences of one scene share its rooms, so an interval that should cover a new
set of rooms resamples scenes, then the sequences within each drawn scene (``unit="scene"``, a
two-stage cluster bootstrap, docs/metrics.md). Every
metric here is a function of per-sequence sums, so a replicate is ``weights @ sums`` with
``weights`` the multinomial counts of each sequence in that replicate ([B, S]); nothing is
recomputed per window. Weights are drawn one replicate at a time (a draw of S indices and a
bincount, both cache-resident) and handed out in chunks of ``CHUNK`` rows for the matrix
products.
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np
import pandas as pd
from tqdm import tqdm

#: Replicates per weight chunk: large enough for fast matrix products, small enough for memory.
CHUNK = 64
#: Two-sided 95 % percentile interval.
CI_LEVEL = 0.95
#: What a replicate resamples: sequences, or scenes and then the sequences within each drawn scene.
UNITS: tuple[str, ...] = ("sequence", "scene")


def sequence_codes(sequence_ids: np.ndarray) -> tuple[np.ndarray, int]:
    """Map arbitrary sequence ids to codes 0..S-1 (sorted id order, so row order does not matter)."""
    codes, uniques = pd.factorize(np.asarray(sequence_ids), sort=True)
    return codes.astype(np.intp), len(uniques)


def cluster_codes(sequence_codes_: np.ndarray, n_sequences: int, clusters: np.ndarray) -> np.ndarray:
    """[S] cluster (scene) code of each sequence code, from per-window sequence codes and cluster ids;
    a sequence must lie in one cluster."""
    codes, _ = pd.factorize(np.asarray(clusters), sort=True)
    out = np.full(n_sequences, -1, dtype=np.intp)
    out[sequence_codes_] = codes
    if (out[sequence_codes_] != codes).any():
        raise ValueError("a sequence's windows lie in more than one scene")
    return out


def replicate_weights(n_sequences: int, *, n_boot: int, seed: int,
                      clusters: np.ndarray | None = None) -> Iterator[np.ndarray]:
    """Yield float32 chunks [b, S] of multinomial counts (S draws with replacement per replicate).

    ``clusters`` [S] (the scene code of each sequence): each replicate instead draws as many scenes
    as there are, with replacement, and within each drawn scene as many of its sequences as it
    holds, with replacement. The stream depends only on (n_sequences, n_boot, seed, clusters), so two
    prediction sets scored alike see the same resampled sequences (the paired bootstrap relies on it).
    """
    rng = np.random.default_rng(seed)
    members = None
    if clusters is not None:
        order = np.argsort(clusters, kind="stable")
        members = np.split(order, np.flatnonzero(np.diff(clusters[order])) + 1)
    starts = range(0, n_boot, CHUNK)
    for start in tqdm(starts, desc="bootstrap", unit="chunk", leave=False, disable=None):
        rows = min(CHUNK, n_boot - start)
        chunk = np.empty((rows, n_sequences), dtype=np.float32)
        for r in range(rows):
            if members is None:
                draw = rng.integers(0, n_sequences, size=n_sequences)
            else:
                scenes = rng.integers(0, len(members), size=len(members))
                draw = np.concatenate([members[c][rng.integers(0, len(members[c]), size=len(members[c]))]
                                       for c in scenes])
            chunk[r] = np.bincount(draw, minlength=n_sequences)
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


def ratio_interval(weights: Iterable[np.ndarray], numerator: np.ndarray,
                   denominator: np.ndarray) -> tuple[float, float] | None:
    """Percentile interval of ``sum(numerator) / sum(denominator)`` (both [S] per-sequence values) over
    the replicate weight chunks; a replicate whose denominator is 0 is undefined (NaN) and dropped."""
    num, den = numerator.astype(np.float32), denominator.astype(np.float32)
    reps = []
    for w in weights:
        d = w @ den
        with np.errstate(invalid="ignore", divide="ignore"):
            reps.append(np.where(d > 0, (w @ num) / d, np.nan))
    return percentile_interval(np.concatenate(reps)) if reps else None
