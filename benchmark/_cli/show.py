"""`copilot-bench show`: sample pictures."""
from __future__ import annotations

from pathlib import Path

from benchmark.errors import BenchmarkError

#: What it does, and the settings it reads (``show --help``).
SUMMARY = 'sample pictures'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'show data=<tier> sample=<sample_id> [out=DIR]'
KEYS: tuple[str, ...] = ('data=<tier>', 'sample=<sample_id>', 'out=DIR', 'paths.data')


def main(cfg) -> None:
    from benchmark.data.show import show_sample

    if cfg.sample is None or str(cfg.sample) == "":
        raise BenchmarkError("show needs sample=<sample_id> (see windows.parquet of the dataset)")
    for path in show_sample(_open(cfg), str(cfg.sample), Path(cfg.out or "figures/show")):
        print(path)


def _open(cfg):
    from benchmark.data.format import open_dataset
    from benchmark.data.paths import resolve_data_root

    return open_dataset(resolve_data_root(cfg.paths.data) / cfg.data.name)
