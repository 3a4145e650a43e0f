"""`copilot-bench export-official`: write the authors' layout."""
from __future__ import annotations

from pathlib import Path

from benchmark.errors import BenchmarkError

#: What it does, and the settings it reads (``export-official --help``).
SUMMARY = "write the authors' layout"
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'export-official data=<tier> out=DIR'
KEYS: tuple[str, ...] = ('data=<tier>', 'out=DIR', 'paths.data')


def main(cfg) -> None:
    from benchmark.data.official import export_official

    if not cfg.out:
        raise BenchmarkError("export-official needs out=DIR")
    print(export_official(_open(cfg), Path(cfg.out)))


def _open(cfg):
    from benchmark.data.format import open_dataset
    from benchmark.data.paths import resolve_data_root

    return open_dataset(resolve_data_root(cfg.paths.data) / cfg.data.name)
