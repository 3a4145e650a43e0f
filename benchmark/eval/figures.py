"""`copilot-bench figures checkpoint=RUN [other=RUN] [out=DIR]`: paper-style localisation panels.

One PNG per sample positive window (Fig. 5 / Fig. 8 of the paper): the input frames as
columns, up to three views side by side (those that see the collision most often), and as
rows the ground-truth heatmap, the run's predicted heatmap (``maps.npy``) and, for a model
trained with ``map=false`` (or a second run given as ``other=``), the attention rollout of its
pooled output. Side by side they show whether explicit map supervision localises better.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from torch import nn

from benchmark.constants import FPS, INPUT_FRAMES, JOINTS
from benchmark.draw import blend_heatmap, depth_to_rgb
from benchmark.errors import BenchmarkError
from benchmark.results.evaluation import EVALUATION_FILE
from benchmark.results.runs import CONFIG_FILE
from benchmark.results.scoring import MAPS_FILE, PREDICTIONS_FILE, read_predictions

CONFIG = CONFIG_FILE
MAX_VIEWS = 3
TOP_JOINTS = 3
_PANEL_IN = 1.15  # inches per image


@dataclass(frozen=True, kw_only=True)
class _Run:
    folder: Path
    adapter: nn.Module
    data_name: str
    subset: str
    heatmap_sigma: float
    predictions: pd.DataFrame
    maps: np.ndarray | None


def _open_run(folder: Path) -> _Run:
    """An evaluation folder: its config, predictions, maps (when the model predicts them) and model."""
    from omegaconf import OmegaConf

    from benchmark.eval.checkpoint import load_model

    if (folder / EVALUATION_FILE).is_file():
        return _open_evaluation(folder)
    missing = [name for name in (CONFIG, PREDICTIONS_FILE) if not (folder / name).is_file()]
    if missing:
        raise BenchmarkError(f"{folder} is not an evaluated run folder: missing {', '.join(missing)} "
                             "(give the <split>/ folder that `copilot-bench run` wrote)")
    from benchmark.results.schema import RESULT_FILE, load_result, verify_artifacts

    if (folder / RESULT_FILE).is_file():        # the drawn predictions and weights are the result's own
        verify_artifacts(folder, load_result(folder / RESULT_FILE).artifacts, source=str(folder / RESULT_FILE))
    cfg = OmegaConf.load(folder / CONFIG)
    adapter, _ = load_model(folder)
    predictions, maps = read_predictions(folder, with_maps=adapter.predicts_map)
    if adapter.predicts_map:
        if maps is None:
            raise BenchmarkError(f"run {folder} predicts maps but has no {MAPS_FILE}")
        if len(maps) != len(predictions):
            raise BenchmarkError(f"{folder / MAPS_FILE} has {len(maps)} rows "
                                 f"but {PREDICTIONS_FILE} has {len(predictions)}")
    return _Run(folder=folder, adapter=adapter, data_name=str(cfg.data.name), subset=str(cfg.split.subset),
                heatmap_sigma=float(cfg.protocol.heatmap_sigma), predictions=predictions, maps=maps)


def _open_evaluation(folder: Path) -> _Run:
    """An ``evaluate`` folder (a shipped ``model.pt`` scored on some dataset): its record names the
    checkpoint, which must still be the file that was evaluated."""
    from benchmark.atomic import sha256_file
    from benchmark.eval.checkpoint import load_model
    from benchmark.results.evaluation import load_evaluation

    record = load_evaluation(folder / EVALUATION_FILE)
    checkpoint = Path(record.checkpoint.file)
    if not checkpoint.is_file() or sha256_file(checkpoint) != record.checkpoint.sha256:
        raise BenchmarkError(f"{folder / EVALUATION_FILE} was made with checkpoint {checkpoint} (sha256 "
                             f"{record.checkpoint.sha256[:12]}), which is missing or changed since")
    from benchmark.results.schema import verify_artifacts

    verify_artifacts(folder, record.artifacts, source=str(folder / EVALUATION_FILE))
    adapter, _ = load_model(checkpoint)
    predictions, maps = read_predictions(folder, with_maps=adapter.predicts_map)
    if adapter.predicts_map and (maps is None or len(maps) != len(predictions)):
        raise BenchmarkError(f"evaluation {folder} predicts maps but its {MAPS_FILE} is missing or incomplete")
    return _Run(folder=folder, adapter=adapter, data_name=record.data.name, subset=record.subset.name,
                heatmap_sigma=record.heatmap_sigma, predictions=predictions, maps=maps)


def choose_samples(labels: pd.DataFrame, samples: int) -> list[int]:
    """Evenly spaced positive windows with a visible collision point, in sample-id order (deterministic)."""
    candidates = labels.index[(labels["col"] > 0.5) & (labels["map_count"] > 0)]
    ordered = sorted(candidates, key=lambda i: str(labels.at[i, "sample_id"]))
    if not ordered:
        raise BenchmarkError("no positive window with a visible collision point in this subset; nothing to draw")
    picks = np.linspace(0, len(ordered) - 1, num=min(samples, len(ordered))).round().astype(int)
    return [int(ordered[p]) for p in dict.fromkeys(picks)]


def _display(frames: torch.Tensor) -> np.ndarray:
    """``[T, C, H, W]`` model input of one view -> ``[T, H, W, 3] uint8`` for display."""
    x = frames.numpy()
    if x.shape[1] == 3:
        return (x.transpose(0, 2, 3, 1) * 255).round().clip(0, 255).astype(np.uint8)
    return np.stack([depth_to_rgb(d[0], max_m=max(float(x.max()), 1e-6)) for d in x])


def _shown_views(valid: torch.Tensor) -> list[int]:
    """Views ordered by how many input frames see the collision, at most MAX_VIEWS."""
    counts = valid.sum(-1).tolist()
    order = sorted(range(len(counts)), key=lambda v: (-counts[v], v))
    return sorted(order[:MAX_VIEWS])


def _joint_text(prob: np.ndarray) -> str:
    top = np.argsort(-prob)[:TOP_JOINTS]
    return ", ".join(f"{JOINTS[j]} {prob[j]:.2f}" for j in top)


def draw_panel(path: Path, *, images: np.ndarray, rows: list[tuple[str, np.ndarray]], view_names: list[str],
               title: str) -> Path:
    """Save a grid: columns = views x frames of ``images [V, T, H, W, 3]``, one row per
    ``(label, maps [V, T, H, W])``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nv, nt = images.shape[:2]
    fig, axes = plt.subplots(len(rows), nv * nt, figsize=(nv * nt * _PANEL_IN, len(rows) * _PANEL_IN + 0.8),
                             squeeze=False)
    for r, (label, maps) in enumerate(rows):
        for v in range(nv):
            for t in range(nt):
                ax = axes[r, v * nt + t]
                ax.imshow(blend_heatmap(images[v, t], maps[v, t]))
                ax.set_xticks([])
                ax.set_yticks([])
                if r == 0:
                    ax.set_title(f"{view_names[v]} {INPUT_FRAMES[t] / FPS:.2f}s", fontsize=7)
                if v == 0 and t == 0:
                    ax.set_ylabel(label, fontsize=8)
    fig.suptitle(title, fontsize=8)
    fig.tight_layout(pad=0.3, h_pad=0.2, w_pad=0.1)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def make_figures(run_folder: Path, out: Path, *, dataset: Any, split: Any, samples: int = 4,
                 attention_run: Path | None = None) -> list[Path]:
    """One PNG per chosen positive window of the run's test subset; returns their paths.

    ``attention_run``: a second evaluated run (same views and modality, e.g. its ``map=false``
    ablation) whose attention rollout is drawn as an extra row, as in the paper's Fig. 5a.
    """
    _check_samples(samples)
    return _draw(_open_run(Path(run_folder)), out, dataset=dataset, split=split, samples=samples,
                 attention_run=attention_run)


