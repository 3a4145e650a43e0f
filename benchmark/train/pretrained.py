"""``model.init``: the pretrained file a training starts from.

It is resolved (and hashed) when the run folder is named, before any data is prepared, so a
missing or unusable file fails at once; the folder name carries the file's sha256 prefix and
``train.json`` / ``result.json`` record its path, sha256 and what was loaded. A protocol's
``pretrained`` says where a trainable adapter without ``model.init`` starts: ``false``, from its
own random initialisation; ``true`` (``paper``), from its standard public file (``INIT_FILE``) in
``paths.pretrained``; ``shipped`` (``cpu``), from the weights the adapter ships
(``SHIPPED_INIT``, the simulator-pretrained backbone of baselines/backbone.py; a tier may ship its
own, pretrained on its training scenes: :func:`tier_variant`), or from random weights where it
ships none.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from benchmark.atomic import sha256_file
from benchmark.errors import BenchmarkError

#: A protocol's ``pretrained``: random weights, the adapter's public file, or the weights it ships.
PRETRAINED_MODES: tuple[object, ...] = (False, True, "shipped")

@dataclass(frozen=True, kw_only=True)
class InitFile:
    path: Path
    sha256: str
    #: Chosen by ``pretrained: shipped`` (not named by the user): a file that does not fit says how to opt out.
    shipped: bool = False

    @property
    def key(self) -> str:
        """The run-folder suffix that keeps trainings from different files apart."""
        return f"init{self.sha256[:8]}"


def tier_file(shipped: Path, tier: str) -> Path:
    """Where a tier's own backbone lives: the shipped file's name with ``_<tier>`` before its size suffix
    (``timesformer_jointst_simdepth_synth_scenes_cpu.pyth`` beside ``timesformer_jointst_simdepth_cpu.pyth``,
    which synth_small's training subset made); ``copilot-bench pretrain`` writes it there by default."""
    stem, sep, size = shipped.stem.rpartition("_")
    return shipped.with_name(f"{stem}_{tier}{sep}{size}{shipped.suffix}")


def tier_variant(shipped: Path, tier: str | None) -> Path:
    """The backbone a tier ships for itself, pretrained on that tier's ``train`` subset only
    (:func:`tier_file`), where it exists; else the shipped file, which every other tier uses."""
    own = tier_file(shipped, tier) if tier else None
    return own if own is not None and own.is_file() else shipped


def resolve_init(model: Mapping[str, Any], protocol: DictConfig, *, pretrained_dir: str | Path,
                 tier: str | None = None) -> InitFile | None:
    """The file a training of ``model`` (a model config with its size filled in) on dataset ``tier``
    starts from, or None."""
    from benchmark.registry import factory_for

    factory, label = factory_for(model)
    explicit = model.get("init")
    trainable = bool(getattr(factory, "trainable", True))
    mode = protocol.get("pretrained", False)
    if not any(mode == m and type(mode) is type(m) for m in PRETRAINED_MODES):   # 1 == True, but 1 is no mode
        raise BenchmarkError(f"protocol {protocol.name!r}: pretrained={mode!r} is not one of "
                             f"{', '.join(map(repr, PRETRAINED_MODES))} (docs/protocol.md)")
    if explicit:
        if not trainable:
            raise BenchmarkError(f"adapter {label!r} is not trained (it counts the training labels), so it takes no "
                                 f"pretrained weights; got model.init={explicit!r}. Set model.init=null")
        if not callable(getattr(factory, "load_init", None)):
            raise BenchmarkError(f"adapter {label!r} cannot start from pretrained weights (it has no load_init "
                                 f"method, docs/adapters.md); got model.init={explicit!r}. Set model.init=null")
        path = Path(str(explicit)).expanduser()
        if not path.is_file():
            raise BenchmarkError(f"model.init={explicit!r}: no such file")
    elif mode == "shipped" and trainable:
        shipped = getattr(factory, "SHIPPED_INIT", None)
        if shipped is None:
            return None
        path = tier_variant(Path(shipped), tier)
        if not path.is_file():
            raise BenchmarkError(
                f"protocol {protocol.name!r} starts {label} from the weights it ships, {path}, which is missing "
                "(`copilot-bench pretrain` makes it); protocol.pretrained=false trains from random weights")
        return InitFile(path=path.absolute(), sha256=sha256_file(path), shipped=True)
    elif mode is True and trainable:
        standard = getattr(factory, "INIT_FILE", None)
        if standard is None or not callable(getattr(factory, "load_init", None)):
            raise BenchmarkError(f"protocol {protocol.name!r} fine-tunes from pretrained weights, but adapter "
                                 f"{label!r} has no loader for them (INIT_FILE and load_init, docs/adapters.md); "
                                 "protocol=paper_scratch trains it from random weights")
        path = Path(pretrained_dir).expanduser() / standard.name
        if not path.is_file():
            raise BenchmarkError(
                f"protocol {protocol.name!r} fine-tunes {label} from pretrained weights: get {standard.name} "
                f"({standard.what}; {standard.url}) and put it at {path.absolute()} (paths.pretrained), or pass "
                f"model.init=PATH; protocol=paper_scratch trains from random weights instead")
    else:
        return None
    return InitFile(path=path.absolute(), sha256=sha256_file(path))


def init_for(cfg: DictConfig, model: Mapping[str, Any]) -> InitFile | None:
    """``resolve_init`` with the protocol and ``paths.pretrained`` of a composed config."""
    return resolve_init(model, cfg.protocol, pretrained_dir=cfg.paths.pretrained, tier=str(cfg.data.name))


def load_init(adapter: Any, init: InitFile, *, verbose: bool) -> tuple[dict[str, Any], frozenset[str]]:
    """Load ``init`` into a freshly built adapter (after its own initialisation, before the first
    step); prints the loader's summary and returns what ``train.json`` records and the names of the
    adapter tensors the file gave (``optimizer.init_lr_scale`` trains those at a scaled lr)."""
    try:
        report = adapter.load_init(init.path)
    except BenchmarkError as exc:
        if not init.shipped:
            raise
        raise BenchmarkError(f"{exc} (the protocol's pretrained=shipped starts from this file, made for the "
                             "shipped size and options; "
                             "protocol.pretrained=false trains from random weights)") from None
    if verbose:
        print(report.summary(), flush=True)
    return {"path": str(init.path), "sha256": init.sha256, **report.to_record()}, frozenset(report.loaded)
