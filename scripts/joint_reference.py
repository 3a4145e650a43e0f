"""The input-blind reference for F1@N: one constant joint set, chosen on the training labels.

F1@N thresholds each joint at 0.5 (docs/metrics.md), and on synth_small no joint collides in more
than about a third of the positive windows, so the frequency prior predicts no joint and scores 0.
The best input-blind predictor instead always names the same joints. For each N this script tries
every one of the 2^10 constant joint sets on the **training** positives (``benchmark.metrics``'s own
F1@N, so the definition is the tables'), keeps the best, and scores it on val and both test subsets
(nothing is chosen on them). A model's F1@N is worth reading against this number:

    .venv/bin/python scripts/joint_reference.py            # writes leaderboards/<data>/cpu/joint_reference.json
"""
from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np

from benchmark.atomic import atomic_write_json
from benchmark.constants import GROUPS, JOINTS, NUM_JOINTS, SUBSETS
from benchmark.data.format import open_dataset
from benchmark.data.splits import split_for_dataset
from benchmark.metrics.core import WindowLabels, WindowPredictions, evaluate


def positive_labels(windows, sequences: set[str]) -> WindowLabels:
    """The positive windows of ``sequences`` (F1@N scores only those)."""
    rows = windows[windows.sequence_id.isin(sequences) & (windows.col == 1)]
    joint = np.stack(rows.joint.to_numpy()).astype(np.int64) if len(rows) else np.zeros((0, NUM_JOINTS), np.int64)
    return WindowLabels(col=np.ones(len(rows), dtype=np.int64), joint=joint, sequence=rows.sequence_id.to_numpy())


def f1_of(labels: WindowLabels, joints: tuple[int, ...]) -> dict[int, float | None]:
    """F1@N of always predicting ``joints`` (probability 1) and no other joint; None without positives."""
    prob = np.zeros((len(labels.col), NUM_JOINTS))
    prob[:, list(joints)] = 1.0
    metrics = evaluate(labels, WindowPredictions(col_prob=np.ones(len(labels.col)), joint_prob=prob), n_boot=0).metrics
    return {n: None if metrics[f"f1@{n}"] is None else float(metrics[f"f1@{n}"].value) for n in GROUPS}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("data/synth_small"))
    parser.add_argument("--out", type=Path, default=None, help="default: leaderboards/<dataset>/cpu/joint_reference.json")
    args = parser.parse_args()
    dataset = open_dataset(args.data)
    split = split_for_dataset(dataset)
    labels = {subset: positive_labels(dataset.windows, set(split.subset(subset))) for subset in SUBSETS}
    if not len(labels["train"].col):
        parser.exit(2, f"error: {args.data} has no positive training window, so F1@N has no reference\n")
    candidates = [c for r in range(NUM_JOINTS + 1) for c in itertools.combinations(range(NUM_JOINTS), r)]
    train = {c: f1_of(labels["train"], c) for c in candidates}
    record = {"dataset": dataset.name, "dataset_sha256": dataset.dataset_sha256, "split_sha256": split.sha256,
              "chosen_on": "train", "reference": {}}
    for n in GROUPS:
        best = max(candidates, key=lambda c: (train[c][n], -len(c)))
        record["reference"][f"f1@{n}"] = {
            "joints": [JOINTS[j] for j in best],
            "groups": [[JOINTS[j] for j in group] for group in GROUPS[n] if set(group) & set(best)],
            **{subset: None if (v := f1_of(labels[subset], best)[n]) is None else round(v, 4) for subset in SUBSETS}}
    out = args.out or Path("leaderboards") / dataset.name / "cpu" / "joint_reference.json"
    atomic_write_json(out, record)
    print(json.dumps(record["reference"], indent=1))


if __name__ == "__main__":
    main()
