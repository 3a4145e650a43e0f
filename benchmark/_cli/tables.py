"""`copilot-bench tables`: rebuild leaderboards from result files."""
from __future__ import annotations

from pathlib import Path

from benchmark.errors import BenchmarkError

#: What it does, and the settings it reads (``tables --help``).
SUMMARY = 'rebuild leaderboards from result files'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = ''
KEYS: tuple[str, ...] = ('out=DIR (default: paths.leaderboards)', 'paths.runs', 'paths.leaderboards')


def main(cfg) -> None:
    from benchmark.atomic import staged_folder
    from benchmark.avoid.report import publish_avoidance
    from benchmark.results.publish import collect_results, publish_results
    from benchmark.results.tables import build_tables

    runs = Path(cfg.paths.runs)
    board = Path(cfg.out) if cfg.out else Path(cfg.paths.leaderboards)
    if runs.resolve() in (board.resolve(), *board.resolve().parents):      # the board inside paths.runs
        raise BenchmarkError(f"tables would write the board {board} where it collects runs from ({runs}), and later "
                             "tables would collect the board's copies as runs; pass an out=DIR outside paths.runs")
    new = collect_results([runs]) if runs.exists() else []    # a fresh clone has no runs/
    with staged_folder(board, what="tables") as staging:       # a failure leaves the board as it was
        publish_results(new, staging)
        avoidance = publish_avoidance(runs, staging)       # first: each board's README shows its table
        written = [*build_tables(collect_results([staging]), staging), *avoidance]
    for path in written:
        print(board / path.relative_to(staging))
