"""`copilot-bench ls`: list adapters | datasets | splits | protocols | experiments."""
from __future__ import annotations

#: What it does, and the settings it reads (``ls --help``).
SUMMARY = 'list adapters | datasets | splits | protocols | experiments'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = ''
KEYS: tuple[str, ...] = ('adapters|datasets|splits|protocols|experiments', 'paths.data')
#: Its first positional argument becomes this override.
POSITIONAL = 'what'


def main(cfg) -> None:
    from benchmark.listing import listing

    print(listing(str(cfg.what), cfg))
