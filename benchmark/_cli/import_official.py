"""`copilot-bench import-official`: read the authors' layout."""
from __future__ import annotations

from pathlib import Path

from benchmark.errors import BenchmarkError

#: What it does, and the settings it reads (``import-official --help``).
SUMMARY = "read the authors' layout"
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'import-official DIR name=NAME'
KEYS: tuple[str, ...] = ('DIR', 'name=NAME', 'protocol.image_size', 'paths.data')
#: Its first positional argument becomes this override.
POSITIONAL = 'source'


def main(cfg) -> None:
    from benchmark.data.official import import_official
    from benchmark.data.paths import resolve_data_root
    from benchmark.locking import dataset_lock_file, folder_lock
    from benchmark.names import check_name

    if not cfg.source or not cfg.name:
        raise BenchmarkError("import-official needs a source folder and name=NAME: import-official DIR name=NAME")
    out_dir = resolve_data_root(cfg.paths.data) / check_name("name", cfg.name)
    with folder_lock(out_dir, what="dataset folder", lock_file=dataset_lock_file(out_dir)):
        print(import_official(Path(cfg.source), out_dir, name=str(cfg.name),
                              image_size=int(cfg.protocol.image_size)).path)
