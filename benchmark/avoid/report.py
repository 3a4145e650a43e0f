"""What the avoid experiment leaves behind: ``avoidance.json``, top-down path plots, a Markdown table.

The table puts the measured share beside the paper's (Sec. 5.4: 35 % of collisions avoided in
training scenes, which ``unseen_motions`` corresponds to, and 29 % in unseen scenes).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from benchmark.atomic import atomic_write_bytes, read_json  # noqa: E402
from benchmark.constants import PAPER_AVOIDED  # noqa: E402
from benchmark.data.show import HEIGHT_CLASSES, draw_plan  # noqa: E402
from benchmark.errors import BenchmarkError  # noqa: E402
from benchmark.metrics.bootstrap import ratio_interval, replicate_weights  # noqa: E402
from benchmark.results.publish import AVOIDANCE_DIR, AVOIDANCE_TABLE, RESULTS_DIR, board_folder  # noqa: E402
from benchmark.sim.record import ScenePlan  # noqa: E402

if TYPE_CHECKING:  # the table builder runs in `copilot-bench tables`, which should not load MuJoCo
    from benchmark.avoid.experiment import AvoidanceResult, Rate, SequenceOutcome

RESULT_FILE = "avoidance.json"
FIGURE_DIR = "avoidance"
#: Where `avoid` leaves its result by default, relative to the runs folder (``<split>`` is followed by the
#: controls that differ from the paper's: benchmark.avoid.command.result_folder).
RUN_LAYOUT = f"<data>/<protocol>/<run>/<split>/{RESULT_FILE}"
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, SCHEMA_VERSION)
#: What version 2 added, as a version-1 record had it: its model policy read the side at every step
#: and its intervals resampled sequences.
VERSION_1_SETTINGS = {"side": "each_step"}
VERSION_1_SEEDS = {"bootstrap_unit": "sequence"}
#: The paper's avoided shares (Sec. 5.4), by the benchmark split they correspond to.
POLICY_STYLE: dict[str, tuple[str, str]] = {"none": ("tab:orange", "original (no assistance)"),
                                            "oracle": ("tab:green", "oracle"),
                                            "model": ("tab:blue", "assisted (model)")}


def result_payload(result: AvoidanceResult, *, provenance: Mapping[str, Any]) -> dict[str, Any]:
    """The JSON record: ``provenance`` (model, checkpoint, data and split hashes, seeds) plus the numbers."""
    per_sequence = [
        {"sequence_id": sid, "original_collision_step": result.outcomes["none"][i].original_collision_step,
         **{p: {"collision_step": o[i].collision_step, "steps": o[i].steps, "interventions": o[i].interventions,
               **({} if o[i].peak_probability is None else {"peak_probability": round(o[i].peak_probability, 4)})}
            for p, o in result.outcomes.items()}}
        for i, sid in enumerate(result.sequence_ids)]
    return {"schema_version": SCHEMA_VERSION, **provenance,
            "settings": {"delta_deg": result.delta_deg, "threshold": result.threshold, "side": result.side},
            "counts": {"sequences": len(result.sequence_ids),
                       "colliding": result.summaries["none"].avoided.total,
                       "non_colliding": result.summaries["none"].false_intervention.total},
            "policies": {p: s.as_dict() for p, s in result.summaries.items()},
            "sequences": per_sequence, "wall_s": result.wall_s}


def plot_sequence(plan: ScenePlan, outcomes: Sequence[SequenceOutcome], path: Path) -> Path:
    """Top-down plan with each policy's pelvis path, its start, heading arrow and collision (x)."""
    fig, ax = plt.subplots(figsize=(7, 6))
    draw_plan(ax, plan, alpha=0.5)
    for o in outcomes:
        color, label = POLICY_STYLE[o.policy]
        end = "collides" if o.collision_step is not None else "no collision"
        wide = o.policy == "none"          # under the others, so shared history shows as its border
        ax.plot(o.path[:, 0], o.path[:, 1], "-", color=color, lw=5 if wide else 1.8, alpha=0.7 if wide else 1.0,
                zorder=2 if wide else 3, label=f"{label}: {end}, {o.interventions} turns")
        if len(o.path) > 1:
            ax.annotate("", xy=o.path[-1], xytext=o.path[-2], arrowprops={"arrowstyle": "->", "color": color})
        if len(o.collision_xy):
            ax.plot(*o.collision_xy.mean(axis=0), "x", color=color, ms=12, mew=3)
    ax.plot(*outcomes[0].path[0], "s", color="black", ms=6, label="start")
    for name, color in HEIGHT_CLASSES:
        ax.add_patch(Rectangle((0, 0), 0, 0, color=color, alpha=0.5, label=name))
    lo = np.min([o.path.min(axis=0) for o in outcomes], axis=0) - 1.5
    hi = np.max([o.path.max(axis=0) for o in outcomes], axis=0) + 1.5
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    o = outcomes[0]
    ax.set_title(f"{o.sequence_id}: original collision at step {o.original_collision_step}", fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_examples(result: AvoidanceResult, plans: Mapping[str, ScenePlan], out_dir: Path, *, count: int,
                  seed: int = 0) -> list[Path]:
    """``count`` sequences, originally colliding ones first (drawn at random with ``seed``), one PNG each."""
    colliding = [i for i, o in enumerate(result.outcomes["none"]) if o.originally_colliding]
    others = [i for i in range(len(result.sequence_ids)) if i not in colliding]
    rng = np.random.default_rng(seed)
    chosen = [*rng.permutation(colliding).tolist(), *rng.permutation(others).tolist()][:count]
    paths = []
    for i in sorted(chosen):
        sid = result.sequence_ids[i]
        paths.append(plot_sequence(plans[_scene_of(sid)], [o[i] for o in result.outcomes.values()],
                                   out_dir / f"{sid}.png"))
    return paths


def _percent(rate: Mapping[str, Any], *, ci: bool) -> str:
    if rate["value"] is None:
        return "n/a"
    text = f"{100 * rate['value']:.1f}"
    if ci and rate["ci_low"] is not None:
        text += f" [{100 * rate['ci_low']:.1f}, {100 * rate['ci_high']:.1f}]"
    return f"{text} ({rate['count']}/{rate['total']})"


def _where(record: Mapping[str, Any]) -> str:
    """The table's split column: the split's name, or ``val`` for a run on the val subset."""
    return "val" if record["split"]["subset"] == "val" else record["split"]["name"]


def _scene_of(sequence_id: str) -> str:
    """``scene_<i>`` of a generated ``scene_<i>_seq_<k>`` id (without the simulator that parses it)."""
    return sequence_id.rsplit("_seq_", 1)[0]


def read_avoidance(path: Path) -> dict[str, Any]:
    """An ``avoidance.json`` in the current version's shape (a version-1 record gains what version 2 added)."""
    r = read_json(Path(path))
    if r.get("schema_version") not in READABLE_VERSIONS or "policies" not in r:
        raise BenchmarkError(f"{path} is not an avoidance result (schema version "
                             f"{r.get('schema_version')!r}; readable: {list(READABLE_VERSIONS)})")
    if r["schema_version"] == 1:
        r["settings"] = {**VERSION_1_SETTINGS, **r["settings"]}
        r["seeds"] = {**VERSION_1_SEEDS, **r.get("seeds", {})}
    return r


@dataclass(frozen=True, kw_only=True)
class PairedAvoided:
    """The model policy's avoided share in two avoidance results on the same sequences, compared."""

    colliding: int
    both: int
    first_only: int
    second_only: int
    #: second − first, as a share of the originally colliding sequences.
    difference: float
    ci_low: float | None
    ci_high: float | None
    unit: str

    def __str__(self) -> str:
        ci = "" if self.ci_low is None else f" [{100 * self.ci_low:+.1f}, {100 * self.ci_high:+.1f}]"
        return (f"second - first: {100 * self.difference:+.1f} points{ci} of {self.colliding} colliding sequences "
                f"(avoided by both {self.both}, by the first only {self.first_only}, by the second only "
                f"{self.second_only}; the interval resamples {self.unit}s)")


def paired_avoided(first: Path, second: Path, *, n_boot: int = 1000, seed: int = 0) -> PairedAvoided:
    """``second`` − ``first`` in the model policy's avoided share, with a paired 95 % percentile interval:
    both results are resampled with the same replicate weights, over the unit their intervals used
    (scenes, then sequences within them, on unseen scenes), so the interval is that of the difference."""
    records = [read_avoidance(first), read_avoidance(second)]
    units = {r["seeds"]["bootstrap_unit"] for r in records}
    if len(units) > 1:
        raise BenchmarkError(f"{first} and {second} resample different units ({', '.join(sorted(units))}); "
                             "re-run one with the other's bootstrap.unit")
    by_id = [{s["sequence_id"]: s for s in r["sequences"]} for r in records]
    if by_id[0].keys() != by_id[1].keys():
        raise BenchmarkError(f"{first} and {second} replay different sequences "
                             f"({len(by_id[0])} and {len(by_id[1])}); a paired comparison needs the same ones")
    ids = sorted(by_id[0])
    colliding = np.array([by_id[0][s]["original_collision_step"] is not None for s in ids])
    if not colliding.any():
        raise BenchmarkError(f"{first} holds no originally colliding sequence: nothing could be avoided")
    avoided = [np.array([colliding[k] and b[s]["model"]["collision_step"] is None for k, s in enumerate(ids)])
               for b in by_id]
    (unit,) = units
    clusters = np.unique([_scene_of(s) for s in ids], return_inverse=True)[1] if unit == "scene" else None
    gain = avoided[1].astype(np.float32) - avoided[0].astype(np.float32)
    ci = ratio_interval(replicate_weights(len(ids), n_boot=n_boot, seed=seed, clusters=clusters), gain, colliding)
    return PairedAvoided(colliding=int(colliding.sum()), both=int((avoided[0] & avoided[1]).sum()),
                         first_only=int((avoided[0] & ~avoided[1]).sum()),
                         second_only=int((avoided[1] & ~avoided[0]).sum()),
                         difference=float(gain.sum() / colliding.sum()), ci_low=None if ci is None else ci[0],
                         ci_high=None if ci is None else ci[1], unit=unit)


def avoidance_table(results: Sequence[Path]) -> str:
    """Markdown: one row per ``avoidance.json`` (sorted by split, model), beside the paper's share."""
    return _records_table([read_avoidance(path) for path in results])


def _records_table(records: list[dict[str, Any]]) -> str:
    records.sort(key=lambda r: (_where(r), r["model"]["name"], str(r["checkpoint"]), r["settings"]["delta_deg"],
                                r["settings"]["threshold"], r["settings"]["side"]))
    lines = ["| model | split | δ (°) | threshold | side | sequences | CI resamples | avoided % [95 % CI] "
             "| false intervention % | oracle avoided % | none avoided % | paper avoided % |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        p, split = r["policies"], _where(r)
        paper = PAPER_AVOIDED.get(split)
        lines.append(
            f"| {r['model']['name']} ({r['model']['views']}, {r['model']['modality']}) | {split} "
            f"| {r['settings']['delta_deg']:g} | {r['settings']['threshold']:g} | {r['settings']['side']} "
            f"| {r['counts']['sequences']} | {r['seeds']['bootstrap_unit']}s "
            f"| {_percent(p['model']['avoided'], ci=True)} | {_percent(p['model']['false_intervention'], ci=True)} "
            f"| {_percent(p['oracle']['avoided'], ci=False)} | {_percent(p['none']['avoided'], ci=False)} "
            f"| {'—' if paper is None else f'{100 * paper:.0f}'} |")
    return "\n".join(lines) + "\n"


def rate_text(rate: Rate) -> str:
    """One summary number for the console, e.g. ``25.0 [0.0, 75.0] (1/4)``."""
    return _percent(rate.as_dict(), ci=True)


def check_board_weights(records: Mapping[Path, Mapping[str, Any]], board: Path) -> None:
    """Refuse an avoidance result replayed with other weights than the board publishes for its row
    (``results/<row>.model.pt``): after a row is retrained its old replays would otherwise stay in the
    table beside the new numbers. A record without ``checkpoint_sha256`` (schema version 1) or of a model
    that has no row on the board is not compared."""
    from benchmark.atomic import sha256_file
    from benchmark.results.runs import ARTIFACT_NAMES, model_row_key

    published: dict[Path, str] = {}
    for path, record in records.items():
        used, model = record.get("checkpoint_sha256"), record["model"]
        if used is None:
            continue
        weights = board / RESULTS_DIR / ARTIFACT_NAMES["model"].format(row=model_row_key(model))
        if not weights.is_file():
            continue
        if weights not in published:
            published[weights] = sha256_file(weights)
        if published[weights] != used:
            raise BenchmarkError(
                f"{path} was replayed with weights sha256 {used[:12]}…, but the board's {weights.name} is "
                f"{published[weights][:12]}… (the row was retrained): replay it with its avoid.* settings, "
                f"`copilot-bench avoid model={model['name']} checkpoint={weights} data={record['data']['name']} "
                f"split={record['split']['name']}`, or delete it")


def publish_avoidance(runs_root: Path, leaderboards_root: Path) -> list[Path]:
    """Copy each run's ``avoidance.json`` to ``<data>/<protocol>/avoidance/<run>__<split>.json`` in the
    leaderboards, then write one ``avoidance.md`` per leaderboard folder from the copies alone, so the
    tables rebuild from committed files (a fresh clone has no ``runs_root``). Returns the tables written."""
    for found in sorted(runs_root.rglob(RESULT_FILE)) if runs_root.is_dir() else []:
        parts = found.relative_to(runs_root).parts
        if len(parts) != 5:
            raise BenchmarkError(f"{found}: an avoidance result under {runs_root} must lie at {RUN_LAYOUT} "
                                 "(where avoid puts it without out=); move or delete it")
        data, protocol, run, split, _ = parts
        copy = board_folder(leaderboards_root, data, protocol) / AVOIDANCE_DIR / f"{run}__{split}.json"
        atomic_write_bytes(copy, found.read_bytes())
    written = []
    for folder in sorted({p.parent for p in leaderboards_root.glob(f"*/*/{AVOIDANCE_DIR}/*.json")}):
        records = {path: read_avoidance(path) for path in sorted(folder.glob("*.json"))}
        check_board_weights(records, folder.parent)
        table = folder.parent / AVOIDANCE_TABLE
        atomic_write_bytes(table, _records_table(list(records.values())).encode())
        written.append(table)
    return written
