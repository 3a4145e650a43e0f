"""`copilot-bench pretrain`: pretrain the backbone an adapter starts from, on a dataset's train subset."""
from __future__ import annotations

#: What it does, and the settings it reads (``pretrain --help``).
SUMMARY = "pretrain an adapter's backbone"
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = "pretrain model=<adapter> data=<tier> [pretrain.steps=3000] [out=FILE]"
KEYS: tuple[str, ...] = ("model=<adapter with a pretext> (its shipped backbone's attention)",
                         "data=<a generated tier or imported dataset>", "pretrain.steps", "pretrain.batch",
                         "pretrain.lr", "pretrain.seed", "pretrain.shuffle", "pretrain.corpus=<dataset>",
                         "out=FILE (null: the tier's own backbone beside the shipped one)", "protocol.size",
                         "protocol.image_size", "paths.data")


def main(cfg) -> None:
    from pathlib import Path

    from omegaconf import OmegaConf

    from benchmark.data.paths import resolve_data_root
    from benchmark.data.splits import check_split_matches, split_for_dataset
    from benchmark.errors import BenchmarkError
    from benchmark.eval.transfer import open_existing
    from benchmark.registry import factory_for, list_adapters
    from benchmark.train.pretext import PretextConfig, pretrain_backbone
    from benchmark.train.pretrained import tier_file

    factory, label = factory_for(OmegaConf.to_container(cfg.model, resolve=True))
    if not callable(getattr(factory, "pretext", None)):
        with_one = [n for n in list_adapters() if callable(getattr(factory_for({"name": n})[0], "pretext", None))]
        raise BenchmarkError(f"adapter {label!r} has no backbone to pretrain (no pretext(), docs/adapters.md); "
                             f"adapters with one: {', '.join(with_one)}")
    pretext = factory.pretext()
    root = resolve_data_root(cfg.paths.data)
    dataset = open_existing(root / cfg.data.name)       # never generated here
    split = split_for_dataset(dataset)
    check_split_matches(split, dataset)
    corpus = None if cfg.pretrain.corpus is None else open_existing(root / str(cfg.pretrain.corpus))
    recipe = PretextConfig(steps=int(cfg.pretrain.steps), batch=int(cfg.pretrain.batch), lr=float(cfg.pretrain.lr),
                           seed=int(cfg.pretrain.seed), shuffle=float(cfg.pretrain.shuffle),
                           size=str(cfg.protocol.size), image_size=int(cfg.protocol.image_size),
                           attention=pretext.attention)
    shipped = getattr(factory, "SHIPPED_INIT", None)
    if not cfg.out and shipped is None:
        raise BenchmarkError(f"adapter {label!r} ships no backbone file for a tier's own to sit beside; "
                             "pass out=FILE")
    out = Path(cfg.out) if cfg.out else tier_file(Path(shipped), dataset.name)
    record = pretrain_backbone(pretext, recipe, dataset=dataset, split=split, corpus=corpus, out=out)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB), final depth MSE {record['final_mse']}, "
          f"{record['wall_s']} s", flush=True)
