"""`copilot-bench evaluate MODEL data=OTHER [subset=...]`: a trained model scored on any dataset.

The paper's "generalises to unseen synthetic as well as real-world scenes" experiment, and what a
user with the real release runs first: a run folder or a shipped ``<row>.model.pt`` predicts a
subset of another dataset (a synth tier, the probe tier, an ``import-official`` dataset) without
training. The folder gets ``predictions.parquet``, ``maps.npy`` and ``evaluation.json``, which
names both datasets by their hashes (:mod:`benchmark.results.evaluation`)::

    <paths.runs>/evaluations/<data>/<row>-ckpt<sha8>/<subset>/

Nothing is generated here: a missing dataset says which command makes it.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig

from benchmark.atomic import sha256_file
from benchmark.constants import ALL_SUBSETS, SPLIT_TEST_SUBSET
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.eval.decision import FIXED, decision_for_checkpoint, decision_setting
from benchmark.results.evaluation import EVALUATION_FILE, EvaluationRecord

#: The folder under ``paths.runs`` that holds evaluations (never collected by ``tables``).
EVALUATIONS_DIR = "evaluations"


@dataclass(frozen=True, kw_only=True)
class EvaluationSpec:
    """Everything an evaluation depends on, resolved from the command line once."""
    checkpoint: Path
    dataset: Path
    subset: str | None          # None: the dataset's default (see :func:`default_subset`)
    default_split: str           # the ``split`` group, whose test subset is the default
    out_dir: Path | None         # None: under ``runs/evaluations/``
    runs: Path
    eval_batch_size: int
    heatmap_sigma: float
    replicates: int
    bootstrap_seed: int
    bootstrap_unit: str
    joint_decision: str          # ``val``: apply the decision that travels with the checkpoint


def spec_from_config(cfg: DictConfig) -> EvaluationSpec:
    from benchmark.data.paths import resolve_data_root

    if not cfg.checkpoint:
        raise BenchmarkError("evaluate needs a model: evaluate MODEL data=NAME [subset=...], where MODEL is a run "
                             "folder or a <row>.model.pt file")
    return EvaluationSpec(
        checkpoint=Path(str(cfg.checkpoint)), dataset=resolve_data_root(cfg.paths.data) / str(cfg.data.name),
        subset=None if cfg.subset is None else str(cfg.subset), default_split=str(cfg.split.name),
        out_dir=None if not cfg.out else Path(str(cfg.out)), runs=Path(str(cfg.paths.runs)),
        eval_batch_size=int(cfg.protocol.eval_batch_size), heatmap_sigma=float(cfg.protocol.heatmap_sigma),
        replicates=int(cfg.bootstrap.replicates), bootstrap_seed=int(cfg.bootstrap.seed),
        bootstrap_unit=str(cfg.bootstrap.unit),   # resolved per subset in evaluate_checkpoint
        joint_decision=decision_setting(cfg.get("joint_decision")))


def open_existing(folder: Path) -> Any:
    """Open a dataset that must already exist (evaluation, scoring and pretraining never generate one)."""
    from benchmark.data.format import open_dataset

    if not (folder / "dataset.json").exists() and not folder.is_dir():
        raise BenchmarkError(f"dataset folder not found: {folder}; make it with `copilot-bench generate "
                             f"data={folder.name}` (a synth tier) or `copilot-bench import-official DIR "
                             f"name={folder.name}`")
    return open_dataset(folder)


def subset_split(dataset: Any, subset: str | None, default_split: str) -> tuple[str, Any]:
    """(the subset's name, the split holding it): ``all`` reads every window (any dataset, no split
    file needed); another name is a subset of the dataset's split file, checked against the dataset."""
    from benchmark.data.splits import CORPUS_SUBSET, check_split_matches, split_for_dataset, whole_dataset_split

    valid = [*ALL_SUBSETS, CORPUS_SUBSET]
    if subset is not None and subset not in valid:
        raise unknown_name("subset", subset, valid)
    if subset == CORPUS_SUBSET:
        return subset, whole_dataset_split(dataset)
    try:
        split = split_for_dataset(dataset)
    except BenchmarkError as exc:
        if subset is None and _splitless_tier(dataset.name):    # the probe tier, a corpus: read whole
            return CORPUS_SUBSET, whole_dataset_split(dataset)
        # a missing or broken split file of any other dataset never turns into its every window
        raise BenchmarkError(f"{exc}; or score every window with subset={CORPUS_SUBSET}") from None
    check_split_matches(split, dataset)
    return subset or SPLIT_TEST_SUBSET[default_split], split


