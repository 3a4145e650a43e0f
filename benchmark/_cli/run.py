"""`copilot-bench run`: train (or reuse) and evaluate."""
from __future__ import annotations

from pathlib import Path

from benchmark.errors import BenchmarkError

#: What it does, and the settings it reads (``run --help``).
SUMMARY = 'train (or reuse) and evaluate'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'run model=<adapter> split=unseen_motions|unseen_scenes'
KEYS: tuple[str, ...] = ('model=<adapter>', 'split=unseen_motions|unseen_scenes', 'data=<tier>',
                         'protocol=cpu|paper|smoke|...', 'seed', 'resume', 'experiment=paper_table1|paper_table2',
                         'workers', 'trainer.*', 'bootstrap.*', 'joint_decision=val|fixed', 'paths.data',
                         'paths.runs')


def main(cfg) -> None:
    from benchmark.train.experiments import run_command
    from benchmark.train.runner import is_rank_zero

    folders = list(run_command(cfg))
    if not folders:  # only an experiment can yield no run
        e = cfg.experiment
        raise BenchmarkError(f"experiment {e.name!r} ran nothing: it lists {len(e.runs)} run(s) and splits "
                             f"{list(e.splits)}; it needs at least one of each")
    if is_rank_zero():
        from benchmark.results.schema import RESULT_FILE, load_result
        from benchmark.results.summary import summary_lines

        for folder in folders:
            record = load_result(Path(folder) / RESULT_FILE)
            print(f"{record.run_id} ({record.counts['windows']} windows, 95 % intervals):")
            print("\n".join(f"  {line}" for line in summary_lines(record.metrics)))
        print(folders[-1])
