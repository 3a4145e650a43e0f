"""The CPU training recipe, measured one change at a time on ``val`` only (docs/protocol.md).

Each variant is a list of Hydra overrides on top of ``protocol=cpu`` on the tier it names
(``data``: synth_small unless it says otherwise); the script trains it
(never touching a test subset), then records the validation summary that selection would see:
the best epoch under the variant's monitor and val col AUROC / Col / F1@4 there, plus the wall
time. Trainings live under ``--runs`` (one folder per variant) and are reused when finished, so
an interrupted campaign continues where it stopped; the summaries go to ``--out`` as JSON.

    .venv/bin/python research/recipe.py --model copilot_3d_st --views root before norm init ...
    .venv/bin/python research/recipe.py --model copilot_3d_st --views root --seed 1 scenes ...
    .venv/bin/python research/recipe.py --table           # the Markdown table of every summary
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

#: Every lever a variant sets, spelled out in full, so a variant names the same training whatever
#: the committed defaults are. ``OLD`` is the protocol before this recipe: raw inputs, PyTorch's
#: default init, weight decay on every parameter, selection by the total val loss over 256 windows.
OLD = {"input_norm": False, "init_std": 0.0, "decay_all": True, "monitor": "val/loss", "val_batches": 8,
       "col": 1.0, "joint": 1.0, "lr": 5e-4, "epochs": 6, "size": {}, "pretrained": False, "backbone": None,
       "joint_pos": 1.0, "init_lr_scale": 1.0, "init": None, "map": 1.0, "color": 0.0, "shuffle": 0.0,
       "data": "synth_small"}
#: sha256 prefixes of the backbones shipped so far (``SHIPPED_INIT``): a variant that starts from the
#: shipped file names the one it was measured with, so it cannot silently re-train from another.
BACKBONE_3K, BACKBONE_12K, BACKBONE_JOINT_3K = "f427e3f7", "a1e97d6c", "ddff80fa"
#: The joint backbone pretrained with the RGB channels permuted in half of its clips (not shipped).
BACKBONE_JOINT_3K_SHUFFLE = "6f611d0b"
#: The joint backbone pretrained on the training subset and the 120 scenes of synth_pretrain.
BACKBONE_JOINT_3K_CORPUS = "ef8de67c"
#: A backbone that is not the adapter's shipped file starts a training through ``model.init`` (the
#: ``init`` lever), with its sha256 prefix as ``backbone``; each such file -> the
#: ``copilot-bench pretrain`` settings that make it (with ``out=`` the file).
JOINT_3K = "baselines/weights/timesformer_jointst_simdepth_cpu.pyth"
JOINT_3K_SHUFFLE = "baselines/weights/timesformer_jointst_simdepth_shuffle0.5_cpu.pyth"
JOINT_3K_CORPUS = "baselines/weights/timesformer_jointst_simdepth_corpus_cpu.pyth"
_JOINT = "model=copilot_4d_stv_full data=synth_small pretrain.steps=3000"
INIT_FILES = {JOINT_3K: _JOINT, JOINT_3K_SHUFFLE: f"{_JOINT} pretrain.shuffle=0.5",
              JOINT_3K_CORPUS: f"{_JOINT} pretrain.corpus=synth_pretrain"}
#: The backbones this checkout still holds, by sha256 prefix: a variant measured when its adapter
#: shipped one of them starts from it through ``model.init`` once the adapter ships another (3D ST
#: and 4D full shipped the divided file until the joint one replaced it), so it re-makes the same training.
BACKBONE_FILES = {BACKBONE_3K: "baselines/weights/timesformer_divst_simdepth_cpu.pyth", BACKBONE_JOINT_3K: JOINT_3K}
#: Variant name -> the levers it changes from OLD; each row adds one change to one above it.
VARIANTS: dict[str, dict] = {
    "before": {},
    "norm": {"input_norm": True},
    "norm_init": {"input_norm": True, "init_std": 0.02},
    "norm_init_nodecay": {"input_norm": True, "init_std": 0.02, "decay_all": False},
    "recipe": {"input_norm": True, "init_std": 0.02, "decay_all": False, "monitor": "val/col", "val_batches": 1.0},
}
_R = VARIANTS["recipe"]
VARIANTS.update({
    "recipe_joint0.1": {**_R, "joint": 0.1},
    "recipe_lr1e-3": {**_R, "lr": 1e-3},
    "recipe_4x": {**_R, "epochs": 24},
    "recipe_col5": {**_R, "col": 5.0},
    "recipe_col5_lr1e-3": {**_R, "col": 5.0, "lr": 1e-3},
    # The init and decay changes taken back out again, to see whether each earns its place.
    "recipe_col5_lr1e-3_noinit": {**_R, "col": 5.0, "lr": 1e-3, "init_std": 0.0},
    "recipe_col5_lr1e-3_decayall": {**_R, "col": 5.0, "lr": 1e-3, "decay_all": True},
    # The committed protocol=cpu: what survived (input_norm, full-val selection on val/col, col 5, lr 1e-3).
    "final": {**_R, "col": 5.0, "lr": 1e-3, "init_std": 0.0, "decay_all": True},
    "final_nonorm": {**_R, "col": 5.0, "lr": 1e-3, "init_std": 0.0, "decay_all": True, "input_norm": False},
})
_F = VARIANTS["final"]
#: Capacity levers on top of the committed protocol: the ``cpu`` size preset's fields
#: (``baselines.common.TransformerSize``) overridden one at a time.
VARIANTS.update({
    "final_patch4": {**_F, "size": {"patch": 4}},
    "final_depth4": {**_F, "size": {"depth": 4}},
    "final_dim192": {**_F, "size": {"dim": 192, "heads": 4}},
    "final_lr3e-3": {**_F, "lr": 3e-3},
    "final_sincos": {**_F, "size": {"pos_init": "sincos"}},
    # A diagnostic, not a candidate: no attention block at all (patch embedding, mean pool, head).
    "final_depth0": {**_F, "size": {"depth": 0}},
    # The start the committed protocol=cpu adds: the shipped simulator-pretrained backbone
    # (baselines/backbone.py; Time2Col ships none, so for it this is ``final``).
    "shipped": {**_F, "pretrained": "shipped", "backbone": BACKBONE_3K},
    # Fine-tuning from the backbone at other learning rates.
    "shipped_lr3e-4": {**_F, "pretrained": "shipped", "backbone": BACKBONE_3K, "lr": 3e-4},
    "shipped_lr1e-4": {**_F, "pretrained": "shipped", "backbone": BACKBONE_3K, "lr": 1e-4},
    # The weight of a colliding joint's BCE (F1@N thresholds each joint at 0.5).
    "shipped_jointpos2": {**_F, "pretrained": "shipped", "backbone": BACKBONE_3K, "joint_pos": 2.0},
    "shipped_jointpos3": {**_F, "pretrained": "shipped", "backbone": BACKBONE_3K, "joint_pos": 3.0},
    # ... with the joint term halved, so its share of the backbone's gradient stays about as before.
    "shipped_jointpos2_joint0.5": {**_F, "pretrained": "shipped", "backbone": BACKBONE_3K, "joint_pos": 2.0,
                                   "joint": 0.5},
    "shipped_jointpos3_joint0.5": {**_F, "pretrained": "shipped", "backbone": BACKBONE_3K, "joint_pos": 3.0,
                                   "joint": 0.5},
    # The 4x longer pretraining (12,000 steps, measured as the shipped file; not shipped: docs/protocol.md)
    # and the joint term's weight on top of it.
    "shipped12k": {**_F, "pretrained": "shipped", "backbone": BACKBONE_12K},
    "shipped12k_joint5": {**_F, "pretrained": "shipped", "backbone": BACKBONE_12K, "joint": 5.0},
})
#: protocol=cpu of session 7 (12 epochs; its control is the leaderboard training of that session).
_C = {**_F, "pretrained": "shipped", "backbone": BACKBONE_3K, "joint_pos": 2.0, "joint": 0.5, "epochs": 12}
VARIANTS.update({
    "cpu12": _C,
    # The tensors the backbone gave train at a third of the lr, heads and view embeddings at the full
    # one: the committed protocol=cpu since session 8.
    "cpu12_lrs0.3": {**_C, "init_lr_scale": 0.3},
    # The same at the 6-epoch budget before session 7: does a gentler fine-tune buy what 6 more epochs buy?
    "shipped_jointpos2_joint0.5_lrs0.3": {**_C, "epochs": 6, "init_lr_scale": 0.3},
})
_L = VARIANTS["cpu12_lrs0.3"]
VARIANTS.update({
    # The adapters with joint attention (3D ST, 4D full) from a backbone pretrained with joint attention.
    "cpu12_lrs0.3_joint3k": {**_L, "init": JOINT_3K, "backbone": BACKBONE_JOINT_3K},
    # ... with the map term doubled: the paper's model's map KL (2.74 on unseen scenes) against its 2.0 target.
    "cpu12_lrs0.3_joint3k_map2": {**_L, "init": JOINT_3K, "backbone": BACKBONE_JOINT_3K, "map": 2.0},
})
#: The committed protocol=cpu since f69361e for 3D ST and 4D full (the joint backbone is their
#: SHIPPED_INIT; named here through ``init``, so the variants keep it whatever ships next).
_J = VARIANTS["cpu12_lrs0.3_joint3k"]
VARIANTS.update({
    # Training clips recoloured (benchmark/train/augment.py): the RGB rows lost Col on unseen scenes
    # with the joint backbone, and scenes differ in colours and textures. Per-channel gains and a shift;
    # the channels permuted in half of the clips.
    "cpu12_lrs0.3_joint3k_color0.4": {**_J, "color": 0.4},
    "cpu12_lrs0.3_joint3k_shuffle0.5": {**_J, "shuffle": 0.5},
    # ... and in the backbone's pretraining instead (copilot-bench pretrain pretrain.shuffle=0.5).
    "cpu12_lrs0.3_joint3kshuffle": {**_J, "init": JOINT_3K_SHUFFLE, "backbone": BACKBONE_JOINT_3K_SHUFFLE},
    # ... and pretrained on 151 scenes instead of 31: the training subset plus the pretraining corpus
    # synth_pretrain (copilot-bench pretrain pretrain.corpus=synth_pretrain), whose scenes are none of the benchmark's.
    "cpu12_lrs0.3_joint3kcorpus": {**_J, "init": JOINT_3K_CORPUS, "backbone": BACKBONE_JOINT_3K_CORPUS},
})

#: The joint backbone pretrained on synth_scenes' 112 training scenes as synth_small's was, and the
#: same pretext with the RGB channels permuted in half of its clips, which the tier ships for 3D ST and
#: 4D full (its ``SHIPPED_INIT``, docs/protocol.md).
SCENES_JOINT = "baselines/weights/timesformer_jointst_simdepth_synth_scenes_plain_cpu.pyth"
SCENES_JOINT_SHUFFLE = "baselines/weights/timesformer_jointst_simdepth_synth_scenes_cpu.pyth"
#: ... and pretrained on the training scenes and synth_pretrain's 120 (232 rooms).
SCENES_JOINT_CORPUS = "baselines/weights/timesformer_jointst_simdepth_synth_scenes_corpus_cpu.pyth"
BACKBONE_SCENES_JOINT, BACKBONE_SCENES_JOINT_SHUFFLE, BACKBONE_SCENES_JOINT_CORPUS = "68fadc66", "026ea1b6", "d5d35cc4"
_SCENES = "model=copilot_4d_stv_full data=synth_scenes pretrain.steps=3000"
INIT_FILES.update({SCENES_JOINT: _SCENES, SCENES_JOINT_SHUFFLE: f"{_SCENES} pretrain.shuffle=0.5",
                   SCENES_JOINT_CORPUS: f"{_SCENES} pretrain.corpus=synth_pretrain"})
#: The synth_scenes board's recipe (protocol=cpu as committed, chosen on synth_small's val), and the
#: levers aimed at scene generalisation, which synth_small's val could not reward, measured again
#: on synth_scenes' 16 held-out val scenes.
_S = {**_J, "data": "synth_scenes", "init": SCENES_JOINT, "backbone": BACKBONE_SCENES_JOINT}
VARIANTS.update({
    "scenes": _S,
    "scenes_shuffle0.5": {**_S, "shuffle": 0.5},
    "scenes_color0.4": {**_S, "color": 0.4},
    # The gentler fine-tune taken back out: every tensor at the full lr.
    "scenes_lrs1": {**_S, "init_lr_scale": 1.0},
    "scenes_joint3kshuffle": {**_S, "init": SCENES_JOINT_SHUFFLE, "backbone": BACKBONE_SCENES_JOINT_SHUFFLE},
    "scenes_joint3kcorpus": {**_S, "init": SCENES_JOINT_CORPUS, "backbone": BACKBONE_SCENES_JOINT_CORPUS},
    # Both permutations, the fine-tune's and the pretext's, together.
    "scenes_shuffle0.5_joint3kshuffle": {**_S, "shuffle": 0.5, "init": SCENES_JOINT_SHUFFLE,
                                         "backbone": BACKBONE_SCENES_JOINT_SHUFFLE},
})


def levers_of(variant: str) -> dict:
    """Every lever of a variant, those it leaves at ``OLD`` included."""
    return {**OLD, **VARIANTS[variant]}


def lever_overrides(levers: dict, model: str) -> list[str]:
    """Hydra overrides that set every lever (Time2Col has no transformer init option); ``init``
    is the variant's ``init_file``."""
    v = {**OLD, **levers}
    out = [f"data={v['data']}", f"+model.options.input_norm={str(v['input_norm']).lower()}",
           f"+protocol.optimizer.decay_all={str(v['decay_all']).lower()}",
           f"protocol.monitor.metric={v['monitor']}", "protocol.monitor.mode=min",
           f"protocol.limit_val_batches={v['val_batches']}", f"protocol.loss_weights.col={v['col']}",
           f"protocol.loss_weights.joint={v['joint']}", f"protocol.optimizer.lr={v['lr']}",
           f"protocol.max_epochs={v['epochs']}", f"protocol.pretrained={str(v['pretrained']).lower()}",
           f"protocol.loss_weights.joint_pos={v['joint_pos']}", f"protocol.loss_weights.map={v['map']}",
           *([f"model.init={v['init']}"] if v["init"] else []),
           *(f"+model.options.{k}={x}" for k, x in v["size"].items()),
           # Absent means off, so every variant measured before the lever keeps its resolved protocol.
           *(f"+protocol.augment.{k}={v[k]}" for k in ("color", "shuffle") if v[k]),
           # Absent means 1: a variant at 1 deletes the key protocol=cpu sets (tested), which keeps the
           # resolved protocol of every variant measured before the lever existed.
           (f"protocol.optimizer.init_lr_scale={v['init_lr_scale']}" if v["init_lr_scale"] != 1.0
            else "~protocol.optimizer.init_lr_scale")]
    return out if model == "time2col" else [*out, f"+model.options.init_std={v['init_std']}"]


