"""``copilot-bench avoid``: the closed-loop experiment on one checkpoint and split.

``copilot-bench avoid model=<adapter> checkpoint=<run> split=unseen_motions|unseen_scenes [data=<tier>]
[avoid.delta_deg=5] [avoid.threshold=0.5] [avoid.side=each_step|hold|coin] [avoid.subset=test|val]
[avoid.max_sequences=N] [avoid.figures=6] [out=DIR]``

Writes ``avoidance.json`` and ``avoidance/<sequence_id>.png`` into ``out`` or, by default, the
checkpoint's run folder under the split's name (where the runner puts ``result.json``), or under
``val`` for ``avoid.subset=val``: the subset on which the controller's settings may be chosen. A run
with controls other than the paper's goes to a folder named after them (:func:`result_folder`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from benchmark.atomic import refuse_overwrite, sha256_file, write_once_json
from benchmark.avoid.controller import DEFAULT_SIDE, check_model_for_avoid
from benchmark.avoid.experiment import (
    DEFAULT_DELTA_DEG,
    DEFAULT_THRESHOLD,
    AvoidanceResult,
    check_controls,
    run_avoidance,
)
from benchmark.avoid.report import FIGURE_DIR, RESULT_FILE, plot_examples, rate_text, result_payload
from benchmark.constants import SPLIT_TEST_SUBSET
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.eval.checkpoint import load_model, resolve_checkpoint
from benchmark.eval.context import DataSpec, adapter_name, prepare_data, split_name
from benchmark.eval.evaluate import bootstrap_unit, data_provenance, model_provenance, split_provenance

#: The settings that change what the controller does, and the short name a result folder gives each.
CONTROLS: dict[str, str] = {"delta_deg": "delta", "threshold": "threshold", "side": "side"}
#: ``avoid.subset``: the split's test subset, or the shared ``val`` subset (for choosing the controls).
AVOID_SUBSETS: tuple[str, ...] = ("test", "val")


@dataclass(frozen=True, kw_only=True)
class AvoidSettings:
    """The ``avoid:`` config section (in benchmark/conf/config.yaml)."""

    delta_deg: float = DEFAULT_DELTA_DEG
    threshold: float = DEFAULT_THRESHOLD
    side: str = DEFAULT_SIDE             # how the model policy picks its side (SIDE_RULES)
    max_sequences: int | None = None     # cap for quick runs: a seeded random subset of the test sequences
    figures: int = 6                     # top-down PNGs written (originally colliding sequences first)
    subset: str = "test"                 # the split's test sequences, or ``val`` to choose settings on

    @classmethod
    def from_config(cls, section: Any) -> AvoidSettings:
        raw = OmegaConf.to_container(section, resolve=True) if isinstance(section, DictConfig) else dict(section or {})
        valid = tuple(cls.__dataclass_fields__)
        for key in raw:
            if key not in valid:
                raise unknown_name("avoid setting", key, valid)
        s = cls(**raw)
        # fail fast, before any data is loaded
        check_controls(delta_deg=s.delta_deg, threshold=s.threshold, side=s.side)
        if s.max_sequences is not None and s.max_sequences < 1:
            raise BenchmarkError(f"avoid.max_sequences must be >= 1 or null, got {s.max_sequences}")
        if s.figures < 0:
            raise BenchmarkError(f"avoid.figures must be >= 0, got {s.figures}")
        if s.subset not in AVOID_SUBSETS:
            raise unknown_name("avoid.subset", s.subset, AVOID_SUBSETS)
        return s


def result_folder(where: str, settings: AvoidSettings) -> str:
    """``where`` (the split, or ``val``) and every control that differs from the paper's, e.g.
    ``unseen_scenes.side-hold``: a result made with other controls sits beside the paper's one
    instead of being refused as an overwrite of it."""
    paper = AvoidSettings()
    return where + "".join(f".{name}-{_text(getattr(settings, key))}" for key, name in CONTROLS.items()
                           if getattr(settings, key) != getattr(paper, key))


def _text(value: object) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def select_sequences(ids: list[str], max_sequences: int | None, *, seed: int) -> list[str]:
    """All ids, or a seeded random ``max_sequences`` of them (sorted, so runs are comparable)."""
    ordered = sorted(ids)
    if max_sequences is None or max_sequences >= len(ordered):
        return ordered
    rng = np.random.default_rng(seed)
    return sorted(ordered[i] for i in rng.choice(len(ordered), size=max_sequences, replace=False))


def check_checkpoint_model(ckpt: dict[str, Any], *, model_name: str, path: Path) -> None:
    """The checkpoint must hold the adapter the command line names."""
    trained = adapter_name(ckpt["model"])
    if trained != model_name:
        raise BenchmarkError(f"checkpoint {path} holds adapter {trained!r} but model={model_name!r} was given; "
                             f"pass model={trained}")


def check_checkpoint_data(ckpt: dict[str, Any], *, dataset: Any, split: Any, path: Path) -> None:
    """The checkpoint must be at the dataset's image size and, when it records one, trained on this dataset/split."""
    if int(ckpt["image_size"]) != dataset.image_size[0]:
        raise BenchmarkError(f"checkpoint {path} was trained at image size {ckpt['image_size']}, dataset "
                             f"{dataset.name!r} has {dataset.image_size[0]}")
    identity = ckpt.get("meta", {}).get("identity")
    if identity and (identity.get("labels_sha256") != dataset.labels_sha256
                     or identity.get("split_sha256") != split.sha256):
        raise BenchmarkError(
            f"checkpoint {path} was trained on dataset {identity.get('dataset')!r} (labels sha256 "
            f"{str(identity.get('labels_sha256'))[:12]}, split sha256 {str(identity.get('split_sha256'))[:12]}), "
            f"not on {dataset.name!r} (labels {dataset.labels_sha256[:12]}, split {split.sha256[:12]})")


