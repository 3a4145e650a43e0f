"""`score`, `compare` and `validate PREDICTIONS`: work on saved predictions without the model."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from benchmark.errors import BenchmarkError
from benchmark.eval.evaluate import bootstrap_unit

if TYPE_CHECKING:  # the metrics stack (scikit-learn, scipy) loads only when a command scores
    from benchmark.metrics import MetricValue

#: What ``compare`` tests, in print order.
COMPARE_METRICS: tuple[str, ...] = ("col_acc", "f1@4", "f1@6", "f1@10", "col_auroc")


def _labels_and_loader(cfg: DictConfig, *, views: list[str] | None = None):
    """The labels the predictions are scored against: the split's test subset, or ``subset=`` (any
    subset of the dataset's split, or ``all`` of a dataset, as ``evaluate`` wrote them). The dataset
    must exist: only ``generate`` and ``run`` make one."""
    from benchmark.data.loader import WindowDataset
    from benchmark.data.paths import check_not_corpus, resolve_data_root
    from benchmark.eval.context import split_name
    from benchmark.eval.transfer import open_existing, subset_split

    subset = cfg.get("subset")
    if subset is None:
        check_not_corpus(cfg.data)
    dataset = open_existing(resolve_data_root(cfg.paths.data) / str(cfg.data.name))   # never generated here
    subset, split = subset_split(dataset, None if subset is None else str(subset), split_name(cfg))
    data = WindowDataset(dataset, split, subset, views=views or "all", heatmap_sigma=float(cfg.protocol.heatmap_sigma))
    return data.labels_frame(), data


def kl_from_maps(data, maps: np.ndarray, order: np.ndarray, chunk: int = 64):
    """Per-window KL terms of saved maps against the loader's targets, streamed in chunks.

    ``order[i]`` is the row of ``maps`` that belongs to the loader's item ``i``.
    """
    from benchmark.metrics import KLTerms, kl_terms

    n = len(data)
    total = np.zeros(n)
    count = np.zeros(n, dtype=np.int64)
    uniform = np.zeros(n)
    for start in range(0, n, chunk):
        idx = range(start, min(start + chunk, n))
        pairs = [data.heatmaps(i) for i in idx]
        target = np.stack([m.numpy() for m, _ in pairs])
        valid = np.stack([v.numpy() for _, v in pairs])
        terms = kl_terms(target, np.asarray(maps[order[start:start + len(idx)]], dtype=np.float32), valid)
        total[start:start + len(idx)] = terms.sum
        count[start:start + len(idx)] = terms.count
        uniform[start:start + len(idx)] = terms.uniform
    return KLTerms(sum=total, count=count, uniform=uniform)


def _read(path: str | Path, *, with_maps: bool = True) -> tuple[Path, pd.DataFrame, np.ndarray | None]:
    """(the predictions file ``path`` names, its table, its memory-mapped maps)."""
    from benchmark.results.scoring import predictions_file, read_predictions

    file = predictions_file(Path(path))
    predictions, maps = read_predictions(file, with_maps=with_maps)
    return file, predictions, maps


def load_predictions(cfg: DictConfig, path: str | Path):
    """Read and validate one predictions file (and its maps) against the split's labels."""
    from benchmark.results.scoring import validate_predictions

    file, predictions, maps = _read(path)
    views = _views_of_maps(maps, file)
    labels, data = _labels_and_loader(cfg, views=views)
    map_shape = None if maps is None else (len(labels), len(views), *maps.shape[2:])
    predictions = validate_predictions(predictions, labels, maps=maps, map_shape=map_shape)
    return file, predictions, maps, labels, data