def _sha8(path: Path) -> str:
    from benchmark.atomic import sha256_file

    return sha256_file(path)[:8] if path.is_file() else "missing"


def init_file(variant: str, shipped: Path | None) -> str | None:
    """The ``model.init`` a variant trains with: its ``init`` lever, else the committed file of the
    shipped backbone it was measured with where its adapter now ships another (``BACKBONE_FILES``);
    None where it starts from the adapter's ``SHIPPED_INIT`` (``shipped``; a missing one is refused
    by ``check_backbone``) or at random."""
    levers = levers_of(variant)
    if levers["init"] or levers["backbone"] is None or shipped is None:
        return levers["init"]
    moved = BACKBONE_FILES.get(levers["backbone"])
    return moved if moved and _sha8(shipped) not in (levers["backbone"], "missing") else None


def check_backbone(variant: str, shipped: Path | None) -> None:
    """Refuse a variant measured with another backbone than the one in this checkout: its
    ``init_file``, else the adapter's ``SHIPPED_INIT`` (``shipped``; None where it ships none and
    starts at random)."""
    levers = levers_of(variant)
    want, init = levers["backbone"], init_file(variant, shipped)
    shipped = Path(init) if init else shipped
    if want is None or shipped is None:
        return
    have = _sha8(shipped)
    if have == want:
        return
    what, fix = (("backbone", f"make it with copilot-bench pretrain {INIT_FILES[init]} out={shipped}")
                 if init in INIT_FILES else
                 ("shipped backbone", f"check out a revision that ships {want} to re-make it "
                                      f"(backbones: 3k {BACKBONE_3K}, 12k {BACKBONE_12K})"))
    raise SystemExit(f"error: variant {variant!r} was measured with the {what} {want}, but {shipped} is {have}; {fix}")


