"""`copilot-bench run`: train (or reuse a finished training), evaluate on the split's test set,
and write a run folder with provenance (its layout: ``benchmark.results.runs``). Evaluation itself
is ``benchmark.eval``; this module is the orchestration above both.
"""
from __future__ import annotations

import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf

from benchmark.atomic import atomic_write_bytes, atomic_write_json, read_json, sha256_file
from benchmark.errors import BenchmarkError
from benchmark.eval.context import (
    DataContext,
    DataSpec,
    LoaderSettings,
    adapter_name,
    prepare_data,
    window_dataset,
    window_loader,
)
from benchmark.eval.evaluate import RunEvaluation, evaluate_to_folder
from benchmark.results.runs import BEST_CHECKPOINT, CHECKPOINTS_DIR, CONFIG_FILE, LAST_CHECKPOINT, RunPaths, model_key
from benchmark.train.pretrained import InitFile


def is_rank_zero() -> bool:
    """True outside distributed launches and on global rank 0 inside them."""
    return int(os.environ.get("RANK", os.environ.get("LOCAL_RANK", "0"))) == 0


@dataclass(frozen=True, kw_only=True)
class RunSpec:
    """A run resolved from its composed config once, at the command boundary (:func:`resolve_run`):
    everything training and evaluation read, typed, with the init file hashed once."""

    model: dict[str, Any]
    #: The protocol, resolved (read-only).
    protocol: DictConfig
    data: DataSpec
    #: ``trainer`` as composed (Lightning's settings, and the logger, checked).
    trainer: dict[str, Any]
    seed: int
    resume: bool
    init: InitFile | None
    paths: RunPaths
    loader: LoaderSettings
    evaluation: RunEvaluation

    @property
    def trusted_target(self) -> str | None:
        """The ``_target_`` the user's own config names (a checkpoint may name no other)."""
        return self.model.get("_target_")


def resolve_run(cfg: DictConfig) -> RunSpec:
    from benchmark.train.curves import check_logger
    from benchmark.train.pretrained import init_for

    evaluation = RunEvaluation.of(cfg)
    model = evaluation.model
    init = init_for(cfg, model)  # a training from pretrained weights is named after the file's sha256
    key = model_key(model, size=model["size"]) + (f"-{init.key}" if init else "")
    paths = RunPaths.of(evaluation.runs, data=str(cfg.data.name), protocol=evaluation.protocol, key=key,
                        seed=evaluation.seed, split=evaluation.split)
    protocol = OmegaConf.create(OmegaConf.to_container(cfg.protocol, resolve=True))
    OmegaConf.set_readonly(protocol, True)
    trainer = OmegaConf.to_container(cfg.trainer, resolve=True)
    assert isinstance(trainer, dict)
    trainer["logger"] = check_logger(str(trainer.get("logger", "csv")))
    return RunSpec(model=model, protocol=protocol, data=DataSpec.of(cfg), trainer=trainer, seed=evaluation.seed,
                   resume=bool(cfg.resume), init=init, paths=paths, loader=evaluation.loader, evaluation=evaluation)


def run(cfg: DictConfig) -> Path:
    """Train-or-reuse, evaluate, write the result; returns the run folder.

    Rank 0 holds the training folder's lock throughout: a second ``run`` of the same training
    (either split) fails naming this one instead of training beside it in the same files.
    """
    from benchmark.locking import folder_lock

    spec = resolve_run(cfg)
    if not is_rank_zero():  # DDP workers join the run rank 0 holds the lock for
        return _run(spec)
    with folder_lock(spec.paths.train_dir, what="run folder"):
        return _run(spec)


