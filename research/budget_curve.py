"""How far the CPU numbers are from convergence: test Col and col AUROC against training budget.

Each point is a full ``copilot-bench run`` under ``protocol=cpu`` with ``max_epochs`` scaled
(1x = the protocol's own ``max_epochs``, read from its config), in its own runs root named by its
epochs (``--runs/<n>ep``) so the committed protocol's runs are untouched and a point keeps its
folder when the protocol's budget changes; finished points are reused, so an interrupted campaign
continues. The 1x point can be the leaderboard's own run (``--base-runs``) or its published result
(``--base-results leaderboards/<tier>/cpu/results``). Selection stays on val (the protocol's monitor);
the test numbers are only reported.

    .venv/bin/python research/budget_curve.py --data synth_scenes --model copilot_4d_stv_full --factors 2
    .venv/bin/python research/budget_curve.py --data synth_scenes --plot \
        --base-results leaderboards/synth_scenes/cpu/results      # draw every point found
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from benchmark.cli import main as cli
from benchmark.conf import default_path
from benchmark.results.publish import board_folder

SPLIT = "unseen_scenes"
LABELS = {"copilot_4d_stv_full": "COPILOT 4D STV full (all views)", "time2col": "Time2Col (root)"}
VIEWS = {"copilot_4d_stv_full": "all", "time2col": "root"}


def run_point(model: str, factor: float, *, runs: Path, base_runs: Path | None, epochs: int, data: str) -> None:
    """One point; 1x with ``base_runs`` is the committed protocol's own run there (reused when finished)."""
    base = factor == 1 and base_runs is not None
    n = round(epochs * factor)
    budget = [] if base else [f"protocol.max_epochs={n}"]
    cli(["run", f"model={model}", f"model.views={VIEWS[model]}", f"split={SPLIT}", f"data={data}", "protocol=cpu",
         *budget, f"paths.runs={base_runs if base else runs / f'{n}ep'}"])


def result_files(runs: Path, base_runs: list[Path], base_results: list[Path]) -> list[Path]:
    """Every unseen-scenes result: the budget roots' runs first, then the 1x runs and published results."""
    roots = [*(sorted(runs.glob("*ep")) if runs.exists() else []), *base_runs]
    return [*(f for root in roots for f in sorted(root.rglob(f"{SPLIT}/result.json"))),
            *(f for folder in base_results for f in sorted(folder.glob(f"*__{SPLIT}.json")))]


def protocol_of(record: dict, result: Path) -> dict:
    """The training's resolved protocol: the result's own settings, or (older result files, which carry
    neither loss weights nor batches) the run's config.yaml."""
    import yaml

    if "settings" in record:
        return record["settings"]["protocol"]
    return yaml.safe_load((result.parents[1] / "config.yaml").read_text())["protocol"]


def points(data: str, runs: Path, base_runs: list[Path], base_results: list[Path] = ()) -> list[dict]:
    found = []
    for result in result_files(runs, base_runs, list(base_results)):
        r = json.loads(result.read_text())
        if r["data"]["name"] != data or r["model"]["name"] not in LABELS \
                or r["model"]["views"] != VIEWS[r["model"]["name"]] or not r["model"]["map"] \
                or r["model"]["modality"] != "rgb":
            continue
        m = r["metrics"]
        protocol = protocol_of(r, result)
        found.append({"model": r["model"]["name"], "windows": r["training"]["epochs"] * windows_per_epoch(protocol),
                      "start": start_of(r["training"].get("init")),
                      "recipe": recipe_of(protocol, pretrained=bool(r["training"].get("init"))),
                      "col": m["col_acc"], "auroc": m["col_auroc"], "train_s": r["timing"]["train_wall_s"]})
    unique = {(p["model"], p["start"], p["recipe"], p["windows"]): p for p in reversed(found)}   # the first root wins
    return sorted(unique.values(), key=lambda p: (p["model"], p["start"], p["recipe"], p["windows"]))


def cpu_protocol() -> dict:
    """The shipped ``cpu`` protocol, composed as the CLI composes it."""
    from benchmark.conf import compose_option

    return dict(compose_option("protocol", "cpu"))


def protocol_epochs() -> int:
    """``max_epochs`` of the shipped ``cpu`` protocol: the budget the factors multiply."""
    return int(cpu_protocol()["max_epochs"])


def windows_per_epoch(protocol: dict) -> int:
    """Training windows an epoch of ``protocol`` draws (``limit_train_batches`` batches)."""
    return int(protocol["limit_train_batches"]) * int(protocol["batch_size"])


def start_of(init: dict | None) -> str:
    """Where a training started: random weights, or the pretrained file (name and sha256 prefix)."""
    return "random weights" if not init else f"{Path(init['path']).name} ({init['sha256'][:8]})"


