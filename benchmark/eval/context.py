"""What a composed config names, made concrete: the model section, its adapter, the dataset and
split, and the window loaders. Training and evaluation both read their inputs through here."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from benchmark.constants import SPLIT_TEST_SUBSET
from benchmark.errors import BenchmarkError, unknown_name


def model_config(cfg: DictConfig) -> dict[str, Any]:
    """The model section with the protocol's size filled in (protocols fix model size)."""
    model = OmegaConf.to_container(cfg.model, resolve=True)
    assert isinstance(model, dict)
    model["size"] = model.get("size") or cfg.protocol.size
    model.setdefault("options", {})
    return model


def adapter_name(model: Mapping[str, Any]) -> str:
    """The adapter a model config builds: its registered ``name`` or its ``_target_``."""
    return str(model.get("name") or model.get("_target_"))


def split_name(cfg: DictConfig) -> str:
    """``cfg.split.name``, checked against the splits that have a test subset."""
    name = cfg.split.name
    if name not in SPLIT_TEST_SUBSET:
        raise unknown_name("split", name, SPLIT_TEST_SUBSET)
    return name


@dataclass
class DataContext:
    dataset: Any
    split: Any


@dataclass(frozen=True, kw_only=True)
class DataSpec:
    """The dataset a command reads, resolved from its config once: where it lives, how to make it
    when it is a synth tier that is missing, and the image size the command's protocol builds at."""

    name: str
    folder: Path
    #: ``data`` as composed (``check_not_corpus`` reads ``corpus`` and ``name`` from it).
    section: dict[str, Any]
    #: An imported dataset: never generated, carries its own split.
    native: bool
    generator: dict[str, Any] | None
    expected: Any
    workers: int
    #: The protocol's image size and name (None: a command that builds no adapter from the protocol).
    image_size: int | None
    protocol: str | None

    @staticmethod
    def of(cfg: DictConfig) -> DataSpec:
        from benchmark.data.paths import resolve_data_root

        section = OmegaConf.to_container(cfg.data, resolve=True)
        assert isinstance(section, dict)
        protocol = cfg.get("protocol")
        return DataSpec(name=str(cfg.data.name), folder=resolve_data_root(cfg.paths.data) / str(cfg.data.name),
                        section=section, native=section.get("kind") == "native",
                        generator=section.get("generator"), expected=section.get("expected"),
                        workers=int(cfg.get("workers", 1)),
                        image_size=None if protocol is None else int(protocol.image_size),
                        protocol=None if protocol is None else str(protocol.name))


@dataclass(frozen=True, kw_only=True)
class LoaderSettings:
    """What a window loader reads besides the subset: the protocol's heatmap width and workers, the seed."""

    heatmap_sigma: float
    num_workers: int
    seed: int

    @staticmethod
    def of(cfg: DictConfig) -> LoaderSettings:
        return LoaderSettings(heatmap_sigma=float(cfg.protocol.heatmap_sigma),
                              num_workers=int(cfg.protocol.num_workers), seed=int(cfg.seed))


def prepare_data(spec: DataSpec) -> DataContext:
    from benchmark.data.format import open_dataset
    from benchmark.data.generate import ensure_dataset
    from benchmark.data.paths import check_not_corpus
    from benchmark.data.splits import check_split_matches, split_for_dataset

    check_not_corpus(spec.section)      # before generating anything
    generator = spec.generator
    if generator is not None and generator.get("image_size") is not None:   # before generating anything
        size = int(generator["image_size"])
        check_image_size(spec, (size, size), source="generates")
    if spec.native:
        folder = spec.folder
    else:
        folder = ensure_dataset(spec.name, spec.folder.parent, workers=spec.workers, expected=spec.expected,
                                generator=generator)
    dataset = open_dataset(folder)
    check_image_size(spec, tuple(dataset.image_size), source="has")
    split = split_for_dataset(dataset)
    check_split_matches(split, dataset)
    return DataContext(dataset=dataset, split=split)


def check_image_size(spec: DataSpec, size: tuple[int, int], *, source: str) -> None:
    """The adapters are built at ``protocol.image_size``; a dataset of another size would fail only at the
    first batch (after generation), with a shape error that does not say which setting to change."""
    from benchmark.conf import compose_option, option_names

    if spec.image_size is None:          # a command that loads its adapter from a checkpoint (avoid)
        return
    wanted = spec.image_size
    if tuple(size) == (wanted, wanted):
        return
    height, width = size
    fitting = [name for name in option_names("protocol")
               if (int(compose_option("protocol", name)["image_size"]),) * 2 == (height, width)]
    raise BenchmarkError(
        f"protocol {spec.protocol!r} trains at {wanted}x{wanted} px, but dataset {spec.name!r} {source} "
        f"{height}x{width} px images; protocols at that size: {', '.join(fitting) or 'none'} "
        f"(or use a dataset made at {wanted} px)")


def build_adapter_for(cfg: DictConfig) -> torch.nn.Module:
    from benchmark.registry import build_from_config

    return build_from_config(model_config(cfg), image_size=int(cfg.protocol.image_size))


def window_dataset(context: DataContext, subset: str, adapter: torch.nn.Module, loader: LoaderSettings) -> Any:
    """The subset's WindowDataset as ``adapter`` reads it (its views and modality)."""
    from benchmark.data.loader import WindowDataset

    return WindowDataset(context.dataset, context.split, subset, views=list(adapter.views),
                         modality=adapter.modality, heatmap_sigma=loader.heatmap_sigma)


def window_loader(context: DataContext, subset: str, adapter: torch.nn.Module, loader: LoaderSettings, *,
                  batch_size: int, shuffle: bool) -> torch.utils.data.DataLoader:
    data = window_dataset(context, subset, adapter, loader)
    generator = torch.Generator().manual_seed(loader.seed)
    workers = loader.num_workers
    return torch.utils.data.DataLoader(data, batch_size=batch_size, shuffle=shuffle, num_workers=workers,
                                       generator=generator, persistent_workers=workers > 0)