def _run(spec: RunSpec) -> Path:
    paths = spec.paths
    if paths.result.exists():
        from benchmark.results.schema import load_result
        from benchmark.train.reuse import check_result_reusable

        check_result_reusable(spec.evaluation.settings, spec.data, paths.eval_dir, load_result(paths.result))
        print(f"finished run found, reusing it: {paths.eval_dir}")
        return paths.eval_dir
    context = prepare_data(spec.data)
    adapter, train_record = train_or_reuse(spec, context)
    if not is_rank_zero():
        return paths.eval_dir
    evaluate_to_folder(spec.evaluation, paths, context, adapter, train_record, eval_started=time.perf_counter())
    return paths.eval_dir


def _identity(spec: RunSpec, context: DataContext) -> dict[str, Any]:
    """What a training depends on; a reused or resumed training must match all of it (a protocol
    edited under the same name, other trainer settings, an edited adapter, a regenerated dataset or
    changed frames must not silently reuse old weights). The resolved protocol itself is kept so that a refusal can name
    the keys that differ."""
    import hashlib
    import json

    settings = spec.evaluation.settings
    protocol = settings["protocol"]
    digest = hashlib.sha256(json.dumps(protocol, sort_keys=True).encode()).hexdigest()
    return {"dataset": context.dataset.name, "labels_sha256": context.dataset.labels_sha256,
            "frames_sha256": context.dataset.frames_sha256, "split_sha256": context.split.sha256,
            "protocol_sha256": digest, "protocol": protocol, "trainer": settings["trainer"],
            "adapter_code": settings["adapter_code"]}


def train_or_reuse(spec: RunSpec, context: DataContext) -> tuple[torch.nn.Module, dict[str, Any]]:
    """Reuse a finished training made with these settings, resume an interrupted one (``resume=true``)
    or train. Only a Lightning checkpoint makes a training interrupted: a folder a failed set-up left
    (``config.yaml``, empty logs) is started over."""
    from benchmark.eval.checkpoint import load_model
    from benchmark.train.resume import read_resume_state
    from benchmark.train.reuse import check_training_reusable

    paths = spec.paths
    record_path = paths.train_record
    identity = _identity(spec, context)
    last = paths.last_checkpoint
    if not is_rank_zero():  # a DDP worker joins the training that rank 0 set up
        return _train(spec, context, identity, resume_from=last if (spec.resume and last.exists()) else None)
    if record_path.exists():
        record = read_json(record_path, what="training record")
        _check_record(record, record_path)
        check_training_reusable(paths.train_dir, record.get("identity", {}), identity, what="training in")
        _check_weights(paths, record)
        print(f"finished training found, reusing it: {paths.train_dir}")
        adapter, _ = load_model(paths.checkpoint, trusted_target=spec.trusted_target)
        return adapter, record
    if last.exists():
        state = read_resume_state(last)
        if not spec.resume:
            raise BenchmarkError(f"{paths.train_dir} holds an interrupted training (last checkpoint after epoch "
                                 f"{state['epoch']}); pass resume=true to continue it "
                                 "or delete the folder to start over")
        check_training_reusable(paths.train_dir, state["identity"], identity, what="interrupted training in")
        print(f"resuming the interrupted training in {paths.train_dir} after epoch {state['epoch']}")
        return _train(spec, context, identity, resume_from=last)
    _clear_failed_attempt(paths.train_dir)
    if spec.resume:
        print(f"nothing to resume in {paths.train_dir} (no checkpoint): starting the training")
    return _train(spec, context, identity, resume_from=None)


#: ``train.json`` fields a result copies: a whole number of at least 0, or None where none applies.
COUNTED = ("best_epoch", "epochs", "train_samples", "val_samples", "num_parameters")


def _check_record(record: Any, path: Path) -> None:
    """The fields of a finished training's record that its results copy have their types, so an edited
    record is refused rather than published (``epochs: "x"``)."""
    if not isinstance(record, dict):
        raise BenchmarkError(f"{path}: a training record is a JSON object, got {type(record).__name__}")
    for key in COUNTED:
        value = record.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 0):
            raise BenchmarkError(f"{path}: field {key!r} is {value!r}; must be a whole number of at least 0 or null")
    wall = record.get("train_wall_s")
    if isinstance(wall, bool) or not isinstance(wall, (int, float)) or not 0 <= wall < float("inf"):
        raise BenchmarkError(f"{path}: field 'train_wall_s' is {wall!r}; must be a finite number of seconds")


