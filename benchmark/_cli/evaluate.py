"""`copilot-bench evaluate`: score a trained model on any dataset."""
from __future__ import annotations

#: What it does, and the settings it reads (``evaluate --help``).
SUMMARY = 'score a trained model on any dataset'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'evaluate MODEL data=NAME [subset=test_unseen_scenes|all|...]'
KEYS: tuple[str, ...] = ('MODEL (a run folder or <row>.model.pt)', 'data=<dataset>', 'subset=<subset>|all', 'out=DIR',
                         'bootstrap.*', 'joint_decision=val|fixed', 'protocol.eval_batch_size', 'paths.data',
                         'paths.runs')
#: Its first positional argument becomes this override.
POSITIONAL = 'checkpoint'


def main(cfg) -> None:
    from benchmark.eval.transfer import evaluate_command

    evaluate_command(cfg)
