"""Every user-facing setting checked once, up front, for every command (``validate`` included).

Two stages, both ending in a one-line error that names the bad key or value and the valid ones:

- :func:`check_overrides`, before Hydra sees the command line: each override must parse (a
  non-ASCII unquoted value gets the quoting to use) and name an existing setting, with or
  without ``+``: Hydra itself answers a typo in several lines, and takes ``+modle=x`` as a new
  key nothing reads, so the default model would run silently.
- :func:`check_settings`, on the composed config, before the command runs: types and ranges
  (``seed=abc``, ``trainer.devices=0``, ``protocol.batch_size=0`` …), which would otherwise
  pass ``validate`` and fail deep inside a run, or not fail at all.

:func:`validate_command` is the ``validate`` command itself: a predictions file against its split
(``benchmark.eval.rescore``), or that the config builds its adapter, optimiser and run folder.
"""
from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from omegaconf import DictConfig, OmegaConf

from benchmark.errors import BenchmarkError, unknown_name

#: Config groups (a ``group=option`` override picks a file; rewrite_overrides checks the option).
GROUPS = ("data", "model", "split", "protocol", "trainer", "experiment", "paths")
#: Sections whose keys are free (adapter keyword arguments): a new key needs Hydra's ``+``, added here.
FREE_FORM = ("model.options",)
#: Commands that build a Lightning Trainer from ``trainer.*`` (only they import Lightning to check it).
TRAINING_COMMANDS = ("run", "validate")
#: Largest seed Lightning's ``seed_everything`` takes (beyond it, it silently draws a random seed).
MAX_SEED = 2**32 - 1
#: What ``protocol.monitor.metric`` may name: the module's logged validation values.
MONITOR_METRICS = ("val/loss", "val/col", "val/joint", "val/map", "val/col_auroc", "val/col_acc", "val/f1@4")


# ----------------------------------------------------------------------------- overrides

def _quote_hint(arg: str) -> str:
    key, _, value = arg.partition("=")
    return f"quote the value: \"{key}='{value}'\" (single quotes for Hydra, double quotes for the shell)"