def avoid_command(cfg: DictConfig) -> Path:
    """Run the experiment for ``cfg.checkpoint`` on ``cfg.split``; returns the written avoidance.json."""
    from benchmark.results.provenance import provenance

    started = time.perf_counter()
    settings = AvoidSettings.from_config(cfg.get("avoid", {}))
    split = split_name(cfg)
    if not cfg.checkpoint:
        raise BenchmarkError("avoid needs checkpoint=<run folder or model.pt>")
    ckpt_file = resolve_checkpoint(cfg.checkpoint)
    adapter, ckpt = load_model(ckpt_file)
    model_name = str(cfg.model.name)
    check_checkpoint_model(ckpt, model_name=model_name, path=ckpt_file)
    check_model_for_avoid(adapter, model_name)      # fail fast: prepare_data may generate the dataset
    context = prepare_data(DataSpec.of(cfg))
    check_checkpoint_data(ckpt, dataset=context.dataset, split=context.split, path=ckpt_file)
    on_val = settings.subset == "val"
    out_dir = Path(cfg.out) if cfg.out else ckpt_file.parent / result_folder("val" if on_val else split, settings)
    result_path = out_dir / RESULT_FILE
    refuse_overwrite(result_path, hint="delete it or pass out=DIR")
    subset = "val" if on_val else SPLIT_TEST_SUBSET[split]
    ids = select_sequences(context.split.subset(subset), settings.max_sequences, seed=int(cfg.seed))
    unit = bootstrap_unit(cfg, subset=subset, split=context.split)
    torch.set_num_threads(1)     # one step at a time, batch 1: threads only add contention
    result = run_avoidance(adapter, context.dataset, ids, delta_deg=settings.delta_deg,
                           threshold=settings.threshold, side=settings.side, n_boot=int(cfg.bootstrap.replicates),
                           seed=int(cfg.bootstrap.seed), unit=unit, coin_seed=int(cfg.seed))
    figures = plot_examples(result, context.dataset.scene_plans(), out_dir / FIGURE_DIR, count=settings.figures,
                            seed=int(cfg.seed))
    payload = result_payload(result, provenance={
        "model": model_provenance(ckpt["model"]),
        "checkpoint": str(ckpt_file),
        "checkpoint_sha256": sha256_file(ckpt_file),
        "data": data_provenance(context.dataset),
        "split": split_provenance(split, subset, context.split),
        "max_sequences": settings.max_sequences,
        "seeds": {"seed": int(cfg.seed), "bootstrap_seed": int(cfg.bootstrap.seed),
                  "bootstrap_replicates": int(cfg.bootstrap.replicates), "bootstrap_unit": result.bootstrap_unit},
        "figures": [str(p.relative_to(out_dir)) for p in figures],
        "total_wall_s": round(time.perf_counter() - started, 2),
        "provenance": provenance()})
    write_once_json(result_path, payload)
    print(summary_text(result, model_name=model_name, split=split))
    print(result_path)
    return result_path


def summary_text(result: AvoidanceResult, *, model_name: str, split: str) -> str:
    lines = [f"avoid {model_name} on {split}: {len(result.sequence_ids)} sequences, "
             f"delta {result.delta_deg:g} deg, threshold {result.threshold:g}, side {result.side}, "
             f"{result.wall_s:.0f} s"]
    for policy, s in result.summaries.items():
        mean = s.mean_interventions_colliding
        lines.append(f"  {policy:<6} avoided {rate_text(s.avoided)}  false interventions "
                     f"{rate_text(s.false_intervention)}  turns/colliding seq "
                     f"{'n/a' if mean is None else f'{mean:.1f}'}")
    return "\n".join(lines)
