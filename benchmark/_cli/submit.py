"""`copilot-bench submit`: score a bundle of predictions."""
from __future__ import annotations

#: What it does, and the settings it reads (``submit --help``).
SUMMARY = 'score a bundle of predictions'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'submit BUNDLE (submission.json + <split>.parquet; no code)'
KEYS: tuple[str, ...] = ('BUNDLE (submission.json + <split>.parquet)', 'bootstrap.*', 'paths.data', 'paths.runs')
#: Its first positional argument becomes this override.
POSITIONAL = 'bundle'


def main(cfg) -> None:
    from benchmark.eval.submission import submit_command

    submit_command(cfg)
