"""The versioned ``result.json`` of one run (docs/spec.md §6): dataclasses, JSON round-trip, validation.

Validation is strict (unknown fields are errors too) so a typo in a hand-edited or
foreign result file is caught before it reaches a table. Metric names and ranges come from the
metric table (:mod:`benchmark.metrics.table`): a percent metric is a fraction in [0, 1], a
metric in nats is >= 0; tables render percentages.
"""
from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from benchmark.atomic import write_once_bytes
from benchmark.constants import MODALITIES, SPLIT_TEST_SUBSET, VIEWS
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.metrics import PERCENT, MetricValue, metric_info, metric_names

SCHEMA_VERSION = 1
#: A run's result file name inside its split folder (``<run>/<split>/result.json``).
RESULT_FILE = "result.json"
STATUSES: tuple[str, ...] = ("complete",)
SPLITS: tuple[str, ...] = tuple(SPLIT_TEST_SUBSET)
VIEW_SETS: tuple[str, ...] = ("root", "all")


@dataclass(kw_only=True)
class ModelInfo:
    name: str
    views: str | list[str]
    modality: str
    map: bool
    size: str
    num_parameters: int

    @property
    def views_key(self) -> str:
        """"root", "all" or the listed views joined by "+" (a table row key component)."""
        from benchmark.results.runs import views_key

        return views_key(self.views)


@dataclass(kw_only=True)
class DataInfo:
    name: str
    version: str | int
    dataset_hash: str
    labels_hash: str
    frames_hash: str


@dataclass(kw_only=True)
class SplitInfo:
    name: str
    subset: str
    file: str
    sha256: str


@dataclass(kw_only=True)
class Seeds:
    seed: int
    bootstrap_seed: int


@dataclass(kw_only=True)
class Provenance:
    #: None where the package runs from no git checkout (installed from a wheel).
    git_revision: str | None
    git_dirty: bool | None
    packages: dict[str, str]
    hardware: dict[str, Any]
    python: str


@dataclass(kw_only=True)
class Timing:
    train_wall_s: float | None
    eval_wall_s: float | None
    total_wall_s: float | None


@dataclass(kw_only=True)
class ResultRecord:
    schema_version: int
    run_id: str
    status: str
    created: str
    model: ModelInfo
    protocol: str
    data: DataInfo
    split: SplitInfo
    counts: dict[str, int]
    metrics: dict[str, MetricValue | None]
    curves: dict[str, Any]
    seeds: Seeds
    provenance: Provenance
    timing: Timing
    #: Optional training summary from the runner (best epoch, losses, ...); not used by tables.
    training: dict[str, Any] = field(default_factory=dict)
    #: Files behind the numbers, relative to the result file, with their sha256
    #: (``{"predictions": {"file", "sha256"}, "model": {...}}``); ``tables`` publishes them beside it.
    artifacts: dict[str, Any] = field(default_factory=dict)
    #: The resolved settings the result depends on besides its run folder's name (protocol, model,
    #: seed, bootstrap): a finished result is reused only under equal ones. Empty in older results.
    settings: dict[str, Any] = field(default_factory=dict)
    #: The joint decision applied to the predictions (benchmark.eval.decision: rule, per-joint
    #: thresholds, the checkpoint and val subset they were fitted on). Empty in older results (0.5).
    decision: dict[str, Any] = field(default_factory=dict)
    #: Where the record was read from (not serialised); names the file in table errors.
    source: str = field(default="<memory>", compare=False)

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        del out["source"]
        return out

    def to_json(self) -> str:
        """Deterministic JSON (sorted keys, 2-space indent, trailing newline)."""
        return json.dumps(self.to_dict(), indent=2, sort_keys=True, allow_nan=False) + "\n"

    @staticmethod
    def from_json(text: str, *, source: str = "<string>") -> ResultRecord:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise BenchmarkError(f"{source}: not valid JSON ({err})") from None
        return validate_result(data, source=source)