def _parse(args: Sequence[str]) -> list[tuple[str, Any]]:
    """(argument, parsed override) for every override argument; flags and their values are skipped."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser = OverridesParser.create()
    parsed = []
    for arg in args:
        if arg.startswith("-") or not ("=" in arg or arg.startswith("~")):
            continue  # -m, --cfg job, ...
        try:
            parsed.append((arg, parser.parse_override(arg)))
        except HydraException as exc:  # the lexer's and the parser's errors
            if not arg.isascii():
                raise BenchmarkError(f"override {arg!r}: Hydra reads non-ASCII characters only inside quotes; "
                                     f"{_quote_hint(arg)}") from None
            first = str(exc).strip().splitlines()[0]
            raise BenchmarkError(f"override {arg!r} does not parse ({first}); {_quote_hint(arg)}") from None
    return parsed


def _composed(parsed: list[tuple[str, Any]]) -> dict[str, Any]:
    """The config the command line's group choices compose, as a plain dict (values unresolved)."""
    from hydra import compose, initialize_config_module

    groups = [arg for arg, o in parsed if o.key_or_group == "hydra.searchpath"]   # the user's config folders
    for _, o in parsed:
        if o.key_or_group in GROUPS and not o.is_delete() and o.key_or_group != "paths":
            value = o.value()
            choice = value if isinstance(value, str) else str(getattr(value, "list", [None])[0])
            groups.append(f"{'+' if o.is_add() else ''}{o.key_or_group}={choice}")
    with initialize_config_module(config_module="benchmark.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=groups)
    tree = OmegaConf.to_container(cfg, resolve=False)
    assert isinstance(tree, dict)
    return tree


def _lookup(tree: Mapping[str, Any], key: str) -> tuple[str, Any, str | None]:
    """(deepest existing prefix, its node, the first missing part or None when ``key`` exists)."""
    node: Any = tree
    done: list[str] = []
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return ".".join(done), node, part
        node = node[part]
        done.append(part)
    return key, node, None


def check_overrides(args: Sequence[str]) -> list[str]:
    """Refuse overrides that do not parse or name no setting; returns ``args`` with ``+`` added to new
    keys of a free-form section (``model.options.dim=64``) and to optional protocol keys a protocol
    leaves out (``OPTIONAL_KEYS``), which Hydra would otherwise refuse."""
    parsed = _parse(args)
    keys = [(arg, o) for arg, o in parsed
            if not o.key_or_group.startswith(("hydra.", "hydra/")) and o.key_or_group != "hydra"
            and not (o.key_or_group in GROUPS and not o.is_delete())]
    if not keys:
        return list(args)
    tree = _composed(parsed)
    added: set[str] = set()
    for arg, o in keys:
        key = o.key_or_group
        if "/" in key:
            raise unknown_name("config group", key, GROUPS)
        prefix, node, missing = _lookup(tree, key)
        if missing is None and o.is_delete() and not any(key.startswith(f + ".") for f in FREE_FORM):
            raise BenchmarkError(f"{arg!r}: a setting cannot be deleted (the code's default would run under the "
                                 f"same name); set it instead, e.g. {key}=<value>")
        if missing is None:
            if o.is_add() and node is not None:  # Hydra appends only where the value is null
                raise BenchmarkError(f"{arg!r}: {key} is already set; set it without '+': {arg[1:]}")
            continue
        section = node if isinstance(node, Mapping) else None
        free = any(prefix == f or prefix.startswith(f + ".") for f in FREE_FORM) or key in OPTIONAL_KEYS
        if free and section is not None and not o.is_delete():
            if not (o.is_add() or o.is_force_add()):
                added.add(arg)
            continue
        where = f"{prefix}." if prefix else ""
        choices = [f"{where}{k}" for k in (section or {})]
        choices += [k for k in OPTIONAL_KEYS if k.rpartition(".")[0] == prefix and k not in choices]
        raise unknown_name("setting", key, choices, limit=40)
    return [f"+{a}" if a in added else a for a in args]


# ----------------------------------------------------------------------------- values

Check = Callable[[Any], str | None]


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return (isinstance(v, (int, float)) and not isinstance(v, bool)) and math.isfinite(v)


def integer(low: int | None = None, high: int | None = None, *, none: bool = False) -> Check:
    """An integer in [low, high] (``none``: or null)."""
    def check(v: Any) -> str | None:
        if v is None and none:
            return None
        if _is_int(v) and (low is None or v >= low) and (high is None or v <= high):
            return None
        span = (f" >= {low}" if high is None else f" in [{low}, {high}]") if low is not None else ""
        return f"must be an integer{span}{' or null' if none else ''}"
    return check


def number(low: float, *, above: bool = False, below: float | None = None) -> Check:
    """A finite number >= low (``above``: > low), and < ``below`` when given."""
    def check(v: Any) -> str | None:
        if _is_number(v) and (v > low if above else v >= low) and (below is None or v < below):
            return None
        rule = f"{'>' if above else '>='} {low:g}" + (f" and < {below:g}" if below is not None else "")
        return f"must be a number {rule}"
    return check


def fraction(v: Any) -> str | None:
    return None if _is_number(v) and 0 <= v <= 1 else "must be a number in [0, 1]"


def boolean(v: Any) -> str | None:
    return None if isinstance(v, bool) else "must be true or false"


def text(v: Any) -> str | None:
    return None if isinstance(v, str) and v else "must be a non-empty string"


def folder_name(v: Any) -> str | None:
    """A name that becomes one folder of a path (benchmark.names): it may not leave its root."""
    from benchmark.names import RULE, SAFE_NAME

    return None if isinstance(v, str) and SAFE_NAME.fullmatch(v) else RULE


def choice(options: Sequence[Any], *, none: bool = False) -> Check:
    """One of ``options`` (``none``: or null); the error suggests the closest."""
    def check(v: Any) -> str | None:
        if (v is None and none) or (v in options and type(v) in {type(o) for o in options}):
            return None
        close = difflib.get_close_matches(str(v), [str(o) for o in options], n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return f"must be one of {', '.join(map(str, options))}{' or null' if none else ''}{hint}"
    return check


def batches(v: Any) -> str | None:
    """Lightning's ``limit_*_batches``: a count >= 1 or a fraction in (0, 1]."""
    if (_is_int(v) and v >= 1) or (isinstance(v, float) and 0.0 < v <= 1.0):
        return None
    return "must be an integer >= 1 (batches) or a fraction in (0, 1]"


def devices(v: Any) -> str | None:
    if v == "auto" or (_is_int(v) and v >= 1):
        return None
    if isinstance(v, (list, tuple)) and v and all(_is_int(d) and d >= 0 for d in v) and len(set(v)) == len(v):
        return None
    return "must be an integer >= 1, 'auto' (every device) or a list of distinct device indices"


def views(v: Any) -> str | None:
    from benchmark.views import resolve_views

    try:
        resolve_views(list(v) if isinstance(v, (list, tuple)) else v)
    except (BenchmarkError, TypeError) as exc:
        return str(exc)
    return None


def shard(v: Any) -> str | None:
    """``generate shard=k/n`` (0 <= k < n) or null."""
    if v in (None, "", "null"):
        return None
    k, sep, n = str(v).partition("/")
    if sep and k.isdigit() and n.isdigit() and int(n) >= 1 and int(k) < int(n):
        return None
    return "must be k/n with 0 <= k < n and n >= 1 (e.g. shard=0/4), or null"


def milestones(v: Any) -> str | None:
    if isinstance(v, (list, tuple)) and all(_is_int(m) and m >= 1 for m in v) and list(v) == sorted(set(v)):
        return None
    return "must be an increasing list of epochs >= 1"


def _split_versions() -> tuple[int, ...]:
    from benchmark.data.splits import SPLIT_VERSIONS

    return tuple(sorted(SPLIT_VERSIONS))


def _sizes() -> tuple[str, ...]:
    from benchmark.registry import SIZES

    return SIZES


def _pretrained_modes() -> tuple[object, ...]:
    from benchmark.train.pretrained import PRETRAINED_MODES

    return PRETRAINED_MODES


def nullable(check: Check) -> Check:
    """``check``, or null (a command argument that is unset)."""
    def wrapped(v: Any) -> str | None:
        return None if v is None else check(v)
    return wrapped


def optional(check: Check) -> Check:
    """Marks a documented protocol key a protocol file may leave out (it has a default,
    docs/protocol.md): setting one where it is absent adds it, as ``model.options`` entries are added."""
    def wrapped(v: Any) -> str | None:
        return check(v)
    wrapped.optional = True  # type: ignore[attr-defined]
    return wrapped


SETTINGS: dict[str, Check] = {
    "seed": integer(0, MAX_SEED),
    "resume": boolean, "merge": boolean,
    "workers": integer(1), "shard": shard,
    "samples": integer(1), "split_version": lambda v: choice(_split_versions(), none=True)(v),
    "stride_frames": integer(1, none=True),
    "bootstrap.replicates": integer(0), "bootstrap.seed": integer(0, MAX_SEED),
    "bootstrap.unit": choice(("auto", "sequence", "scene")),
    "joint_decision": choice(("val", "fixed")),
    "pretrain.steps": integer(1), "pretrain.batch": integer(1), "pretrain.lr": number(0.0, above=True),
    "pretrain.seed": integer(0, MAX_SEED), "pretrain.shuffle": fraction, "pretrain.corpus": nullable(folder_name),
    "profile.batch_size": integer(1), "profile.steps": integer(1), "profile.device": choice(("auto", "cpu", "cuda")),
    "size": lambda v: choice(_sizes(), none=True)(v),
    "model.views": views, "model.modality": choice(("rgb", "depth")), "model.map": boolean,
    "model._target_": optional(text),     # an adapter class by import path, instead of model.name (docs/adapters.md)
    "model.size": lambda v: choice(_sizes(), none=True)(v),
    "data.name": folder_name, "protocol.name": folder_name, "name": nullable(folder_name),
    "protocol.size": lambda v: choice(_sizes())(v),
    "protocol.pretrained": optional(lambda v: choice(_pretrained_modes())(v)),
    "protocol.image_size": integer(1), "protocol.batch_size": integer(1), "protocol.eval_batch_size": integer(1),
    "protocol.max_epochs": integer(1), "protocol.limit_train_batches": batches, "protocol.limit_val_batches": batches,
    "protocol.heatmap_sigma": number(0.0), "protocol.num_workers": integer(0),
    "protocol.optimizer.lr": number(0.0, above=True), "protocol.optimizer.weight_decay": number(0.0),
    "protocol.optimizer.momentum": number(0.0, below=1.0), "protocol.optimizer.decay_all": optional(boolean),
    "protocol.optimizer.init_lr_scale": optional(number(0.0, above=True)),
    "protocol.scheduler.milestones": milestones, "protocol.scheduler.gamma": number(0.0, above=True),
    "protocol.scheduler.warmup_fraction": number(0.0, below=1.0),
    "protocol.loss_weights.col": number(0.0), "protocol.loss_weights.joint": number(0.0),
    "protocol.loss_weights.map": number(0.0), "protocol.loss_weights.joint_pos": optional(number(0.0, above=True)),
    "protocol.augment.color": optional(fraction), "protocol.augment.shuffle": optional(fraction),
    "protocol.monitor.metric": choice(MONITOR_METRICS), "protocol.monitor.mode": choice(("min", "max")),
    "trainer.devices": devices, "trainer.num_nodes": integer(1), "trainer.deterministic": boolean,
    "trainer.log_every_n_steps": integer(1),
}
#: The protocol keys marked ``optional`` above (check_overrides adds their ``+``).
OPTIONAL_KEYS = tuple(key for key, check in SETTINGS.items() if getattr(check, "optional", False))


def _lightning_settings() -> dict[str, Check]:
    """The trainer settings whose valid values Lightning's registries define (imports Lightning).

    The precision names are private to Lightning: a version without them leaves precision to Lightning.
    """
    import typing

    from lightning.pytorch.accelerators import AcceleratorRegistry
    from lightning.pytorch.strategies import StrategyRegistry

    checks = {"trainer.accelerator": choice(sorted({"auto", "gpu", *AcceleratorRegistry.available_accelerators()})),
              "trainer.strategy": choice(sorted({"auto", *StrategyRegistry.available_strategies()}))}
    try:
        from lightning.fabric.connector import _PRECISION_INPUT_INT, _PRECISION_INPUT_STR, _PRECISION_INPUT_STR_ALIAS
    except ImportError:
        return checks
    precisions = [*typing.get_args(_PRECISION_INPUT_STR), *typing.get_args(_PRECISION_INPUT_STR_ALIAS),
                  *typing.get_args(_PRECISION_INPUT_INT)]
    return {**checks, "trainer.precision": choice(precisions)}


def check_settings(cfg: DictConfig, command: str) -> None:
    """Types and ranges of every user-facing setting present in ``cfg``; the first bad one is an error."""
    from benchmark.train.module import OPTIMIZERS, SCHEDULERS

    checks = {**SETTINGS, "protocol.optimizer.name": choice(OPTIMIZERS), "protocol.scheduler.name": choice(SCHEDULERS)}
    if command in TRAINING_COMMANDS:
        checks.update(_lightning_settings())
    for key, check in checks.items():
        value = OmegaConf.select(cfg, key, default=_ABSENT, throw_on_missing=False)
        if value is _ABSENT:
            continue  # optional in some protocols (loss_weights, monitor, ...)
        if isinstance(value, DictConfig) or OmegaConf.is_list(value):
            value = OmegaConf.to_container(value, resolve=True)
        problem = check(value)
        if problem:
            raise BenchmarkError(f"{key}={value!r}: {problem}")
    if cfg.get("avoid") is not None:       # the avoid section's own checks, for validate and every command
        from benchmark.avoid.command import AvoidSettings

        AvoidSettings.from_config(cfg.avoid)


_ABSENT = object()


# ----------------------------------------------------------------------------- the validate command

def dry_run(adapter: Any, *, image_size: int) -> None:
    """One forward pass on a dummy batch of two windows through the contract check, so a wrong output
    shape fails ``validate`` instead of the first training batch."""
    import torch

    from benchmark.constants import NUM_FRAMES
    from benchmark.contract import call_adapter

    channels = 3 if adapter.modality == "rgb" else 1
    frames = torch.rand(2, len(adapter.views), NUM_FRAMES, channels, image_size, image_size)
    was_training = adapter.training
    adapter.eval()
    with torch.no_grad():
        call_adapter(adapter, frames)
    adapter.train(was_training)


def validate_command(cfg: DictConfig) -> str:
    """Check a predictions file against its split, or (without one) that the config can run."""
    if cfg.predictions:
        from benchmark.eval.rescore import check_predictions_file

        return check_predictions_file(cfg)
    import json

    from benchmark.data.paths import check_not_corpus, load_tier_config
    from benchmark.data.splits import load_split
    from benchmark.eval.context import build_adapter_for
    from benchmark.profiling import parameter_count
    from benchmark.train.module import check_optim_names
    from benchmark.train.runner import resolve_run

    check_not_corpus(cfg.data)
    if cfg.data.get("kind") == "synth":
        load_tier_config(cfg.data.name)
        split = load_split(cfg.data.name)
        split_info = f"split file {split.path.name} (sha256 {split.sha256[:12]})"
    else:
        split_info = "native dataset"
    adapter = build_adapter_for(cfg)
    dry_run(adapter, image_size=int(cfg.protocol.image_size))
    check_optim_names(cfg.protocol.optimizer, cfg.protocol.scheduler)
    params = parameter_count(adapter)
    paths = resolve_run(cfg).paths
    from benchmark.eval.context import adapter_name, model_config

    return (f"ok: model {adapter_name(model_config(cfg))} ({params:,} parameters, views {list(adapter.views)}, "
            f"{adapter.modality}, map={adapter.predicts_map}); data {cfg.data.name}, {split_info}; "
            f"protocol {cfg.protocol.name}; run folder {paths.eval_dir}\n"
            + json.dumps(OmegaConf.to_container(cfg.protocol, resolve=True)))