def _views_of_maps(maps: np.ndarray | None, file: Path) -> list[str] | None:
    """The views of saved maps: ``model.views`` of the run's ``config.yaml`` beside a run's
    ``predictions.parquet`` (any view list), else inferred from the shape (1 = root, 6 = all views)."""
    from omegaconf import OmegaConf

    from benchmark.constants import ROOT_VIEW, VIEWS
    from benchmark.results.scoring import PREDICTIONS_FILE
    from benchmark.views import canonical_views

    if maps is None:
        return None
    if maps.ndim != 5:
        raise BenchmarkError(f"maps.npy has shape {tuple(maps.shape)}; expected [N, V, T, H, W]")
    from benchmark.results.runs import CONFIG_FILE

    config = file.with_name(CONFIG_FILE)
    own = file.name == PREDICTIONS_FILE and config.is_file()  # another file in a run folder is not that run's
    stored = OmegaConf.select(OmegaConf.load(config), "model.views") if own else None
    if stored is not None:
        views = list(canonical_views(stored if isinstance(stored, str) else list(stored)))
        if maps.shape[1] != len(views):
            raise BenchmarkError(f"maps.npy has {maps.shape[1]} views but {config} says model.views={views}")
        return views
    if maps.shape[1] not in (1, len(VIEWS)):
        raise BenchmarkError(f"maps.npy has {maps.shape[1]} views; without a config.yaml (model.views) beside "
                             f"it, maps must hold 1 (root) or {len(VIEWS)} (all) views")
    return [ROOT_VIEW] if maps.shape[1] == 1 else list(VIEWS)


def format_metric(value: MetricValue | None) -> str:
    """``0.1234 [0.1000, 0.1500]``; the interval only when one was drawn (none for ``bootstrap.replicates=0``)."""
    if value is None:
        return "absent"
    if value.ci_low is None or value.ci_high is None:
        return f"{value.value:.4f}"
    return f"{value.value:.4f} [{value.ci_low:.4f}, {value.ci_high:.4f}]"


def score_command(cfg: DictConfig) -> str:
    from benchmark.metrics import evaluate
    from benchmark.results.scoring import label_arrays, prediction_arrays

    if not cfg.predictions:
        raise BenchmarkError("score needs a predictions file: score PREDICTIONS split=... [data=...]")
    path, predictions, maps, labels, data = load_predictions(cfg, cfg.predictions)
    kl, kl_note = _kl(path, predictions, maps, data)
    # load_predictions validated and ordered the predictions: score the arrays without aligning again.
    unit = bootstrap_unit(cfg, subset=data.subset, split=data.split)
    scores = evaluate(label_arrays(labels, unit=unit), prediction_arrays(predictions, kl=kl),
                      n_boot=int(cfg.bootstrap.replicates), seed=int(cfg.bootstrap.seed))
    where = cfg.subset if cfg.get("subset") is not None else cfg.split.name
    payload = {"predictions": str(path), "split": where, "data": cfg.data.name, "counts": scores.counts,
               "metrics": {k: (None if v is None else v.to_dict()) for k, v in scores.metrics.items()}}
    if cfg.out:
        from benchmark.atomic import write_once_json

        write_once_json(Path(cfg.out), payload)
    lines = [f"{k:<16} {format_metric(v)}" for k, v in scores.metrics.items()]
    return "\n".join([f"scored {path} on {cfg.data.name}/{where}: {scores.counts}", *kl_note, *lines])


def _kl(path: Path, predictions: pd.DataFrame, maps: np.ndarray | None, data) -> tuple[object, list[str]]:
    """The per-window KL terms to score: recomputed from the maps beside the predictions, or else read
    from the KL terms file an evaluation wrote beside them (a board ships that, not its maps); a line
    saying so in the second case, since those terms are the run's record, not recomputed here."""
    from benchmark.results.scoring import kl_terms_file, read_kl_terms

    if maps is not None:
        return kl_from_maps(data, maps, predictions.index.to_numpy()), []
    file = kl_terms_file(path)
    if not file.is_file():
        return None, []
    return (read_kl_terms(file, list(predictions["sample_id"])),
            [f"note: kl from the per-window terms recorded in {file} (no maps beside the predictions)"])