_JSON_NAMES: dict[Any, str] = {
    type(None): "null", bool: "true/false", int: "an integer", float: "a finite number", str: "a string",
}


def _type_name(hint: Any) -> str:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return " or ".join(_type_name(o) for o in typing.get_args(hint))
    if typing.get_origin(hint) is list:
        return f"a list ({_type_name(typing.get_args(hint)[0])} each)"
    return _JSON_NAMES.get(hint, getattr(hint, "__name__", str(hint)))


def _convert(value: Any, hint: Any, where: str, source: str) -> Any:
    """Check ``value`` against a type hint, building nested dataclasses; error names the field."""
    origin = typing.get_origin(hint)
    if hint is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        options = [o for o in typing.get_args(hint) if o is not type(None)]
        if value is None and len(options) < len(typing.get_args(hint)):
            return None
        if len(options) == 1:  # Optional[X]: report X's own (possibly nested) error
            return _convert(value, options[0], where, source)
        for option in options:
            try:
                return _convert(value, option, where, source)
            except BenchmarkError:
                continue
        raise BenchmarkError(f"{source}: field {where!r} must be {_type_name(hint)}, got {value!r}"[:300])
    if dataclasses.is_dataclass(hint):
        return build_record(hint, value, where, source)
    if origin is dict or origin is list:
        container = dict if origin is dict else list
        if not isinstance(value, container):
            raise BenchmarkError(f"{source}: field {where!r} must be a {container.__name__}, "
                                 f"got {type(value).__name__}")
        item = typing.get_args(hint)[-1]
        if origin is dict:
            return {str(k): _convert(v, item, f"{where}.{k}", source) for k, v in value.items()}
        return [_convert(v, item, f"{where}[{i}]", source) for i, v in enumerate(value)]
    ok = {
        type(None): value is None,
        bool: isinstance(value, bool),
        int: isinstance(value, int) and not isinstance(value, bool),
        float: isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value),
        str: isinstance(value, str),
    }[hint]
    if not ok:
        raise BenchmarkError(f"{source}: field {where!r} must be {_JSON_NAMES[hint]}, got {value!r}"[:300])
    return float(value) if hint is float else value


def build_record(cls: type, value: Any, where: str, source: str) -> Any:
    """``value`` as the dataclass ``cls``, every field checked against its type hint (strict: unknown
    and missing fields are errors naming ``source`` and the field)."""
    if not isinstance(value, dict):
        raise BenchmarkError(f"{source}: field {where or '(top level)'!r} must be an object, "
                             f"got {type(value).__name__}")
    hints = typing.get_type_hints(cls)
    fields = [f for f in dataclasses.fields(cls) if f.name != "source"]
    names = [f.name for f in fields]
    optional = {f.name for f in fields
                if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING}
    prefix = f"{where}." if where else ""
    missing = [n for n in names if n not in value and n not in optional]
    if missing:
        raise BenchmarkError(f"{source}: missing field(s) {', '.join(prefix + n for n in missing)}")
    unknown = sorted(set(value) - set(names))
    if unknown:
        raise BenchmarkError(f"{source}: unknown field(s) {', '.join(prefix + n for n in unknown)}; "
                             f"valid: {', '.join(names)}")
    return cls(**{n: _convert(value[n], hints[n], prefix + n, source) for n in names if n in value})


def check_metrics(metrics: dict[str, MetricValue | None], source: str) -> None:
    """Every metric is one of the metric table's and lies in its unit's range."""
    known = metric_names(kl=True)
    for name, metric in metrics.items():
        if name not in known:
            err = unknown_name("metric", name, known)
            raise BenchmarkError(f"{source}: field 'metrics.{name}': {err}")
        if metric is None:
            continue
        upper = 1.0 if metric_info(name).unit == PERCENT else math.inf
        for part in ("value", "ci_low", "ci_high"):
            number = getattr(metric, part)
            if number is not None and not 0.0 <= number <= upper:
                raise BenchmarkError(
                    f"{source}: field 'metrics.{name}.{part}' is {number}; must lie in [0, {upper}]"
                )
        if metric.ci_low is not None and metric.ci_high is not None and metric.ci_low > metric.ci_high:
            raise BenchmarkError(f"{source}: field 'metrics.{name}' has ci_low {metric.ci_low} above ci_high "
                                 f"{metric.ci_high}; an interval's low end is never above its high end")


