"""Learning curves of one training: per-epoch values from Lightning's CSV log, a convergence
summary for ``train.json`` / ``result.json``, and a PNG beside the weights.

A user must see at a glance whether a model converged; a leaderboard row whose best epoch is
the last one was still improving when its budget ran out.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmark.errors import BenchmarkError, exception_line
from benchmark.results.runs import TRAIN_RECORD

#: Columns drawn, one panel each: (title, [(column, legend)]).
PANELS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("loss", (("train/loss_epoch", "train"), ("val/loss", "val"))),
    ("col BCE", (("train/col_epoch", "train"), ("val/col", "val"))),
    ("val col AUROC", (("val/col_auroc", "val"),)),
    ("val Col (acc) / F1@4", (("val/col_acc", "Col"), ("val/f1@4", "F1@4"))),
)
#: ``convergence.still_improving`` is true when the monitored value's best epoch lies in the
#: last this-fraction of the epochs (at least the last epoch).
RECENT_FRACTION = 0.25


#: ``trainer.logger`` choices. ``csv`` (the default) is what the curves, the convergence summary and
#: ``copilot-bench curves`` read; ``tensorboard`` writes TensorBoard event files beside the CSV.
LOGGERS = ("csv", "tensorboard", "none")
LOG_DIR = "logs"


def check_logger(name: str) -> str:
    """``trainer.logger``, checked: a known choice whose package is installed. ``run`` checks it when it
    resolves its config, before it generates or trains anything."""
    from benchmark.errors import BenchmarkError, unknown_name

    if name not in LOGGERS:
        raise unknown_name("trainer.logger", name, LOGGERS)
    if name == "tensorboard":
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            raise BenchmarkError("trainer.logger=tensorboard needs the tensorboard package: "
                                 "pip install -c constraints.txt -e '.[tensorboard]'") from None
    return name


def make_logger(name: str, train_dir: Path) -> Any:
    """The Lightning logger(s) for ``trainer.logger``; ``none`` records no curves at all."""
    from lightning.pytorch.loggers import CSVLogger

    if check_logger(name) == "none":
        return False
    csv = CSVLogger(train_dir, name=LOG_DIR)
    if name == "csv":
        return csv
    from lightning.pytorch.loggers import TensorBoardLogger

    return [csv, TensorBoardLogger(train_dir, name=f"{LOG_DIR}_tensorboard")]


def read_epochs(log_root: Path) -> pd.DataFrame:
    """One row per epoch (index = epoch) of every ``metrics.csv`` under ``log_root``; rows of a
    resumed training's later log versions replace the earlier ones."""
    frames = [_read_log(f) for f in sorted(log_root.glob("version_*/metrics.csv"), key=_version)]
    if not frames:
        return pd.DataFrame()
    log = pd.concat(frames, ignore_index=True)
    log = log.dropna(subset=["epoch"])
    log["epoch"] = log["epoch"].astype(int)
    # Lightning writes the step rows and the epoch-end rows separately; the last non-NaN of each
    # column per epoch is that epoch's value.
    return log.groupby("epoch").last().sort_index()


def _read_log(file: Path) -> pd.DataFrame:
    """One ``metrics.csv`` as Lightning's CSV logger writes it: numbers only, with an ``epoch`` column;
    a damaged one is refused naming the file, not read as missing or as a pandas traceback."""
    def damaged(reason: str) -> BenchmarkError:
        return BenchmarkError(f"{file} is not a training log the CSV logger wrote ({reason}); restore it or "
                              "delete it (the curves then show the epochs the other logs hold)")

    try:
        frame = pd.read_csv(file)
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise damaged(exception_line(exc)) from None
    if "epoch" not in frame:
        raise damaged(f"no epoch column; columns: {', '.join(map(str, frame.columns[:5])) or 'none'}")
    for column in frame:
        try:
            frame[column] = pd.to_numeric(frame[column])
        except (ValueError, TypeError):
            bad = frame[column][pd.to_numeric(frame[column], errors="coerce").isna() & frame[column].notna()]
            raise damaged(f"column {column!r} holds {bad.iloc[0]!r}, not a number") from None
    return frame


def _version(path: Path) -> int:
    return int(path.parent.name.split("_")[-1])


