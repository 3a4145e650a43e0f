"""`copilot-bench verify`: re-hash a dataset's files."""
from __future__ import annotations

#: What it does, and the settings it reads (``verify --help``).
SUMMARY = "re-hash a dataset's files"
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'verify data=<tier>'
KEYS: tuple[str, ...] = ('data=<tier>', 'paths.data')


def main(cfg) -> None:
    from benchmark.data.format import open_dataset
    from benchmark.data.paths import resolve_data_root

    ds = open_dataset(resolve_data_root(cfg.paths.data) / cfg.data.name, verify=True)
    print(f"ok: {ds.path}: every file matches dataset.json and the last check "
          f"(labels sha256 {ds.labels_sha256[:12]}, frames sha256 {ds.frames_sha256[:12]})")
