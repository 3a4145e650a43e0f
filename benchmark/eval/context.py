"""What a composed config names, made concrete: the model section, its adapter, the dataset and
split, and the window loaders. Training and evaluation both read their inputs through here."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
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


def prepare_data(cfg: DictConfig) -> DataContext:
    from benchmark.data.format import open_dataset
    from benchmark.data.generate import ensure_dataset
    from benchmark.data.paths import check_not_corpus, resolve_data_root
    from benchmark.data.splits import check_split_matches, split_for_dataset

    check_not_corpus(cfg.data)      # before generating anything
    root = resolve_data_root(cfg.paths.data)
    generator = cfg.data.get("generator")
    if generator is not None and generator.get("image_size") is not None:   # before generating anything
        size = int(generator.image_size)
        check_image_size(cfg, (size, size), source="generates")
    if cfg.data.get("kind") == "native":       # imported: never generated, carries its own split
        folder = root / str(cfg.data.name)
    else:
        folder = ensure_dataset(cfg.data.name, root, workers=int(cfg.workers), expected=cfg.data.get("expected"),
                                generator=OmegaConf.to_container(cfg.data.generator, resolve=True)
                                if cfg.data.get("generator") is not None else None)
    dataset = open_dataset(folder)
    check_image_size(cfg, tuple(dataset.image_size), source="has")
    split = split_for_dataset(dataset)
    check_split_matches(split, dataset)
    return DataContext(dataset=dataset, split=split)


def check_image_size(cfg: DictConfig, size: tuple[int, int], *, source: str) -> None:
    """The adapters are built at ``protocol.image_size``; a dataset of another size would fail only at the
    first batch (after generation), with a shape error that does not say which setting to change."""
    from benchmark.conf import compose_option, option_names

    protocol = cfg.get("protocol")
    if protocol is None:          # a command that loads its adapter from a checkpoint (avoid)
        return
    wanted = int(protocol.image_size)
    if tuple(size) == (wanted, wanted):
        return
    height, width = size
    fitting = [name for name in option_names("protocol")
               if (int(compose_option("protocol", name)["image_size"]),) * 2 == (height, width)]
    raise BenchmarkError(
        f"protocol {protocol.name!r} trains at {wanted}x{wanted} px, but dataset {cfg.data.name!r} {source} "
        f"{height}x{width} px images; protocols at that size: {', '.join(fitting) or 'none'} "
        f"(or use a dataset made at {wanted} px)")


def build_adapter_for(cfg: DictConfig) -> torch.nn.Module:
    from benchmark.registry import build_from_config

    return build_from_config(model_config(cfg), image_size=int(cfg.protocol.image_size))


def window_dataset(context: DataContext, subset: str, adapter: torch.nn.Module, cfg: DictConfig) -> Any:
    """The subset's WindowDataset as ``adapter`` reads it (its views and modality)."""
    from benchmark.data.loader import WindowDataset

    return WindowDataset(context.dataset, context.split, subset, views=list(adapter.views),
                         modality=adapter.modality, heatmap_sigma=float(cfg.protocol.heatmap_sigma))


def window_loader(context: DataContext, subset: str, adapter: torch.nn.Module, cfg: DictConfig, *,
                  batch_size: int, shuffle: bool) -> torch.utils.data.DataLoader:
    data = window_dataset(context, subset, adapter, cfg)
    generator = torch.Generator().manual_seed(int(cfg.seed))
    workers = int(cfg.protocol.num_workers)
    return torch.utils.data.DataLoader(data, batch_size=batch_size, shuffle=shuffle, num_workers=workers,
                                       generator=generator, persistent_workers=workers > 0)