def check_counts(counts: dict[str, int], source: str) -> None:
    """Counts of windows, sequences and scenes are never negative."""
    for name, count in counts.items():
        if count < 0:
            raise BenchmarkError(f"{source}: field 'counts.{name}' is {count}; a count is 0 or more")


def _check_choice(source: str, where: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise BenchmarkError(f"{source}: field {where!r} is {value!r}; valid: {', '.join(choices)}")


def _check_semantics(record: ResultRecord, source: str) -> None:
    _check_choice(source, "status", record.status, STATUSES)
    _check_choice(source, "split.name", record.split.name, SPLITS)
    _check_choice(source, "model.modality", record.model.modality, MODALITIES)
    views = record.model.views
    if isinstance(views, str):
        _check_choice(source, "model.views", views, VIEW_SETS)
    else:
        bad = [v for v in views if v not in VIEWS]
        if bad or not views:
            raise BenchmarkError(f"{source}: field 'model.views' lists unknown view(s) {bad or '(empty)'}; "
                                 f"valid: {', '.join(VIEWS)}")
    try:
        datetime.fromisoformat(record.created)
    except ValueError:
        raise BenchmarkError(f"{source}: field 'created' is {record.created!r}, not an ISO 8601 time") from None
    check_metrics(record.metrics, source)
    check_counts(record.counts, source)


def validate_result(d: dict[str, Any], *, source: str = "<dict>") -> ResultRecord:
    """Parse a result dict; errors name ``source`` and the bad or missing field."""
    if not isinstance(d, dict):
        raise BenchmarkError(f"{source}: a result must be a JSON object, got {type(d).__name__}")
    version = d.get("schema_version")
    if version != SCHEMA_VERSION:
        raise BenchmarkError(
            f"{source}: schema_version {version!r} is not supported; this copilot-bench reads version {SCHEMA_VERSION}"
        )
    record = build_record(ResultRecord, d, "", source)
    record.source = source
    _check_semantics(record, source)
    return record


def load_result(path: Path) -> ResultRecord:
    """Read and validate one result file."""
    try:
        text = path.read_text()
    except OSError as err:
        raise BenchmarkError(f"cannot read result file {path}: {err.strerror}") from None
    return ResultRecord.from_json(text, source=str(path))


def write_result(record: ResultRecord, path: Path) -> Path:
    """Validate (round-trip) and write ``record`` to ``path`` atomically; a finished result is never replaced."""
    text = record.to_json()
    validate_result(json.loads(text), source=str(path))
    write_once_bytes(path, text.encode())
    return path


def artifact_bytes(file: Path, recorded: str, *, source: str) -> bytes:
    """The bytes of a file a record hashed, refused when it is missing or no longer has the recorded
    sha256: the one check behind every reuse (:func:`verify_artifacts`) and ``tables``' publishing, which
    copies the very bytes it checked."""
    import hashlib

    if not file.is_file():
        raise BenchmarkError(f"{source} lists {file} as an artifact, but it is missing")
    data = file.read_bytes()
    actual = hashlib.sha256(data).hexdigest()
    if actual != recorded:
        raise BenchmarkError(f"{file} has sha256 {actual[:12]}…, but {source} recorded {recorded[:12]}…; "
                             "it was changed after evaluation")
    return data


def verify_artifacts(folder: Path, artifacts: dict[str, Any], *, source: str) -> None:
    """Refuse a finished result or evaluation whose recorded files (``artifacts``: kind -> file relative
    to ``folder`` and sha256) are missing or changed: reusing it would show numbers its files no longer
    back."""
    for artifact in artifacts.values():
        artifact_bytes(folder / artifact["file"], artifact["sha256"], source=source)
