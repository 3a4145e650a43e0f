"""Predict a split with an adapter and write the run's evaluation folder (``<split>/`` of a run).

``run`` evaluates the adapter it trained or reused; ``figures``, ``avoid`` and ``predict`` read
the checkpoint and the provenance records written here.
"""
from __future__ import annotations

import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm.auto import tqdm

from benchmark.atomic import atomic_write_bytes, reserved_memmap
from benchmark.constants import NUM_JOINTS, SPLIT_TEST_SUBSET
from benchmark.eval.context import (
    DataContext,
    LoaderSettings,
    adapter_name,
    model_config,
    split_name,
    window_loader,
)
from benchmark.eval.decision import FIXED, JointDecision, decision_setting
from benchmark.results.runs import CHECKPOINT_FROM_EVAL, CONFIG_FILE, DECISION_NAME, RunPaths


def model_provenance(model: Mapping[str, Any]) -> dict[str, Any]:
    """The model fields ``result.json`` and ``avoidance.json`` record.

    A key a hand-written checkpoint config lacks reads as None, except ``map``: the registry's default, true."""
    return {"name": adapter_name(model), "views": model.get("views"), "modality": model.get("modality"),
            "map": bool(model.get("map", True)), "size": model.get("size")}


def data_provenance(dataset: Any) -> dict[str, Any]:
    """Which dataset (format version and hashes) a result was computed on: the hashes the open checked."""
    return {"name": dataset.name, "version": dataset.meta["format_version"], "dataset_hash": dataset.dataset_sha256,
            "labels_hash": dataset.labels_sha256, "frames_hash": dataset.frames_sha256}


def split_provenance(name: str, subset: str, split: Any) -> dict[str, Any]:
    """Which split file (and its test subset) a result was computed on."""
    return {"name": name, "subset": subset, "file": split.path.name, "sha256": split.sha256}


#: The trainer settings that can change a number (devices and precision change the arithmetic,
#: ``deterministic`` the kernels); logging settings do not.
TRAINER_IDENTITY: tuple[str, ...] = ("accelerator", "devices", "num_nodes", "strategy", "precision", "deterministic")


def trainer_settings(cfg: DictConfig) -> dict[str, Any] | None:
    """The ``TRAINER_IDENTITY`` keys of ``cfg.trainer`` (None for a config.yaml without a trainer section)."""
    trainer = cfg.get("trainer")
    if trainer is None:
        return None
    return {k: OmegaConf.to_container(trainer, resolve=True).get(k) for k in TRAINER_IDENTITY}


#: ``bootstrap.unit``: what a replicate resamples, or ``auto`` (scenes where they are what varies).
BOOTSTRAP_UNITS: tuple[str, ...] = ("auto", "sequence", "scene")


def bootstrap_unit(cfg: DictConfig, *, subset: str, split: Any) -> str:
    """The unit the bootstrap resamples for ``subset`` of ``split``: ``bootstrap.unit``, where ``auto``
    means scenes (then sequences within them) on ``test_unseen_scenes`` of a v2 split — whose 20+ test
    scenes make that informative, docs/metrics.md — and sequences elsewhere (v1 splits, as their
    committed boards were scored). A config.yaml written before the setting existed resampled sequences."""
    return resolve_unit(str(cfg.bootstrap.get("unit", "sequence")), subset=subset, split=split)


def resolve_unit(setting: str, *, subset: str, split: Any) -> str:
    """``setting`` (a ``BOOTSTRAP_UNITS`` value) made concrete for ``subset`` of ``split`` (see bootstrap_unit)."""
    if setting != "auto":
        return setting
    return "scene" if subset == "test_unseen_scenes" and getattr(split, "version", 1) >= 2 else "sequence"


def run_settings(cfg: DictConfig) -> dict[str, Any]:
    """The resolved settings a result depends on besides its folder's name: the whole protocol, the
    model config (protocol size filled in) and the code that builds it (``registry.adapter_code``),
    the trainer settings that change numbers, the seed, the bootstrap and the joint decision rule."""
    protocol = OmegaConf.to_container(cfg.protocol, resolve=True)
    bootstrap = cfg.get("bootstrap")  # absent from a config.yaml older than the bootstrap settings
    from benchmark.registry import adapter_code

    model = model_config(cfg)
    return {"protocol": protocol, "model": model, "adapter_code": adapter_code(model), "trainer": trainer_settings(cfg),
            "seed": cfg.get("seed"), "joint_decision": decision_setting(cfg.get("joint_decision")),
            "bootstrap": None if bootstrap is None else {"unit": "sequence",
                                                         **OmegaConf.to_container(bootstrap, resolve=True)}}


