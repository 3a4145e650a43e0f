"""`copilot-bench predict`: run a checkpoint on real videos."""
from __future__ import annotations

#: What it does, and the settings it reads (``predict --help``).
SUMMARY = 'run a checkpoint on real videos'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = ''
KEYS: tuple[str, ...] = ('checkpoint=RUN', 'video=FILE_OR_DIR', 'out=DIR', 'stride_frames')


def main(cfg) -> None:
    from benchmark.video.predict import predict_command

    predict_command(cfg)