def _check_samples(samples: Any) -> None:
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise BenchmarkError(f"samples must be a whole number >= 1, got {samples!r}")


def _draw(run: _Run, out: Path, *, dataset: Any, split: Any, samples: int, attention_run: Path | None) -> list[Path]:
    """:func:`make_figures` on an opened run (the CLI opens it first to learn its dataset)."""
    from benchmark.contract import ATTENTION_HOOK, adapter_label
    from benchmark.data.loader import WindowDataset
    from benchmark.eval.rollout import rollout_maps

    attention: nn.Module | None = run.adapter if run.maps is None else None
    if attention_run is not None:
        other = _open_run(Path(attention_run))
        if (tuple(other.adapter.views), other.adapter.modality) != (tuple(run.adapter.views), run.adapter.modality):
            raise BenchmarkError(f"attention run {attention_run} reads {', '.join(other.adapter.views)} "
                                 f"({other.adapter.modality}) but run {run.folder} reads "
                                 f"{', '.join(run.adapter.views)} ({run.adapter.modality}); compare like with like")
        attention = other.adapter
    if attention is not None and not callable(getattr(attention, ATTENTION_HOOK, None)):
        where = (f"attention run {attention_run}:" if attention_run is not None
                 else f"run {run.folder} has no predicted maps (map=false) and")
        raise BenchmarkError(f"{where} its adapter {adapter_label(attention)!r} has no {ATTENTION_HOOK} method for "
                             "attention rollout (docs/adapters.md); nothing to draw")
    data = WindowDataset(dataset, split, run.subset, views=list(run.adapter.views), modality=run.adapter.modality,
                         heatmap_sigma=run.heatmap_sigma)
    labels = data.labels_frame()
    row_of = {str(s): i for i, s in enumerate(run.predictions["sample_id"])}
    paths = []
    for item in choose_samples(labels, samples):
        sample_id = str(labels.at[item, "sample_id"])
        if sample_id not in row_of:
            raise BenchmarkError(f"window {sample_id} of subset {run.subset} is missing from "
                                 f"{run.folder / PREDICTIONS_FILE}")
        row = row_of[sample_id]
        frames = data.frames(item)
        gt, valid = data.heatmaps(item)
        views = _shown_views(valid)
        rows = [("Ground truth", gt.numpy()[views])]
        if run.maps is not None:
            rows.append(("Pred map", np.asarray(run.maps[row], dtype=np.float32)[views]))
        if attention is not None:
            # The residual identity keeps rollout near-uniform, so it is shown min-max scaled per map.
            rollout = rollout_maps(attention, frames[None])[0].numpy()[views]
            rows.append(("Attention", rollout - rollout.min(axis=(-2, -1), keepdims=True)))
        prediction = run.predictions.iloc[row]
        truth = [JOINTS[j] for j in np.flatnonzero(np.asarray(labels.at[item, "joint"]) > 0.5)]
        title = (f"{sample_id}   collision: true, predicted {float(prediction['col_prob']):.2f}\n"
                 f"joints true: {', '.join(truth) or '-'}   "
                 f"predicted: {_joint_text(np.asarray(prediction['joint_prob']))}")
        images = np.stack([_display(frames[v]) for v in views])
        paths.append(draw_panel(out / f"{sample_id}.png", images=images, rows=rows,
                                view_names=[run.adapter.views[v] for v in views], title=title))
    return paths


