"""The CPU training recipe, measured one change at a time on ``val`` only (docs/protocol.md).

Each variant is a list of Hydra overrides on top of ``protocol=cpu``; the script trains it
(never touching a test subset), then records the validation summary that selection would see:
the best epoch under the variant's monitor and val col AUROC / Col / F1@4 there, plus the wall
time. Trainings live under ``--runs`` (one folder per variant) and are reused when finished, so
an interrupted campaign continues where it stopped; the summaries go to ``--out`` as JSON.

    .venv/bin/python scripts/recipe.py --model copilot_3d_st --views root before norm init ...
    .venv/bin/python scripts/recipe.py --table           # the Markdown table of every summary
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

#: The protocol this recipe replaced: raw inputs, PyTorch default init, decay on every
#: parameter, selection by the total val loss over 256 windows.
BEFORE = ["+model.options.input_norm=false", "+model.options.init_std=0.0", "+protocol.optimizer.decay_all=true",
          "protocol.monitor.metric=val/loss", "protocol.monitor.mode=min", "protocol.limit_val_batches=8"]
#: Variant name -> overrides on top of protocol=cpu. Each adds one change to a previous one.
VARIANTS: dict[str, list[str]] = {
    "before": BEFORE,
    "norm": [o for o in BEFORE if "input_norm" not in o],
    "norm_init": [o for o in BEFORE if "input_norm" not in o and "init_std" not in o],
    "norm_init_nodecay": ["protocol.monitor.metric=val/loss", "protocol.monitor.mode=min",
                          "protocol.limit_val_batches=8"],
    "recipe": [],                                     # protocol=cpu as committed
    "recipe_joint0.1": ["protocol.loss_weights.joint=0.1"],
    "recipe_lr1e-3": ["protocol.optimizer.lr=1e-3"],
    "recipe_4x": ["protocol.max_epochs=24"],
    "recipe_col5": ["protocol.loss_weights.col=5.0"],
    "recipe_col5_lr1e-3": ["protocol.loss_weights.col=5.0", "protocol.optimizer.lr=1e-3"],
    "recipe_col5_lr1e-3_2x": ["protocol.loss_weights.col=5.0", "protocol.optimizer.lr=1e-3", "protocol.max_epochs=12"],
}
CNN_ONLY = {"+model.options.init_std=0.0"}  # Time2Col has no transformer init option


def overrides_for(variant: str, model: str, views: str | None) -> list[str]:
    extra = [o for o in VARIANTS[variant] if not (model == "time2col" and o in CNN_ONLY)]
    return [f"model={model}", *( [f"model.views={views}"] if views else []), "protocol=cpu", *extra]


def train_variant(variant: str, *, model: str, views: str | None, runs: Path, out: Path) -> dict:
    from hydra import compose, initialize_config_module

    from benchmark.train.runner import prepare_data, run_paths, train_or_reuse

    tag = f"{model}-{views or 'default'}__{variant}"
    with initialize_config_module("benchmark.conf", version_base="1.3"):
        cfg = compose("config", overrides=[*overrides_for(variant, model, views), f"paths.runs={runs / tag}"])
    context = prepare_data(cfg)
    started = time.perf_counter()
    _, record = train_or_reuse(cfg, run_paths(cfg), context)
    summary = {"variant": variant, "model": model, "views": views, "overrides": VARIANTS[variant],
               "train_wall_s": record.get("train_wall_s"), "wall_s_this_call": round(time.perf_counter() - started, 1),
               "convergence": record.get("convergence"), "best_epoch": record.get("best_epoch")}
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{tag}.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps(summary))
    return summary


def input_stats(data: Path, *, windows: int = 600, seed: int = 0) -> dict[str, tuple[float, float]]:
    """Mean and std (float64) of RGB in [0, 1] and depth in metres over random training windows:
    the source of ``baselines.common.INPUT_STATS``."""
    import numpy as np

    from benchmark.data.format import DEPTH_SCALE, open_dataset
    from benchmark.data.splits import split_for_dataset

    dataset = open_dataset(data)
    train = set(split_for_dataset(dataset).subset("train"))
    rows = np.flatnonzero(dataset.windows["sequence_id"].isin(train).to_numpy())
    pick = np.sort(np.random.default_rng(seed).choice(rows, min(windows, len(rows)), replace=False))
    rgb = np.asarray(dataset.rgb[pick]).reshape(-1, 3).astype(np.float64) / 255.0
    depth = np.asarray(dataset.depth[pick]).astype(np.float64) / DEPTH_SCALE
    return {"rgb": (float(rgb.mean()), float(rgb.std())), "depth": (float(depth.mean()), float(depth.std()))}


def table(out: Path) -> str:
    rows = ["| model | views | variant | best epoch | val col AUROC | val Col | val F1@4 | still improving | train s |",
            "|---|---|---|---|---|---|---|---|---|"]
    for f in sorted(out.glob("*.json")):
        s = json.loads(f.read_text())
        c = s.get("convergence") or {}
        fmt = lambda k, scale=1.0: "—" if c.get(k) is None else f"{c[k] * scale:.3f}" if scale == 1 else f"{c[k] * scale:.1f}"  # noqa: E731
        rows.append(f"| {s['model']} | {s['views'] or 'default'} | {s['variant']} | {c.get('best_epoch')} | "
                    f"{fmt('best_col_auroc')} | {fmt('best_col_acc', 100)} | {fmt('best_f1@4', 100)} | "
                    f"{c.get('still_improving')} | {s['train_wall_s']} |")
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("variants", nargs="*", help=f"any of: {', '.join(VARIANTS)}")
    parser.add_argument("--model", default="copilot_3d_st")
    parser.add_argument("--views", default=None)
    parser.add_argument("--runs", type=Path, default=Path("runs-recipe"))
    parser.add_argument("--out", type=Path, default=Path("leaderboards/synth_small/cpu/recipe"))
    parser.add_argument("--table", action="store_true", help="print the summaries as a Markdown table")
    parser.add_argument("--stats", type=Path, metavar="DATASET", help="print input statistics of a dataset folder")
    args = parser.parse_args()
    unknown = [v for v in args.variants if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variant {unknown[0]!r}; valid: {', '.join(VARIANTS)}")
    for variant in args.variants:
        train_variant(variant, model=args.model, views=args.views, runs=args.runs, out=args.out)
    if args.stats:
        print(json.dumps(input_stats(args.stats)))
    if args.table:
        print(table(args.out))


if __name__ == "__main__":
    main()
