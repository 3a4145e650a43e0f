"""`copilot-bench run`: train (or reuse a finished training), evaluate on the split's test set,
and write a run folder with provenance (its layout: ``benchmark.results.runs``). Evaluation itself
is ``benchmark.eval``; this module is the orchestration above both.
"""
from __future__ import annotations

import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf

from benchmark.atomic import atomic_write_bytes, atomic_write_json, read_json
from benchmark.errors import BenchmarkError
from benchmark.eval.context import (
    DataContext,
    adapter_name,
    build_adapter_for,
    model_config,
    prepare_data,
    split_name,
    window_dataset,
    window_loader,
)
from benchmark.eval.evaluate import evaluate_to_folder
from benchmark.results.runs import BEST_CHECKPOINT, CHECKPOINTS_DIR, CONFIG_FILE, LAST_CHECKPOINT, RunPaths, model_key


def is_rank_zero() -> bool:
    """True outside distributed launches and on global rank 0 inside them."""
    return int(os.environ.get("RANK", os.environ.get("LOCAL_RANK", "0"))) == 0


def run_paths(cfg: DictConfig) -> RunPaths:
    from benchmark.train.pretrained import init_for

    model = model_config(cfg)
    init = init_for(cfg, model)  # a training from pretrained weights is named after the file's sha256
    key = model_key(model, size=model["size"]) + (f"-{init.key}" if init else "")
    return RunPaths.of(Path(cfg.paths.runs), data=str(cfg.data.name), protocol=str(cfg.protocol.name), key=key,
                       seed=int(cfg.seed), split=split_name(cfg))


def run(cfg: DictConfig) -> Path:
    """Train-or-reuse, evaluate, write the result; returns the run folder.

    Rank 0 holds the training folder's lock throughout: a second ``run`` of the same training
    (either split) fails naming this one instead of training beside it in the same files.
    """
    from benchmark.locking import folder_lock

    paths = run_paths(cfg)
    if not is_rank_zero():  # DDP workers join the run rank 0 holds the lock for
        return _run(cfg, paths)
    with folder_lock(paths.train_dir, what="run folder"):
        return _run(cfg, paths)


def _run(cfg: DictConfig, paths: RunPaths) -> Path:
    if paths.result.exists():
        from benchmark.results.schema import load_result
        from benchmark.train.reuse import check_result_reusable

        check_result_reusable(cfg, paths.eval_dir, load_result(paths.result))
        print(f"finished run found, reusing it: {paths.eval_dir}")
        return paths.eval_dir
    context = prepare_data(cfg)
    adapter, train_record = train_or_reuse(cfg, paths, context)
    if not is_rank_zero():
        return paths.eval_dir
    evaluate_to_folder(cfg, paths, context, adapter, train_record, eval_started=time.perf_counter())
    return paths.eval_dir


def _identity(cfg: DictConfig, context: DataContext) -> dict[str, Any]:
    """What a training depends on; a reused or resumed training must match all of it (a protocol
    edited under the same name, other trainer settings, an edited adapter, a regenerated dataset or
    changed frames must not silently reuse old weights). The resolved protocol itself is kept so that a refusal can name
    the keys that differ."""
    import hashlib
    import json

    from benchmark.eval.evaluate import trainer_settings
    from benchmark.registry import adapter_code

    protocol = OmegaConf.to_container(cfg.protocol, resolve=True)
    digest = hashlib.sha256(json.dumps(protocol, sort_keys=True).encode()).hexdigest()
    return {"dataset": context.dataset.name, "labels_sha256": context.dataset.labels_sha256,
            "frames_sha256": context.dataset.frames_sha256, "split_sha256": context.split.sha256,
            "protocol_sha256": digest, "protocol": protocol, "trainer": trainer_settings(cfg),
            "adapter_code": adapter_code(model_config(cfg))}