def resolve_run_folder(path: Path, split_name: str) -> Path:
    """A ``<split>/`` evaluation folder, or a training folder plus the split name."""
    if (path / PREDICTIONS_FILE).is_file():
        return path
    if (path / split_name / PREDICTIONS_FILE).is_file():
        return path / split_name
    raise BenchmarkError(f"no evaluated run at {path}: expected {PREDICTIONS_FILE} in it or in {path / split_name}")


def figures_command(cfg: Any) -> None:
    """CLI entry: ``checkpoint=`` (run), optional ``other=`` (attention run), ``out=``, ``+samples=``."""
    from benchmark.data.format import open_dataset
    from benchmark.data.paths import resolve_data_root
    from benchmark.eval.transfer import subset_split

    if not cfg.checkpoint:
        raise BenchmarkError("figures needs checkpoint=<run folder> (the <split>/ folder, or the training folder) "
                             "or an evaluate folder (evaluate <row>.model.pt data=... writes one)")
    folder = resolve_run_folder(Path(cfg.checkpoint), str(cfg.split.name))
    other = resolve_run_folder(Path(cfg.other), str(cfg.split.name)) if cfg.get("other") else None
    samples = cfg.get("samples", 4)
    _check_samples(samples)
    run = _open_run(folder)  # its config names the dataset; read once here
    dataset = open_dataset(resolve_data_root(cfg.paths.data) / run.data_name)
    out = Path(cfg.out) if cfg.out else Path("figures") / folder.parent.name / folder.name
    _, split = subset_split(dataset, run.subset, str(cfg.split.name))
    for path in _draw(run, out, dataset=dataset, split=split, samples=samples,
                      attention_run=other):
        print(path)
