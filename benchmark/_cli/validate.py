"""`copilot-bench validate`: check a config, or a predictions file (predictions=FILE), without running."""
from __future__ import annotations

#: What it does, and the settings it reads (``validate --help``).
SUMMARY = 'check a config, or a predictions file (predictions=FILE), without running'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = ''
KEYS: tuple[str, ...] = ('predictions=FILE', 'model=...', 'data=...', 'split=...', 'protocol=...', 'subset=...')
#: Reads the dataset a predictions file was made on from the record beside it.
FOLLOWS_PREDICTIONS = True


def main(cfg) -> None:
    from benchmark.validation import validate_command

    print(validate_command(cfg))