def train_or_reuse(cfg: DictConfig, paths: RunPaths, context: DataContext) -> tuple[torch.nn.Module, dict[str, Any]]:
    """Reuse a finished training made with these settings, resume an interrupted one (``resume=true``)
    or train. Only a Lightning checkpoint makes a training interrupted: a folder a failed set-up left
    (``config.yaml``, empty logs) is started over."""
    from benchmark.eval.checkpoint import load_model
    from benchmark.train.resume import read_resume_state
    from benchmark.train.reuse import check_training_reusable

    record_path = paths.train_record
    identity = _identity(cfg, context)
    last = paths.last_checkpoint
    if not is_rank_zero():  # a DDP worker joins the training that rank 0 set up
        return _train(cfg, paths, context, identity, resume_from=last if (cfg.resume and last.exists()) else None)
    if record_path.exists():
        record = read_json(record_path, what="training record")
        check_training_reusable(paths.train_dir, record.get("identity", {}), identity, what="training in")
        print(f"finished training found, reusing it: {paths.train_dir}")
        adapter, _ = load_model(paths.checkpoint, trusted_target=model_config(cfg).get("_target_"))
        return adapter, record
    if last.exists():
        state = read_resume_state(last)
        if not cfg.resume:
            raise BenchmarkError(f"{paths.train_dir} holds an interrupted training (last checkpoint after epoch "
                                 f"{state['epoch']}); pass resume=true to continue it or delete the folder to start over")
        check_training_reusable(paths.train_dir, state["identity"], identity, what="interrupted training in")
        print(f"resuming the interrupted training in {paths.train_dir} after epoch {state['epoch']}")
        return _train(cfg, paths, context, identity, resume_from=last)
    _clear_failed_attempt(paths.train_dir)
    if cfg.resume:
        print(f"nothing to resume in {paths.train_dir} (no checkpoint): starting the training")
    return _train(cfg, paths, context, identity, resume_from=None)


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


def _train(cfg: DictConfig, paths: RunPaths, context: DataContext, identity: Mapping[str, Any], *,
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
    from benchmark.train.module import CollisionModule
    from benchmark.train.pretrained import init_for, load_init
    from benchmark.train.resume import ResumeState, resumed_epochs

    L.seed_everything(int(cfg.seed), workers=True, verbose=False)
    adapter = build_adapter_for(cfg)
    model = model_config(cfg)
    init = init_for(cfg, model)
    init_record, loaded = (None, frozenset()) if init is None else load_init(adapter, init, verbose=is_rank_zero())
    if is_rank_zero():
        paths.train_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(paths.train_dir / CONFIG_FILE, OmegaConf.to_yaml(cfg, resolve=True).encode())
    started = time.perf_counter()
    record: dict[str, Any] = {"identity": dict(identity), "model": model, "seed": int(cfg.seed),
                              "protocol": cfg.protocol.name, "init": init_record}
    if not getattr(adapter, "trainable", True):
        targets = window_dataset(context, "train", adapter, cfg).targets()
        from benchmark.metrics.reference import best_constant

        positives = targets["joint"][targets["col"] > 0.5]
        adapter.fit_labels(torch.from_numpy(targets["col"]), torch.from_numpy(targets["joint"]),
                           named_joints=best_constant(positives))
        record.update(best_epoch=None, best_val_loss=None, epochs=0)
    else:
        proto = cfg.protocol
        module = CollisionModule(adapter=adapter, adapter_name=adapter_name(model),
                                 optimizer=proto.optimizer, scheduler=proto.scheduler,
                                 image_size=int(proto.image_size), loss_weights=proto.get("loss_weights"),
                                 loaded=loaded, augment=proto.get("augment"))
        monitor = dict(proto.get("monitor") or {"metric": "val/loss", "mode": "min"})
        train_loader = window_loader(context, "train", adapter, cfg, batch_size=int(proto.batch_size), shuffle=True)
        val_loader = window_loader(context, "val", adapter, cfg, batch_size=int(proto.eval_batch_size), shuffle=False)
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
            limit_val_batches=proto.limit_val_batches, accelerator=cfg.trainer.accelerator,
            devices=cfg.trainer.devices, num_nodes=int(cfg.trainer.num_nodes), strategy=cfg.trainer.strategy,
            precision=cfg.trainer.precision, deterministic=bool(cfg.trainer.deterministic),
            log_every_n_steps=int(cfg.trainer.log_every_n_steps), callbacks=[checkpoint, latest, resume_state],
            logger=make_logger(str(cfg.trainer.get("logger", "csv")), paths.train_dir), default_root_dir=paths.train_dir,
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
               image_size=int(cfg.protocol.image_size), meta={"identity": dict(identity), "seed": int(cfg.seed)})
    atomic_write_json(paths.train_record, record)  # last: marks the training finished
    adapter.eval()
    return adapter, record


def _epoch_value(epochs: pd.DataFrame, epoch: int, column: str) -> float | None:
    """One epoch's logged value (None when that epoch or column was not logged)."""
    if column not in epochs or epoch not in epochs.index or pd.isna(epochs.at[epoch, column]):
        return None
    return float(epochs.at[epoch, column])


