"""The input-blind reference for F1@N: one constant joint set, chosen on the training labels.

F1@N thresholds each joint at 0.5 (docs/metrics.md), and on synth_small no joint collides in more
than about a third of the positive windows, so predicting each joint's frequency names no joint and
scores 0. The best input-blind predictor instead always names the same joints. For each N this
script tries every one of the 2^10 constant joint sets on the **training** positives
(``benchmark.metrics.reference``; the ``prior`` row predicts the set best over all three N), keeps
the best, and scores it with the tables' own ``evaluate`` on val and both test subsets (nothing is
chosen on them). A model's F1@N is worth reading against this number:

    .venv/bin/python scripts/joint_reference.py            # writes leaderboards/<data>/cpu/joint_reference.json

``--run FOLDER`` (a training folder, the one holding ``model.pt``) instead scores that model on
**val** only: per-group AUROC among positive windows (does the joint head rank body parts?) and
F1@N at 0.5, to read against the reference's val F1@N.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark.atomic import atomic_write_json
from benchmark.conf import default_path
from benchmark.constants import GROUPS, JOINTS, NUM_JOINTS, SUBSETS
from benchmark.data.format import open_dataset
from benchmark.data.splits import split_for_dataset
from benchmark.metrics import group_any
from benchmark.metrics.core import WindowLabels, WindowPredictions, evaluate
from benchmark.metrics.reference import best_constant
from benchmark.results.publish import board_folder
from benchmark.results.scoring import label_arrays


def positive_rows(windows: pd.DataFrame, sequences: set[str]) -> pd.DataFrame:
    """The positive windows of ``sequences`` (F1@N scores only those)."""
    return windows[windows.sequence_id.isin(sequences) & (windows.col == 1)]


def f1_at(labels: WindowLabels, joint_prob: np.ndarray) -> dict[int, float | None]:
    """F1@N of ``joint_prob`` on the positive windows of ``labels`` (the tables' ``evaluate``);
    None without positives."""
    preds = WindowPredictions(col_prob=np.ones(len(labels.col)), joint_prob=joint_prob)
    metrics = evaluate(labels, preds, n_boot=0).metrics
    return {n: None if metrics[f"f1@{n}"] is None else float(metrics[f"f1@{n}"].value) for n in GROUPS}


def f1_of(labels: WindowLabels, joints: tuple[int, ...]) -> dict[int, float | None]:
    """F1@N of always predicting ``joints`` (probability 1) and no other joint."""
    prob = np.zeros((len(labels.col), NUM_JOINTS))
    prob[:, list(joints)] = 1.0
    return f1_at(labels, prob)


def _rounded(value: float | None, digits: int = 4) -> float | None:
    return None if value is None else round(value, digits)


def group_scores(labels: WindowLabels, joint_prob: np.ndarray, n: int) -> list[float | None]:
    """AUROC of each group's any-member probability (max over members) among positive windows."""
    from sklearn.metrics import roc_auc_score

    truth = group_any(labels.joint.astype(bool), n)
    out = []
    for i, group in enumerate(GROUPS[n]):
        y, p = truth[:, i], joint_prob[:, list(group)].max(1)
        out.append(round(float(roc_auc_score(y, p)), 3) if 0 < y.sum() < len(y) else None)
    return out


def score_run(run: Path, rows: pd.DataFrame) -> dict:
    """A trained model's val joint diagnostics (predicting every val window, scoring the positives)."""
    import torch
    from omegaconf import OmegaConf

    from benchmark.eval.checkpoint import load_model
    from benchmark.eval.context import DataSpec, LoaderSettings, prepare_data, window_dataset
    from benchmark.eval.evaluate import predict

    cfg = OmegaConf.load(run / "config.yaml")
    adapter, _ = load_model(run)
    data = window_dataset(prepare_data(DataSpec.of(cfg)), "val", adapter, LoaderSettings.of(cfg))
    preds, _ = predict(adapter, torch.utils.data.DataLoader(data, batch_size=int(cfg.protocol.eval_batch_size)),
                       maps_path=None)
    labels = label_arrays(rows)
    prob = np.stack(preds.set_index("sample_id").loc[rows.sample_id].joint_prob.to_numpy())
    return {"run": str(run), "val_group_auroc@4": dict(zip(_group_names(4), group_scores(labels, prob, 4))),
            **{f"val_f1@{n}": _rounded(v) for n, v in f1_at(labels, prob).items()}}


def _group_names(n: int) -> list[str]:
    return ["+".join(JOINTS[j] for j in group) for group in GROUPS[n]]


def train_rates(labels: WindowLabels) -> dict[str, dict[str, float]]:
    """How often each joint, and each group at N = 4, collides in the positive training windows:
    why frequencies never reach 0.5 while one group does."""
    joint = labels.joint.astype(bool)
    return {"joints": {name: round(float(r), 3) for name, r in zip(JOINTS, joint.mean(0))},
            "groups@4": {name: round(float(r), 3) for name, r in zip(_group_names(4), group_any(joint, 4).mean(0))}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("data/synth_small"))
    parser.add_argument("--out", type=Path, default=None,
                        help="default: leaderboards/<dataset>/cpu/joint_reference.json")
    parser.add_argument("--run", type=Path, nargs="+", default=[], help="training folders to score on val instead")
    args = parser.parse_args()
    missing = [str(r) for r in args.run if not (r / "model.pt").is_file()]
    if missing:
        parser.exit(2, f"error: no model.pt in {missing[0]}; "
                       "--run takes a training folder (the one holding model.pt)\n")
    dataset = open_dataset(args.data)
    split = split_for_dataset(dataset)
    rows = {subset: positive_rows(dataset.windows, set(split.subset(subset))) for subset in SUBSETS}
    labels = {subset: label_arrays(r) for subset, r in rows.items()}
    if not len(labels["train"].col):
        parser.exit(2, f"error: {args.data} has no positive training window, so F1@N has no reference\n")
    if args.run:
        for run in args.run:
            print(json.dumps(score_run(run, rows["val"])))
        return
    record = {"dataset": dataset.name, "dataset_sha256": dataset.dataset_sha256, "split_sha256": split.sha256,
              "chosen_on": "train", "train_rates": train_rates(labels["train"]), "reference": {}}
    for n in GROUPS:
        best = best_constant(labels["train"].joint, n)
        record["reference"][f"f1@{n}"] = {
            "joints": [JOINTS[j] for j in best],
            "groups": [[JOINTS[j] for j in group] for group in GROUPS[n] if set(group) & set(best)],
            **{subset: _rounded(f1_of(labels[subset], best)[n]) for subset in SUBSETS}}
    out = args.out or board_folder(default_path("leaderboards"), dataset.name, "cpu") / "joint_reference.json"
    atomic_write_json(out, record)
    print(json.dumps(record["reference"], indent=1))


if __name__ == "__main__":
    main()