def convergence(epochs: pd.DataFrame, *, monitor: str, mode: str) -> dict[str, Any]:
    """Best epoch of ``monitor`` and whether it was still improving near the end."""
    if monitor not in epochs or epochs[monitor].dropna().empty:
        return {"monitor": monitor, "mode": mode, "best_epoch": None, "best_value": None,
                "epochs_run": int(len(epochs)), "still_improving": None}
    values = epochs[monitor].dropna()
    best = int(values.idxmax() if mode == "max" else values.idxmin())
    last = int(epochs.index.max())
    recent = max(1, math.ceil(RECENT_FRACTION * (last + 1)))
    summary: dict[str, Any] = {"monitor": monitor, "mode": mode, "best_epoch": best,
                               "best_value": round(float(values[best]), 6), "epochs_run": last + 1,
                               "still_improving": bool(best > last - recent)}
    for column in ("val/col_auroc", "val/col_acc", "val/f1@4", "val/loss"):
        if column in epochs and not pd.isna(epochs.at[best, column]):
            summary[f"best_{column.split('/')[1]}"] = round(float(epochs.at[best, column]), 6)
    return summary


def draw_curves(epochs: pd.DataFrame, path: Path, *, title: str,
                others: dict[str, pd.DataFrame] | None = None) -> Path | None:
    """Loss terms and val decision metrics per epoch; ``others`` overlays further trainings
    (``copilot-bench curves RUN other=RUN``). Returns None when nothing was logged."""
    runs = {title: epochs, **(others or {})}
    if all(r.empty for r in runs.values()):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from benchmark.atomic import atomic_write_bytes

    fig, axes = plt.subplots(1, len(PANELS), figsize=(4.2 * len(PANELS), 3.4))
    styles = ("-", "--", ":", "-.")
    for ax, (panel, columns) in zip(axes, PANELS):
        for k, (name, frame) in enumerate(runs.items()):
            for column, legend in columns:
                if column in frame and frame[column].notna().any():
                    series = frame[column].dropna()
                    label = legend if len(runs) == 1 else f"{name}: {legend}"
                    ax.plot(series.index, series.to_numpy(dtype=np.float64), styles[k % len(styles)],
                            marker="o", markersize=3, label=label)
        ax.set_title(panel)
        ax.set_xlabel("epoch")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=7)
    fig.suptitle(title if len(runs) == 1 else " vs ".join(runs), fontsize=9)
    fig.tight_layout()
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90, metadata={"Software": None})
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def training_folder(path: Path) -> Path:
    """A training folder from itself, one of its split folders, or its ``model.pt``."""
    from benchmark.errors import BenchmarkError

    for candidate in (path, path.parent, path.parent.parent):
        if (candidate / LOG_DIR).is_dir() or (candidate / TRAIN_RECORD).is_file():
            return candidate
    raise BenchmarkError(f"{path} is not a training folder: expected {LOG_DIR}/ or train.json in it or above it")


def curves_command(cfg: Any) -> None:
    """``copilot-bench curves RUN [other=RUN] [out=FILE]``: one training's curves, or two overlaid."""
    from benchmark.errors import BenchmarkError

    if not cfg.checkpoint:
        raise BenchmarkError("curves needs a training folder: copilot-bench curves RUN [other=RUN] [out=FILE]")
    runs = [training_folder(Path(str(cfg.checkpoint)))]
    if cfg.other:
        runs.append(training_folder(Path(str(cfg.other))))
    frames = {}
    for run in runs:
        epochs = read_epochs(run / LOG_DIR)
        if epochs.empty:
            raise BenchmarkError(f"{run} has no per-epoch log ({LOG_DIR}/version_*/metrics.csv); "
                                 "was it trained with trainer.logger=none?")
        frames[_unique_label(run, frames)] = epochs
    out = Path(str(cfg.out)) if cfg.out else Path("curves.png")
    first, *rest = frames
    path = draw_curves(frames[first], out, title=first, others={k: frames[k] for k in rest})
    print(path)


def _unique_label(run: Path, taken: dict[str, Any]) -> str:
    label = run.name
    return label if label not in taken else f"{run.parent.name}/{label}"
