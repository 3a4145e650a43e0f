"""Time scoring at scale: 1M windows with 1000 sequence-bootstrap replicates (no heatmaps).

Line 1: ``score()`` on DataFrames (validation, alignment, every metric, intervals).
Line 2: the vectorised bootstrap against a naive loop that recomputes the metrics on each
resampled window set, at a smaller size, as a speed ratio.

    .venv/bin/python scripts/bench_metrics.py [--windows 1000000] [--naive-windows 20000]
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np
import pandas as pd
from sklearn.metrics import average_precision_score, f1_score, roc_auc_score

from benchmark.constants import NUM_JOINTS
from benchmark.metrics import RESOLUTIONS, THRESHOLD, WindowLabels, WindowPredictions, evaluate, group_any
from benchmark.results.scoring import label_arrays, prediction_arrays, score, validate_predictions


def synthetic(n: int, seed: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Windows in sequences of 1..10 windows (rollouts of 30..300 steps), shuffled predictions."""
    rng = np.random.default_rng(seed)
    sequence = np.repeat(np.arange(n), rng.integers(1, 11, size=n))[:n]
    col = rng.random(n) < 0.3
    joint = (rng.random((n, NUM_JOINTS)) < 0.2) & col[:, None]
    col_prob = np.clip(0.3 * col + 0.7 * rng.random(n), 0, 1)
    joint_prob = np.clip(0.4 * joint + 0.6 * rng.random((n, NUM_JOINTS)), 0, 1)
    ids = np.char.add("w", np.arange(n).astype(str))
    labels = pd.DataFrame(
        {"sample_id": ids, "sequence_id": sequence.astype(str), "col": col.astype(int),
         "joint": list(joint.astype(int))}
    )
    perm = rng.permutation(n)
    predictions = pd.DataFrame({"sample_id": ids[perm], "col_prob": col_prob[perm],
                                "joint_prob": list(joint_prob[perm])})
    return labels, predictions


def naive_bootstrap(labels: WindowLabels, preds: WindowPredictions, *, n_boot: int, seed: int) -> None:
    """What the vectorised path replaces: resample sequences, gather windows, recompute with sklearn."""
    rng = np.random.default_rng(seed)
    uniques, codes = np.unique(labels.sequence, return_inverse=True)
    members = [np.flatnonzero(codes == s) for s in range(len(uniques))]
    for _ in range(n_boot):
        rows = np.concatenate([members[s] for s in rng.integers(0, len(uniques), size=len(uniques))])
        y, p = labels.col[rows], preds.col_prob[rows]
        np.mean((p >= THRESHOLD) == y)
        roc_auc_score(y, p)
        average_precision_score(y, p)
        pos = y == 1
        for n in RESOLUTIONS:
            truth = group_any(labels.joint[rows][pos].astype(bool), n)
            guess = group_any(preds.joint_prob[rows][pos] >= THRESHOLD, n)
            for average in ("samples", "micro", "macro"):
                f1_score(truth, guess, average=average, zero_division=0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--windows", type=int, default=1_000_000)
    parser.add_argument("--naive-windows", type=int, default=20_000)
    parser.add_argument("--naive-boot", type=int, default=50)
    args = parser.parse_args()

    labels, predictions = synthetic(args.windows, seed=0)
    start, cpu = time.perf_counter(), time.process_time()
    scores = score(labels, predictions, n_boot=1000, seed=0)
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    print(
        f"score: {args.windows} windows, {scores.counts['sequences']} sequences, 1000 replicates, "
        f"{len(scores.metrics)} metrics: {elapsed:.2f} s wall, {cpu:.2f} s CPU (load average {os.getloadavg()[0]:.1f})"
    )

    small_labels, small_predictions = synthetic(args.naive_windows, seed=1)
    lab = label_arrays(small_labels)
    pred = prediction_arrays(validate_predictions(small_predictions, small_labels))
    start = time.perf_counter()
    evaluate(lab, pred, n_boot=args.naive_boot, seed=0)
    fast = time.perf_counter() - start
    start = time.perf_counter()
    naive_bootstrap(lab, pred, n_boot=args.naive_boot, seed=0)
    slow = time.perf_counter() - start
    print(
        f"naive per-replicate loop vs vectorised: {args.naive_windows} windows, {args.naive_boot} replicates: "
        f"naive {slow:.2f} s, vectorised {fast:.3f} s, ratio {slow / fast:.0f}x"
    )


if __name__ == "__main__":
    main()