def _splitless_tier(name: str) -> bool:
    """A shipped tier made without a split (``corpus: true``)."""
    from benchmark.data.paths import load_tier_config, tier_names

    return name in tier_names() and bool(load_tier_config(name).get("corpus"))


def check_fits(model: dict[str, Any], image_size: int, adapter: torch.nn.Module, dataset: Any, file: Path) -> None:
    """A model reads only what it was built for: refuse another image size, or views the dataset lacks,
    in one line naming both sides (every dataset holds RGB and depth, docs/data.md)."""
    if tuple(dataset.image_size) != (image_size, image_size):
        h, w = dataset.image_size
        raise BenchmarkError(f"{file} was trained at {image_size}x{image_size} px, but dataset {dataset.name!r} has "
                             f"{h}x{w} px images; evaluate it on a dataset made at {image_size} px")
    have = list(dataset.meta.get("views", []))
    missing = [v for v in adapter.views if v not in have]
    if missing:
        raise BenchmarkError(f"{file} reads view(s) {', '.join(missing)}, which dataset {dataset.name!r} lacks "
                             f"(it has {', '.join(have) or 'none'})")


def evaluation_dir(spec: EvaluationSpec, model: dict[str, Any], checkpoint_sha: str, data_name: str,
                   subset: str) -> Path:
    from benchmark.results.runs import model_key

    if spec.out_dir is not None:
        return spec.out_dir
    row = model_key(model, size=str(model.get("size")))
    return spec.runs / EVALUATIONS_DIR / data_name / f"{row}-ckpt{checkpoint_sha[:8]}" / subset


def _inputs(record: dict[str, Any]) -> dict[str, Any]:
    """What an evaluation's numbers depend on: the checkpoint by its bytes (not the path it was given as)
    and the code that rebuilds the model from it."""
    return {"checkpoint": record["checkpoint"]["sha256"], "data": record["data"], "subset": record["subset"],
            "heatmap_sigma": record["heatmap_sigma"], "bootstrap": record["bootstrap"],
            "decision": record.get("decision") or {}, "adapter_code": record.get("adapter_code") or {}}


