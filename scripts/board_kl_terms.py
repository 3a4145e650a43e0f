"""Re-make the per-window KL terms of a board's rows that predate them, from the shipped weights.

A board made before evaluations wrote ``kl_terms.parquet`` (synth_small) ships predictions but no maps,
so ``score`` cannot re-score its KL. For each published row with a KL value and no
``<row>__<split>.predictions.kl_terms.parquet``, ``copilot-bench evaluate`` of its ``<row>.model.pt``
on the board's dataset and the split's test subset re-makes predictions, maps and KL terms under
``--runs``. The terms are published beside the committed predictions only where the re-made
predictions are the committed ones to float rounding (every probability within ``--tol``) and the
terms give the recorded KL back to ``--kl-tol``; every row's check goes to ``<board>/kl_terms_remade.json``.

    .venv/bin/python scripts/board_kl_terms.py leaderboards/synth_small/cpu --runs /tmp/kl_runs
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from benchmark.atomic import atomic_write_json
from benchmark.constants import SPLIT_TEST_SUBSET
from benchmark.results.provenance import git_state
from benchmark.results.runs import ARTIFACT_NAMES
from benchmark.results.scoring import KL_TERMS_FILE, PREDICTIONS_FILE, kl_terms_file, read_kl_terms

RECORD = "kl_terms_remade.json"


def rows_without_terms(results: Path) -> list[tuple[str, str, dict]]:
    """(row, split, result) of every published result with a KL value and no KL terms beside it."""
    found = []
    for path in sorted(results.glob("*__*.json")):
        row, _, split = path.stem.partition("__")
        record = json.loads(path.read_text())
        predictions = results / ARTIFACT_NAMES["predictions"].format(row=row, split=split)
        if record["metrics"].get("kl") and predictions.is_file() and not kl_terms_file(predictions).is_file():
            found.append((row, split, record))
    return found


def remake(row: str, split: str, record: dict, *, results: Path, runs: Path) -> Path:
    """``evaluate`` of the row's shipped weights on its dataset and test subset; returns the folder."""
    model = results / ARTIFACT_NAMES["model"].format(row=row)
    out = subprocess.run([sys.executable, "-m", "benchmark.cli", "evaluate", str(model),
                          f"data={record['data']['name']}", f"subset={SPLIT_TEST_SUBSET[split]}",
                          f"joint_decision={record.get('settings', {}).get('joint_decision', 'fixed')}",
                          f"paths.runs={runs}"], check=True, capture_output=True, text=True)
    return Path(out.stdout.strip().splitlines()[-1])


def check(row: str, split: str, record: dict, folder: Path, *, results: Path, tol: float, kl_tol: float) -> dict:
    """How the re-made predictions and terms compare with the committed ones (``ok``: publish them)."""
    committed = pd.read_parquet(results / ARTIFACT_NAMES["predictions"].format(row=row, split=split))
    remade = pd.read_parquet(folder / PREDICTIONS_FILE).set_index("sample_id").loc[committed["sample_id"]]
    col = float(np.abs(remade["col_prob"].to_numpy() - committed["col_prob"].to_numpy()).max())
    stacked = [np.stack(frame["joint_prob"].to_numpy()) for frame in (remade, committed)]
    joint = float(np.abs(stacked[0] - stacked[1]).max())
    terms = read_kl_terms(folder / KL_TERMS_FILE, list(committed["sample_id"]))
    kl = float(terms.sum.sum() / terms.count.sum())
    recorded = float(record["metrics"]["kl"]["value"])
    return {"row": row, "split": split, "max_abs_col_prob": col, "max_abs_joint_prob": joint, "kl": kl,
            "recorded_kl": recorded, "ok": max(col, joint) <= tol and abs(kl - recorded) <= kl_tol}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("board", type=Path, help="a board folder, e.g. leaderboards/synth_small/cpu")
    parser.add_argument("--runs", type=Path, required=True, help="where the re-made evaluations go")
    parser.add_argument("--tol", type=float, default=1e-4, help="largest probability difference to accept")
    parser.add_argument("--kl-tol", type=float, default=1e-4, help="largest KL difference (nats) to accept")
    args = parser.parse_args()
    results = args.board / "results"
    checks = []
    for row, split, record in rows_without_terms(results):
        folder = remake(row, split, record, results=results, runs=args.runs)
        verdict = check(row, split, record, folder, results=results, tol=args.tol, kl_tol=args.kl_tol)
        checks.append(verdict)
        if verdict["ok"]:
            predictions = results / ARTIFACT_NAMES["predictions"].format(row=row, split=split)
            shutil.copyfile(folder / KL_TERMS_FILE, kl_terms_file(predictions))
        print(json.dumps(verdict), flush=True)
    if checks:
        previous = json.loads((args.board / RECORD).read_text())["rows"] if (args.board / RECORD).is_file() else []
        atomic_write_json(args.board / RECORD, {"made_by": "scripts/board_kl_terms.py", "git": git_state(),
                                                "tol": args.tol, "kl_tol": args.kl_tol, "rows": previous + checks})


if __name__ == "__main__":
    main()