@dataclass(frozen=True, kw_only=True)
class RunEvaluation:
    """What evaluating a run's test subset reads, resolved from its config once (``RunEvaluation.of``)."""

    split: str
    subset: str
    model: dict[str, Any]
    protocol: str
    seed: int
    eval_batch_size: int
    loader: LoaderSettings
    replicates: int
    bootstrap_seed: int
    #: ``bootstrap.unit`` as set (``auto`` is made concrete per subset by ``resolve_unit``).
    bootstrap_unit: str
    joint_decision: str
    runs: Path
    #: ``run_settings`` of the config: what a finished result is reused under.
    settings: dict[str, Any]
    #: The resolved config, written beside the predictions.
    config_text: str

    @staticmethod
    def of(cfg: DictConfig) -> RunEvaluation:
        split, settings = split_name(cfg), run_settings(cfg)
        return RunEvaluation(
            split=split, subset=SPLIT_TEST_SUBSET[split], model=settings["model"], protocol=str(cfg.protocol.name),
            seed=int(cfg.seed), eval_batch_size=int(cfg.protocol.eval_batch_size), loader=LoaderSettings.of(cfg),
            replicates=int(cfg.bootstrap.replicates), bootstrap_seed=int(cfg.bootstrap.seed),
            bootstrap_unit=str(cfg.bootstrap.get("unit", "sequence")),
            joint_decision=decision_setting(cfg.get("joint_decision")), runs=Path(str(cfg.paths.runs)),
            settings=settings, config_text=OmegaConf.to_yaml(cfg, resolve=True))


def artifact_hashes(eval_dir: Path, *, decision: JointDecision) -> dict[str, dict[str, str]]:
    """The predictions, their KL terms (a model with maps), the weights and (where one was applied) the
    fitted joint decision behind a result, by path relative to it and sha256."""
    from benchmark.atomic import sha256_file
    from benchmark.results.scoring import KL_TERMS_FILE, PREDICTIONS_FILE

    files = {"predictions": PREDICTIONS_FILE, "model": CHECKPOINT_FROM_EVAL, "kl_terms": KL_TERMS_FILE}
    if decision.rule != "fixed":
        files["decision"] = f"../{DECISION_NAME}"
    return {k: {"file": f, "sha256": sha256_file(eval_dir / f)} for k, f in files.items() if (eval_dir / f).is_file()}


@torch.inference_mode()
def predict(adapter: torch.nn.Module, loader: torch.utils.data.DataLoader, *, maps_path: Path | None,
            desc: str = "evaluate") -> tuple[pd.DataFrame, Any]:
    """Run the adapter over a loader; returns predictions and the per-window KL terms.

    Maps are streamed into a float16 ``.npy`` memmap (written under a temporary name and
    renamed by the caller's atomic step) so evaluation never holds all maps in memory.
    """
    from benchmark.contract import call_adapter, map_probs
    from benchmark.metrics import KLTerms, kl_terms

    adapter.eval()
    data = loader.dataset
    n = len(data)
    ids: list[str] = []
    col_prob = np.empty(n, dtype=np.float64)
    joint_prob = np.empty((n, NUM_JOINTS), dtype=np.float64)
    kl_sum = np.zeros(n, dtype=np.float64)
    kl_count = np.zeros(n, dtype=np.int64)
    kl_uniform = np.zeros(n, dtype=np.float64)
    maps = None
    offset = 0
    for batch in tqdm(loader, desc=desc, unit="batch", leave=False):
        out = call_adapter(adapter, batch["frames"])
        b = batch["frames"].shape[0]
        ids.extend(batch["sample_id"])
        col_prob[offset:offset + b] = torch.sigmoid(out.col_logit.float()).numpy()
        joint_prob[offset:offset + b] = torch.sigmoid(out.joint_logits.float()).numpy()
        if out.map_logits is not None:
            probs = map_probs(out.map_logits)
            prob = probs.numpy()
            terms = kl_terms(batch["map"].numpy(), prob, batch["map_valid"].numpy())
            kl_sum[offset:offset + b] = terms.sum
            kl_count[offset:offset + b] = terms.count
            kl_uniform[offset:offset + b] = terms.uniform
            if maps_path is not None:
                if maps is None:
                    maps = reserved_memmap(maps_path, dtype=np.float16, shape=(n, *prob.shape[1:]))
                # torch's float16 cast gives numpy's bits for every non-NaN float32 (checked exhaustively,
                # docs/protocol.md) at a fraction of the time: numpy's is slow on subnormal probabilities.
                maps[offset:offset + b] = probs.half().numpy()
        offset += b
    if maps is not None:
        maps.flush()
        del maps
    predictions = pd.DataFrame({"sample_id": ids, "col_prob": col_prob, "joint_prob": list(joint_prob)})
    kl = KLTerms(sum=kl_sum, count=kl_count, uniform=kl_uniform) if kl_count.any() else None
    return predictions, kl