def evaluate_checkpoint(spec: EvaluationSpec) -> tuple[Path, EvaluationRecord, bool]:
    """Predict and score; returns (folder, record, whether a finished identical evaluation was reused).

    A folder holding another evaluation (another checkpoint, dataset, subset or bootstrap) is refused,
    naming what differs; one holding this very evaluation is reused.
    """
    from benchmark.data.loader import WindowDataset
    from benchmark.eval.checkpoint import load_model, resolve_checkpoint
    from benchmark.eval.evaluate import data_provenance, model_provenance, predict, resolve_unit
    from benchmark.registry import adapter_code
    from benchmark.results.evaluation import load_evaluation, validate_evaluation, write_evaluation
    from benchmark.results.provenance import provenance
    from benchmark.results.schema import verify_artifacts
    from benchmark.results.scoring import (
        KL_TERMS_FILE,
        MAPS_FILE,
        PREDICTIONS_FILE,
        score,
        write_kl_terms,
        write_predictions,
    )

    started = time.perf_counter()
    file = resolve_checkpoint(spec.checkpoint)
    checkpoint_sha = sha256_file(file)
    adapter, ckpt = load_model(file)
    model = dict(ckpt["model"])
    dataset = open_existing(spec.dataset)
    check_fits(model, int(ckpt["image_size"]), adapter, dataset, file)
    subset, split = subset_split(dataset, spec.subset, spec.default_split)
    unit = resolve_unit(spec.bootstrap_unit, subset=subset, split=split)
    decision = (decision_for_checkpoint(file, checkpoint_sha256=checkpoint_sha) if spec.joint_decision == "val"
                else FIXED)
    out = evaluation_dir(spec, model, checkpoint_sha, dataset.name, subset)
    data = WindowDataset(dataset, split, subset, views=list(adapter.views), modality=adapter.modality,
                         heatmap_sigma=spec.heatmap_sigma)
    if len(data) == 0:
        raise BenchmarkError(f"subset {subset!r} of dataset {dataset.name!r} has no windows to evaluate")
    identity = dict((ckpt.get("meta") or {}).get("identity") or {})
    protocol = identity.get("protocol")
    draft = {
        "schema_version": 1, "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "model": {**model_provenance(model), "num_parameters": sum(p.numel() for p in adapter.parameters())},
        "checkpoint": {"file": str(file), "sha256": checkpoint_sha},
        "trained_on": {"dataset": identity.get("dataset"), "labels_hash": identity.get("labels_sha256"),
                       "split_sha256": identity.get("split_sha256"),
                       "protocol": protocol.get("name") if isinstance(protocol, dict) else None},
        "data": data_provenance(dataset),
        "subset": {"name": subset, "split_file": None if split.path.is_dir() else split.path.name,
                   "split_sha256": split.sha256},
        "heatmap_sigma": spec.heatmap_sigma,
        "bootstrap": {"replicates": spec.replicates, "seed": spec.bootstrap_seed, "unit": unit},
        "decision": decision.to_dict(),
        "adapter_code": adapter_code(model),
    }
    record_path = out / EVALUATION_FILE
    if record_path.exists():
        done = load_evaluation(record_path)
        stored = _inputs(done.to_dict())
        differ = [k for k, v in _inputs(draft).items() if stored[k] != v]
        if differ:
            raise BenchmarkError(f"{out} holds another evaluation (it differs in {', '.join(differ)}); pass out=DIR "
                                 "or delete that folder")
        verify_artifacts(out, done.artifacts, source=str(record_path))
        return out, done, True
    from benchmark.locking import LOCK_FILE, folder_lock

    tmp_maps = out / f".{MAPS_FILE}.tmp"
    ours = {PREDICTIONS_FILE, MAPS_FILE, KL_TERMS_FILE, tmp_maps.name, LOCK_FILE}   # an interrupted try's own files
    foreign = sorted(p.name for p in out.iterdir() if p.name not in ours) if out.is_dir() else []
    if foreign:
        raise BenchmarkError(f"{out} holds files no evaluation writes ({', '.join(foreign[:3])}"
                             f"{', ...' if len(foreign) > 3 else ''}): another run's folder, never overwritten; "
                             "pass an empty or new out=DIR")
    with folder_lock(out, what="evaluation folder"):
        loader = torch.utils.data.DataLoader(data, batch_size=spec.eval_batch_size, shuffle=False)
        predictions, kl = predict(adapter, loader, maps_path=tmp_maps if adapter.predicts_map else None,
                                  desc=f"evaluate {dataset.name}/{subset}")
        predictions = decision.apply(predictions)
        scores = score(data.labels_frame(), predictions, kl=kl, n_boot=spec.replicates, seed=spec.bootstrap_seed,
                       unit=unit)
        write_predictions(out, predictions)
        if kl is not None:
            write_kl_terms(out, list(predictions["sample_id"]), kl)
        if tmp_maps.exists():
            os.replace(tmp_maps, out / MAPS_FILE)
        artifacts = {k: {"file": f, "sha256": sha256_file(out / f)}
                     for k, f in (("predictions", PREDICTIONS_FILE), ("kl_terms", KL_TERMS_FILE))
                     if (out / f).is_file()}
        record = validate_evaluation({
            **draft, "counts": scores.counts, "provenance": provenance(), "artifacts": artifacts,
            "metrics": {k: (None if v is None else v.to_dict()) for k, v in scores.metrics.items()},
            "eval_wall_s": round(time.perf_counter() - started, 2)}, source=str(record_path))
        write_evaluation(record, record_path)
    return out, record, False


def evaluate_command(cfg: DictConfig) -> None:
    from benchmark.results.summary import summary_lines

    out, record, reused = evaluate_checkpoint(spec_from_config(cfg))
    trained = record.trained_on.dataset or "an unrecorded dataset"
    print(f"{'finished evaluation found, reusing it' if reused else 'evaluated'}: {record.model.name} trained on "
          f"{trained}, scored on {record.data.name}/{record.subset.name} ({record.counts.get('windows')} windows, "
          f"{record.counts.get('sequences')} sequences)")
    for line in summary_lines(record.metrics):
        print(f"  {line}")
    print(out)
