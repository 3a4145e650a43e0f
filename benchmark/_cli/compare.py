"""`copilot-bench compare`: paired bootstrap of two runs."""
from __future__ import annotations

#: What it does, and the settings it reads (``compare --help``).
SUMMARY = 'paired bootstrap of two runs'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'compare PREDICTIONS_A other=PREDICTIONS_B split=...'
KEYS: tuple[str, ...] = ('PREDICTIONS_A', 'other=PREDICTIONS_B', 'split=...', 'subset=...', 'data=...', 'bootstrap.*')
#: Its first positional argument becomes this override.
POSITIONAL = 'predictions'
#: Reads the dataset a predictions file was made on from the record beside it.
FOLLOWS_PREDICTIONS = True


def main(cfg) -> None:
    from benchmark.eval.rescore import compare_command

    print(compare_command(cfg))
