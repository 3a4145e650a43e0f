"""`copilot-bench figures`: paper-style heatmap / attention figures for a run."""
from __future__ import annotations

#: What it does, and the settings it reads (``figures --help``).
SUMMARY = 'paper-style heatmap / attention figures for a run'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = ''
KEYS: tuple[str, ...] = ('checkpoint=RUN (or an evaluate folder)', 'other=RUN', 'out=DIR', 'samples', 'split=...')


def main(cfg) -> None:
    from benchmark.eval.figures import figures_command

    figures_command(cfg)
