"""`copilot-bench make-split`: write a dataset's split file."""
from __future__ import annotations

#: What it does, and the settings it reads (``make-split --help``).
SUMMARY = "write a dataset's split file"
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'make-split data=<tier> [split_version=1|2]'
KEYS: tuple[str, ...] = ('data=<tier or imported dataset>', "split_version=1|2 (null: the tier's)", 'paths.data')


def main(cfg) -> None:
    from benchmark.data.splits import read_split, write_split

    version = None if cfg.split_version is None else int(cfg.split_version)
    path = write_split(_open(cfg), version=version)
    print(f"wrote {path}: " + ", ".join(f"{k}={len(v)}" for k, v in read_split(path).subsets.items()))


def _open(cfg):
    from benchmark.data.format import open_dataset
    from benchmark.data.paths import resolve_data_root

    return open_dataset(resolve_data_root(cfg.paths.data) / cfg.data.name)