def compare_command(cfg: DictConfig) -> str:
    """Paired bootstrap of two prediction files: labels loaded once, maps never read, one bootstrap pass."""
    from benchmark.metrics import metric_info
    from benchmark.results.scoring import paired_bootstrap

    if not cfg.predictions or not cfg.other:
        given = "" if not (cfg.predictions or cfg.other) else f" (got only {cfg.predictions or cfg.other})"
        raise BenchmarkError(f"compare needs two prediction files{given}: compare PREDICTIONS_A other=PREDICTIONS_B "
                             "split=...")
    from benchmark.results.scoring import validate_predictions

    (path_a, a, _), (path_b, b, _) = (_read(p, with_maps=False) for p in (cfg.predictions, cfg.other))
    labels, data = _labels_and_loader(cfg)
    for path, frame in ((path_a, a), (path_b, b)):   # each checked on its own, so an error names its file
        try:
            validate_predictions(frame, labels)
        except BenchmarkError as exc:
            raise BenchmarkError(f"{path}: {exc}") from None
    results = paired_bootstrap(labels, a, b, metrics=COMPARE_METRICS,
                               unit=bootstrap_unit(cfg, subset=data.subset, split=data.split),
                               n_boot=int(cfg.bootstrap.replicates),
                               seed=int(cfg.bootstrap.seed))
    lines = [f"paired bootstrap, {path_a} minus {path_b} ({len(labels)} windows):"]
    for metric, r in results.items():
        better = "higher" if metric_info(metric).higher_is_better else "lower"
        lines.append(f"  {metric:<10} {better} is better  diff {r['diff']:+.4f} "
                     f"[{r['ci_low']:+.4f}, {r['ci_high']:+.4f}]  "
                     f"p={r['p_value']:.4f}")
    return "\n".join(lines)


def check_predictions_file(cfg: DictConfig) -> str:
    """``validate PREDICTIONS``: the file (and its maps) against the split's labels."""
    path, predictions, maps, labels, _ = load_predictions(cfg, cfg.predictions)
    return f"ok: {path} has valid predictions for all {len(labels)} windows" + ("" if maps is None else " and maps")


def predictions_origin(path: str | Path) -> tuple[str, dict[str, str]] | None:
    """The dataset a predictions file was made on and the overrides naming its windows, read from the
    record beside it: a run's ``result.json`` (its split), a board's ``<row>__<split>.json`` beside
    its published predictions, or an evaluation's ``evaluation.json`` (its subset); None for a file
    without one (a submission, a renamed file)."""
    from benchmark.results.evaluation import EVALUATION_FILE, load_evaluation
    from benchmark.results.runs import published_result_of
    from benchmark.results.schema import RESULT_FILE, load_result
    from benchmark.results.scoring import PREDICTIONS_FILE, predictions_file

    file = predictions_file(Path(path))
    published = published_result_of(file)
    if published is not None and published.is_file():      # a board's <row>__<split>.predictions.parquet
        result = load_result(published)
        return result.data.name, {"split": result.split.name}
    if file.name != PREDICTIONS_FILE:      # another file in a run folder is not that run's
        return None
    if file.with_name(RESULT_FILE).is_file():         # the validated readers name a damaged record's field
        result = load_result(file.with_name(RESULT_FILE))
        return result.data.name, {"split": result.split.name}
    if file.with_name(EVALUATION_FILE).is_file():
        evaluation = load_evaluation(file.with_name(EVALUATION_FILE))
        return evaluation.data.name, {"subset": evaluation.subset.name}
    return None


def follow_predictions(args: list[str]) -> list[str]:
    """``score`` / ``validate`` / ``compare`` overrides completed from the predictions' own record: without
    ``data=`` the dataset (and, without ``split=`` / ``subset=``, the windows) it was made on; a ``data=``
    that names another dataset is refused, naming both."""
    given = {a.partition("=")[0]: a.partition("=")[2] for a in args if "=" in a}
    path = given.get("predictions")
    origin = predictions_origin(path) if path else None
    if origin is None:
        return args
    name, windows = origin
    chosen = given.get("data", given.get("data.name"))
    if chosen is not None and chosen != name:
        raise BenchmarkError(f"{path} holds predictions for dataset {name!r}, not data={chosen!r}; drop data= "
                             f"(it is read from the predictions' record) or pass data={name}")
    extra = [] if chosen is not None else [f"data={name}"]
    if "split" not in given and "subset" not in given:
        extra += [f"{k}={v}" for k, v in windows.items()]
    return [*args, *extra]
