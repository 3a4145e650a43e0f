"""`copilot-bench curves`: learning curves of a training."""
from __future__ import annotations

#: What it does, and the settings it reads (``curves --help``).
SUMMARY = 'learning curves of a training'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'curves RUN [other=RUN] [out=FILE]'
KEYS: tuple[str, ...] = ('RUN', 'other=RUN', 'out=FILE')
#: Its first positional argument becomes this override.
POSITIONAL = 'checkpoint'


def main(cfg) -> None:
    from benchmark.train.curves import curves_command

    curves_command(cfg)