def overrides_for(variant: str, model: str, views: str | None, model_keys: tuple[str, ...] = ()) -> list[str]:
    """``model_keys``: further ``KEY=VALUE`` settings of the model (``map=false``, ``modality=depth``)."""
    from benchmark.registry import get_adapter_factory

    init = init_file(variant, getattr(get_adapter_factory(model), "SHIPPED_INIT", None))
    return [f"model={model}", *([f"model.views={views}"] if views else []), *(f"model.{k}" for k in model_keys),
            "protocol=cpu",
            *lever_overrides({**VARIANTS[variant], "init": init}, model)]


def summaries_folder(variant: str) -> Path:
    """Where a variant's summary is kept by default: in its tier's board."""
    from benchmark.conf import default_path
    from benchmark.results.publish import board_folder

    return board_folder(default_path("leaderboards"), levers_of(variant)["data"], "cpu") / "recipe"


def run_tag(variant: str, *, model: str, views: str | None, model_keys: tuple[str, ...] = (), seed: int = 0) -> str:
    """A training's folder and summary name; seed 0 keeps the name the variant was measured with."""
    return ("-".join([model, views or "default", *(k.replace("=", "_") for k in model_keys)]) + f"__{variant}"
            + (f"__seed{seed}" if seed else ""))


def train_variant(variant: str, *, model: str, views: str | None, runs: Path, out: Path,
                  model_keys: tuple[str, ...] = (), seed: int = 0) -> dict:
    """``seed``: another training of the same variant (``run_tag`` names it)."""
    from hydra import compose, initialize_config_module

    from benchmark.eval.context import prepare_data
    from benchmark.registry import get_adapter_factory
    from benchmark.train.runner import resolve_run, train_or_reuse

    check_backbone(variant, getattr(get_adapter_factory(model), "SHIPPED_INIT", None))
    tag = run_tag(variant, model=model, views=views, model_keys=model_keys, seed=seed)
    with initialize_config_module("benchmark.conf", version_base="1.3"):
        cfg = compose("config", overrides=[*overrides_for(variant, model, views, model_keys), f"seed={seed}",
                                           f"paths.runs={runs / tag}"])
    spec = resolve_run(cfg)
    context = prepare_data(spec.data)
    started = time.perf_counter()
    _, record = train_or_reuse(spec, context)
    summary = {"variant": variant, "model": model, "views": views,
               **({"model_keys": list(model_keys)} if model_keys else {}), **({"seed": seed} if seed else {}),
               "levers": levers_of(variant),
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


#: research/distill_probe.py's reports share the summaries' folder; they are no variants.
DISTILL_PREFIX = "distill_probe__"


def _cell(summary: dict, key: str, spec: str, scale: float = 1.0) -> str:
    return "—" if summary.get(key) is None else format(summary[key] * scale, spec)


def table(out: Path) -> str:
    rows = ["| model | views | variant | seed | best epoch | val col BCE | val col AUROC | val Col | val F1@4 "
            "| still improving | train s |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for f in sorted(out.glob("*.json")):
        if f.name.startswith(DISTILL_PREFIX):
            continue
        s = json.loads(f.read_text())
        c = s.get("convergence") or {}
        shown = " ".join([s["views"] or "default", *s.get("model_keys", [])])
        bce = _cell(c, "best_value", ".3f") if c.get("monitor") == "val/col" else "—"
        rows.append(f"| {s['model']} | {shown} | {s['variant']} | {s.get('seed', 0)} | {c.get('best_epoch')} | "
                    f"{bce} | {_cell(c, 'best_col_auroc', '.3f')} | "
                    f"{_cell(c, 'best_col_acc', '.1f', 100)} | {_cell(c, 'best_f1@4', '.1f', 100)} | "
                    f"{c.get('still_improving')} | {s['train_wall_s']} |")
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("variants", nargs="*", help=f"any of: {', '.join(VARIANTS)}")
    parser.add_argument("--model", default="copilot_3d_st")
    parser.add_argument("--views", default=None)
    parser.add_argument("--model-key", action="append", default=[], metavar="KEY=VALUE",
                        help="a further model setting, e.g. map=false or modality=depth (repeatable)")
    parser.add_argument("--runs", type=Path, default=Path("runs-recipe"))
    parser.add_argument("--seed", type=int, default=0, help="the training's seed (another draw of each variant)")
    parser.add_argument("--out", type=Path, default=None,
                        help="where the summaries go (default: leaderboards/<the variant's tier>/cpu/recipe)")
    parser.add_argument("--table", action="store_true",
                        help="print the summaries of --out as a Markdown table (default: the first variant's tier)")
    parser.add_argument("--stats", type=Path, metavar="DATASET", help="print input statistics of a dataset folder")
    args = parser.parse_args()
    bad = [k for k in args.model_key if "=" not in k or not k.partition("=")[0] or not k.partition("=")[2]]
    if bad:
        parser.error(f"--model-key {bad[0]!r} is not KEY=VALUE (e.g. map=false, modality=depth)")
    unknown = [v for v in args.variants if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variant {unknown[0]!r}; valid: {', '.join(VARIANTS)}")
    for variant in args.variants:
        train_variant(variant, model=args.model, views=args.views, runs=args.runs,
                      out=args.out or summaries_folder(variant), model_keys=tuple(args.model_key), seed=args.seed)
    if args.stats:
        print(json.dumps(input_stats(args.stats)))
    if args.table:
        # ``before`` is OLD itself, so with no variant named the table is synth_small's.
        print(table(args.out or summaries_folder(args.variants[0] if args.variants else "before")))


if __name__ == "__main__":
    main()