def recipe_of(protocol: dict, *, pretrained: bool) -> str:
    """A point's recipe: the loss weights it trained with (the protocol changed them over time), e.g. ``col 5, joint 1,
    map 1``, the fine-tune's lr scale where it started from a file and the scale is not 1, and the
    recolouring where the protocol sets one (``augment``), so such points never join another's line."""
    parts = [", ".join(f"{k} {v:g}" for k, v in (protocol.get("loss_weights") or {}).items())]
    scale = float((protocol.get("optimizer") or {}).get("init_lr_scale", 1.0))
    if pretrained and scale != 1:
        parts.append(f"backbone lr x {scale:g}")
    augment = {k: float(v) for k, v in (protocol.get("augment") or {}).items() if float(v)}
    if augment:
        parts.append("augment " + ", ".join(f"{k} {v:g}" for k, v in augment.items()))
    return "; ".join(parts)


def line_label(model_label: str, start: str, recipe: str | None) -> str:
    """A line's legend entry: the model, the file it started from (two backbones share a recipe) and
    the recipe where lines differ in it."""
    return model_label + ("" if start == "random weights" else f", from {start}") + (f" ({recipe})" if recipe else "")


def plot(found: list[dict], out: Path) -> None:
    from benchmark.results.plots import plt, save_png  # plots chooses the headless backend first

    fig, axes = plt.subplots(1, 2, figsize=(9, 6))
    cpu = cpu_protocol()
    base = int(cpu["max_epochs"]) * windows_per_epoch(cpu)
    panels = ((axes[0], "col", "Col (%) on unseen scenes"), (axes[1], "auroc", "col AUROC on unseen scenes"))
    for ax, key, title in panels:
        scale = 100 if key == "col" else 1
        lines = {(p["model"], p["start"], p["recipe"]): LABELS[p["model"]] for p in found}
        several = len({line[2] for line in lines}) > 1   # name the recipe only where it differs
        for (model, start, recipe), label in lines.items():
            pts = [p for p in found if (p["model"], p["start"], p["recipe"]) == (model, start, recipe)]
            label = line_label(label, start, recipe if several else None)
            x = [p["windows"] for p in pts]
            y = [p[key]["value"] * scale for p in pts]
            err = [[(p[key]["value"] - p[key]["ci_low"]) * scale for p in pts],
                   [(p[key]["ci_high"] - p[key]["value"]) * scale for p in pts]]
            ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=label)
        ax.set_xscale("log", base=2)
        ticks = sorted({p["windows"] for p in found})
        ax.set_xticks(ticks, [f"{t:,}\n({t / base:g}x)" for t in ticks])
        ax.minorticks_off()
        ax.set_xlabel(f"training windows seen (1x = protocol cpu, {base:,})")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    # One legend under both panels: the labels (model, start, loss weights) are too long for a panel.
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=1, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.27, 1, 1))
    save_png(fig, out)


def table(found: list[dict]) -> str:
    rows = ["| model | start | loss weights (; fine-tune) | training windows | Col (%) [95 % CI] "
            "| col AUROC [95 % CI] | train s |",
            "|---|---|---|---|---|---|---|"]
    for p in found:
        c, a = p["col"], p["auroc"]
        rows.append(f"| {LABELS[p['model']]} | {p['start']} | {p['recipe']} | {p['windows']:,} "
                    f"| {100 * c['value']:.1f} [{100 * c['ci_low']:.1f}, {100 * c['ci_high']:.1f}] "
                    f"| {a['value']:.3f} [{a['ci_low']:.3f}, {a['ci_high']:.3f}] | {p['train_s']:.0f} |")
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="synth_small", help="the tier the points train and test on")
    parser.add_argument("--model", choices=sorted(LABELS))
    parser.add_argument("--factors", type=float, nargs="*", default=[])
    parser.add_argument("--epochs", type=int, default=protocol_epochs(),
                        help="the 1x point's max_epochs (default: protocol cpu's)")
    parser.add_argument("--runs", type=Path, default=Path("runs-budget"))
    parser.add_argument("--base-runs", type=Path, nargs="+", default=[Path("runs")],
                        help="runs roots of 1x points (the first is where a new 1x point trains)")
    parser.add_argument("--base-results", type=Path, nargs="*", default=[],
                        help="published results folders whose rows are points too (leaderboards/<tier>/cpu/results)")
    parser.add_argument("--plot", action="store_true")
    parser.add_argument("--out", type=Path, help="default: leaderboards/<data>/cpu")
    args = parser.parse_args()
    for factor in args.factors:
        run_point(args.model, factor, runs=args.runs, base_runs=args.base_runs[0], epochs=args.epochs, data=args.data)
    if args.plot:
        out = args.out or board_folder(default_path("leaderboards"), args.data, "cpu")
        found = points(args.data, args.runs, args.base_runs, args.base_results)
        plot(found, out / "budget_curve.png")
        (out / "budget_curve.md").write_text(f"# Budget curve ({args.data}, protocol cpu, unseen scenes)\n\n"
                                             "Made by `research/budget_curve.py`.\n\n" + table(found) + "\n")
        print(table(found))


if __name__ == "__main__":
    main()