def _check_weights(paths: RunPaths, record: Mapping[str, Any]) -> None:
    """A finished training is reused only with the weights it wrote (a record made before it hashed
    them is taken as it is)."""
    recorded = record.get("checkpoint_sha256")
    if recorded is None or not paths.checkpoint.is_file():    # a missing file: load_model names it
        return
    actual = sha256_file(paths.checkpoint)
    if actual != recorded:
        raise BenchmarkError(f"{paths.checkpoint} is not the file its training wrote (sha256 {actual[:12]}, "
                             f"{paths.train_record.name} recorded {recorded[:12]}): it was changed after training; "
                             f"restore it or delete {paths.train_dir} to train again")


#: What a training attempt that ended before its first checkpoint may leave, besides config.yaml (rewritten).
ATTEMPT_LEFTOVERS = (CHECKPOINTS_DIR, "logs", "curves.png")


def _clear_failed_attempt(train_dir: Path) -> None:
    """Remove the logs and partial checkpoints of an attempt that ended before its first complete
    checkpoint, so the new training's logs and checkpoint names start clean (no ``best-v1.ckpt``)."""
    import shutil

    for name in ATTEMPT_LEFTOVERS:
        path = train_dir / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()


def _train(spec: RunSpec, context: DataContext, identity: Mapping[str, Any], *,
           resume_from: Path | None) -> tuple[torch.nn.Module, dict[str, Any]]:
    import logging
    import warnings

    import lightning as L
    from lightning.pytorch.callbacks import ModelCheckpoint

    from benchmark.train.curves import make_logger

    # Lightning's banners (GPU/TPU availability, tips) drown the progress bar on CPU runs.
    for name in ("lightning.pytorch", "lightning.fabric", "lightning"):
        logging.getLogger(name).setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", message=r".*(LeafSpec|log_every_n_steps|does not have many workers).*")

    from benchmark.eval.checkpoint import save_model
    from benchmark.registry import build_from_config
    from benchmark.train.module import CollisionModule
    from benchmark.train.pretrained import load_init
    from benchmark.train.resume import ResumeState, resumed_epochs

    paths, proto, model = spec.paths, spec.protocol, spec.model
    L.seed_everything(spec.seed, workers=True, verbose=False)
    adapter = build_from_config(model, image_size=int(proto.image_size))
    init = spec.init
    init_record, loaded = (None, frozenset()) if init is None else load_init(adapter, init, verbose=is_rank_zero())
    if is_rank_zero():
        paths.train_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(paths.train_dir / CONFIG_FILE, spec.evaluation.config_text.encode())
    started = time.perf_counter()
    record: dict[str, Any] = {"identity": dict(identity), "model": model, "seed": spec.seed,
                              "protocol": proto.name, "init": init_record}
    if not getattr(adapter, "trainable", True):
        targets = window_dataset(context, "train", adapter, spec.loader).targets()
        from benchmark.metrics.reference import best_constant

        positives = targets["joint"][targets["col"] > 0.5]
        adapter.fit_labels(torch.from_numpy(targets["col"]), torch.from_numpy(targets["joint"]),
                           named_joints=best_constant(positives))
        record.update(best_epoch=None, best_val_loss=None, epochs=0)
    else:
        trainer_cfg = spec.trainer
        module = CollisionModule(adapter=adapter, adapter_name=adapter_name(model),
                                 optimizer=proto.optimizer, scheduler=proto.scheduler,
                                 image_size=int(proto.image_size), loss_weights=proto.get("loss_weights"),
                                 loaded=loaded, augment=proto.get("augment"))
        monitor = dict(proto.get("monitor") or {"metric": "val/loss", "mode": "min"})
        train_loader = window_loader(context, "train", adapter, spec.loader, batch_size=int(proto.batch_size),
                                     shuffle=True)
        val_loader = window_loader(context, "val", adapter, spec.loader, batch_size=int(proto.eval_batch_size),
                                   shuffle=False)
        checkpoint = ModelCheckpoint(dirpath=paths.checkpoints, filename=BEST_CHECKPOINT,
                                     monitor=monitor["metric"], mode=monitor["mode"])
        # Lightning's save_last writes last.ckpt only when the monitored metric improved, so after a
        # non-improving epoch "last" would be an older epoch and a resume would redo epochs. A second,
        # unmonitored checkpoint keeps the latest epoch as last.ckpt.
        latest = ModelCheckpoint(dirpath=paths.checkpoints, filename=LAST_CHECKPOINT, monitor=None,
                                 save_top_k=1, enable_version_counter=False)
        resume_state = ResumeState(train_loader.generator, identity, resumed_epochs(resume_from))
        trainer = L.Trainer(
            max_epochs=int(proto.max_epochs), limit_train_batches=proto.limit_train_batches,
            limit_val_batches=proto.limit_val_batches, accelerator=trainer_cfg["accelerator"],
            devices=trainer_cfg["devices"], num_nodes=int(trainer_cfg["num_nodes"]), strategy=trainer_cfg["strategy"],
            precision=trainer_cfg["precision"], deterministic=bool(trainer_cfg["deterministic"]),
            log_every_n_steps=int(trainer_cfg["log_every_n_steps"]), callbacks=[checkpoint, latest, resume_state],
            logger=make_logger(trainer_cfg["logger"], paths.train_dir),
            default_root_dir=paths.train_dir,
            enable_model_summary=False, num_sanity_val_steps=0,
        )
        trainer.fit(module, train_loader, val_loader, ckpt_path=str(resume_from) if resume_from else None,
                    weights_only=True)
        if not is_rank_zero():
            return adapter, record
        best = checkpoint.best_model_path or str(paths.last_checkpoint)
        from benchmark.eval.checkpoint import read_checkpoint

        state = read_checkpoint(Path(best))
        module.load_state_dict(state["state_dict"])
        from benchmark.train.curves import convergence, draw_curves, read_epochs

        epochs = read_epochs(paths.train_dir / "logs")
        best_epoch = int(state.get("epoch", -1))
        record.update(best_epoch=best_epoch, epochs=int(proto.max_epochs),
                      best_val_loss=_epoch_value(epochs, best_epoch, "val/loss"),
                      train_samples=len(train_loader.dataset), val_samples=len(val_loader.dataset),
                      resumed_at_epochs=resume_state.resumed_at,
                      convergence=convergence(epochs, monitor=monitor["metric"], mode=monitor["mode"]))
        draw_curves(epochs, paths.train_dir / "curves.png", title=paths.train_dir.name)
    record["train_wall_s"] = round(time.perf_counter() - started, 2)
    record["num_parameters"] = sum(p.numel() for p in adapter.parameters())
    save_model(paths.checkpoint, adapter=adapter, model_cfg=model,
               image_size=int(proto.image_size), meta={"identity": dict(identity), "seed": spec.seed})
    record["checkpoint_sha256"] = sha256_file(paths.checkpoint)   # a reuse takes only these weights
    atomic_write_json(paths.train_record, record)  # last: marks the training finished
    adapter.eval()
    return adapter, record


def _epoch_value(epochs: pd.DataFrame, epoch: int, column: str) -> float | None:
    """One epoch's logged value (None when that epoch or column was not logged)."""
    if column not in epochs or epoch not in epochs.index or pd.isna(epochs.at[epoch, column]):
        return None
    return float(epochs.at[epoch, column])