def joint_decision_for(spec: RunEvaluation, paths: RunPaths, context: DataContext,
                       adapter: torch.nn.Module) -> JointDecision:
    """The training's joint decision under ``joint_decision``: read from its ``decision.json``, or
    fitted on its val subset (predicted once) and written there (benchmark.eval.decision)."""
    from benchmark.atomic import sha256_file
    from benchmark.eval.decision import fit_decision, read_decision, write_decision

    if spec.joint_decision == "fixed":
        return FIXED
    checkpoint_sha = sha256_file(paths.checkpoint)
    if paths.decision.is_file():
        return read_decision(paths.decision, checkpoint_sha256=checkpoint_sha)
    loader = window_loader(context, "val", adapter, spec.loader, batch_size=spec.eval_batch_size, shuffle=False)
    predictions, _ = predict(adapter, loader, maps_path=None, desc="fit the joint decision on val")
    decision = fit_decision(predictions, loader.dataset.labels_frame(), checkpoint_sha256=checkpoint_sha,
                            fitted_on={"dataset": context.dataset.name, "subset": "val",
                                       "split_sha256": context.split.sha256})
    write_decision(decision, paths.decision)
    return decision


def evaluate_to_folder(spec: RunEvaluation, paths: RunPaths, context: DataContext, adapter: torch.nn.Module,
                       train_record: Mapping[str, Any], *, eval_started: float) -> Path:
    from benchmark.results.provenance import provenance
    from benchmark.results.schema import SCHEMA_VERSION, validate_result, write_result
    from benchmark.results.scoring import score, write_kl_terms, write_predictions

    subset = spec.subset
    eval_dir = paths.eval_dir
    decision = joint_decision_for(spec, paths, context, adapter)
    eval_dir.mkdir(parents=True, exist_ok=True)
    loader = window_loader(context, subset, adapter, spec.loader, batch_size=spec.eval_batch_size, shuffle=False)
    tmp_maps = eval_dir / ".maps.npy.tmp"
    predictions, kl = predict(adapter, loader, maps_path=tmp_maps if adapter.predicts_map else None,
                              desc=f"evaluate {subset}")
    predictions = decision.apply(predictions)
    labels = loader.dataset.labels_frame()
    scores = score(labels, predictions, kl=kl, n_boot=spec.replicates, seed=spec.bootstrap_seed,
                   unit=resolve_unit(spec.bootstrap_unit, subset=subset, split=context.split))
    write_predictions(eval_dir, predictions)
    if kl is not None:
        write_kl_terms(eval_dir, list(predictions["sample_id"]), kl)
    if tmp_maps.exists():
        os.replace(tmp_maps, eval_dir / "maps.npy")
    atomic_write_bytes(eval_dir / CONFIG_FILE, spec.config_text.encode())
    now = time.perf_counter()
    result = {
        "schema_version": SCHEMA_VERSION,
        "run_id": str(eval_dir.relative_to(spec.runs)),  # RunPaths puts every run under paths.runs
        "status": "complete",
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "model": {**model_provenance(spec.model), "num_parameters": int(train_record["num_parameters"])},
        "protocol": spec.protocol,
        "data": data_provenance(context.dataset),
        "split": split_provenance(spec.split, subset, context.split),
        "counts": scores.counts,
        "metrics": {k: (None if v is None else v.to_dict()) for k, v in scores.metrics.items()},
        "curves": scores.curves,
        "seeds": {"seed": spec.seed, "bootstrap_seed": spec.bootstrap_seed},
        "provenance": provenance(),
        "timing": {"train_wall_s": train_record["train_wall_s"], "eval_wall_s": round(now - eval_started, 2),
                   "total_wall_s": round(train_record["train_wall_s"] + now - eval_started, 2)},
        "training": {k: train_record.get(k)
                     for k in ("best_epoch", "best_val_loss", "epochs", "train_samples", "convergence", "init",
                               "resumed_at_epochs")},
        "artifacts": artifact_hashes(eval_dir, decision=decision),
        "decision": decision.to_dict(),
        "settings": spec.settings,
    }
    write_result(validate_result(result, source=str(paths.result)), paths.result)
    return eval_dir
