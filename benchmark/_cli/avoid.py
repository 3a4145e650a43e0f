"""`copilot-bench avoid`: closed-loop collision avoidance in the simulator."""
from __future__ import annotations

#: What it does, and the settings it reads (``avoid --help``).
SUMMARY = 'closed-loop collision avoidance in the simulator'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = ''
KEYS: tuple[str, ...] = ('checkpoint=RUN', 'model=<adapter>', 'split=...', 'data=<tier>', 'avoid.*', 'bootstrap.*',
                         'out=DIR')


def main(cfg) -> None:
    from benchmark.avoid.command import avoid_command

    avoid_command(cfg)
