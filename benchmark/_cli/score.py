"""`copilot-bench score`: re-score saved predictions."""
from __future__ import annotations

#: What it does, and the settings it reads (``score --help``).
SUMMARY = 're-score saved predictions'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'score PREDICTIONS split=... [data=...]'
KEYS: tuple[str, ...] = ('PREDICTIONS', 'split=...', 'subset=...',
                         "data=... (read from the predictions' record when absent)", 'out=FILE', 'bootstrap.*',
                         'paths.data')
#: Its first positional argument becomes this override.
POSITIONAL = 'predictions'
#: Reads the dataset a predictions file was made on from the record beside it.
FOLLOWS_PREDICTIONS = True


def main(cfg) -> None:
    from benchmark.eval.rescore import score_command

    print(score_command(cfg))
