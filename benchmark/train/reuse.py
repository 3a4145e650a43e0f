"""When a finished result or training may be reused: only when it was made with this command's settings.

A run folder's name carries the data, protocol name, model key and seed, but a protocol
edited under the same name (``protocol.max_epochs=2``), another bootstrap, a changed split
file or dataset are not in it. A result records the resolved settings it depends on
(``result.json`` ``settings``), a training its identity (``train.json``); results and trainings
made before they recorded them are compared through the ``config.yaml`` written beside them.
A difference is refused, naming every key that differs.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from benchmark.errors import BenchmarkError
from benchmark.eval.context import DataSpec
from benchmark.eval.decision import LEGACY_DECISION
from benchmark.eval.evaluate import run_settings

#: Shown per differing key; a differing protocol section lists its own keys instead.
MAX_SHOWN = 120


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= MAX_SHOWN else text[: MAX_SHOWN - 3] + "..."


def same_value(a: Any, b: Any) -> bool:
    """Equal with their types: ``limit_train_batches`` 1 (one batch) is not 1.0 (the whole subset),
    nor ``True`` 1; lists compare item by item."""
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def differences(recorded: Any, now: Any, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ (with their types), as ``key (<there> there, <now> now)``; a
    missing key reads as None."""
    if isinstance(recorded, Mapping) and isinstance(now, Mapping):
        out: list[str] = []
        for key in sorted(set(recorded) | set(now), key=str):
            out += differences(recorded.get(key), now.get(key), f"{prefix}{key}.")
        return out
    if same_value(recorded, now):
        return []
    return [f"{prefix.rstrip('.')} ({_short(recorded)} there, {_short(now)} now)"]


def _refuse(what: str, folder: Path, diffs: list[str]) -> BenchmarkError:
    return BenchmarkError(f"{what} {folder} was made with other settings: {'; '.join(diffs)}; "
                          "delete it or use another paths.runs")


def _stored_config(folder: Path) -> DictConfig | None:
    from benchmark.results.runs import CONFIG_FILE

    path = folder / CONFIG_FILE
    return OmegaConf.load(path) if path.is_file() else None  # type: ignore[return-value]


def check_result_reusable(settings: Mapping[str, Any], data: DataSpec, eval_dir: Path, record: Any) -> None:
    """Refuse a finished result made with other ``settings`` (``run_settings`` of this command's config)
    or on another split file, labels or frames of ``data``.

    ``record`` is its :class:`~benchmark.results.schema.ResultRecord`; one without ``settings`` (an
    older one) is compared through the ``config.yaml`` of its folder.
    """
    from benchmark.data.splits import find_split

    recorded = record.settings
    if not recorded:
        stored = _stored_config(eval_dir)
        if stored is None:
            raise BenchmarkError(f"finished run {eval_dir} records no settings and has no config.yaml to compare; "
                                 "delete it to rerun")
        recorded = run_settings(stored)
    if isinstance(recorded.get("bootstrap"), Mapping):   # recorded before the unit was a setting: sequences
        recorded = {**recorded, "bootstrap": {"unit": "sequence", **recorded["bootstrap"]}}
    recorded = {"joint_decision": LEGACY_DECISION, **recorded}   # recorded before the decision existed: 0.5
    diffs = differences(recorded, settings)
    try:
        split = find_split(data.name, data.folder)
    except BenchmarkError:
        split = None  # no split file now: the run itself will say so if it gets that far
    if split is not None:
        diffs += differences({"split_sha256": record.split.sha256, "labels_sha256": record.data.labels_hash},
                             {"split_sha256": split.sha256, "labels_sha256": split.labels_sha256})
    frames = _frames_sha256(data.folder)
    if frames is not None:
        diffs += differences({"frames_sha256": record.data.frames_hash}, {"frames_sha256": frames})
    if diffs:
        raise _refuse("finished run", eval_dir, diffs)
    from benchmark.results.schema import RESULT_FILE, verify_artifacts

    verify_artifacts(eval_dir, record.artifacts, source=str(eval_dir / RESULT_FILE))


def _frames_sha256(folder: Path) -> str | None:
    """The frames hash of the dataset in ``folder`` as it is now (None when it is not there: the run
    will generate it or say why not); opening re-hashes every file changed since its last check."""
    from benchmark.data.format import open_dataset

    if not (folder / "dataset.json").is_file():
        return None
    return open_dataset(folder).frames_sha256


def check_training_reusable(train_dir: Path, recorded: Mapping[str, Any], identity: Mapping[str, Any], *,
                            what: str) -> None:
    """Refuse a training (finished, or interrupted and about to be resumed) whose identity differs.

    A record without the resolved protocol (an older one) is compared through the training's
    ``config.yaml``; when both carry the protocol its hash adds nothing and is left out.
    """
    recorded = dict(recorded)
    if "protocol" not in recorded:
        stored = _stored_config(train_dir)
        if stored is not None:
            recorded["protocol"] = OmegaConf.to_container(stored.protocol, resolve=True)
    now = dict(identity)
    if "protocol" in recorded:
        recorded.pop("protocol_sha256", None)
        now.pop("protocol_sha256", None)
    diffs = differences(recorded, now)
    if diffs:
        raise _refuse(what, train_dir, diffs)
