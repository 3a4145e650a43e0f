"""The commands of ``copilot-bench``, one module each: its usage line (``SUMMARY``), the settings it
reads (``KEYS``, its ``--help``), optionally ``POSITIONAL`` (the override its first argument becomes)
and ``FOLLOWS_PREDICTIONS``, and ``main(cfg)``, which turns the composed config into library calls.
``benchmark.cli`` parses the command line and dispatches here; a module is imported only when its
command runs or its help is shown."""
from __future__ import annotations

import importlib
from types import ModuleType

#: Command name -> module under ``benchmark._cli``, in the order ``copilot-bench --help`` lists them.
COMMANDS: dict[str, str] = {
    'run': 'run',
    'generate': 'generate',
    'verify': 'verify',
    'make-split': 'make_split',
    'pretrain': 'pretrain',
    'show': 'show',
    'export-official': 'export_official',
    'import-official': 'import_official',
    'ls': 'ls',
    'validate': 'validate',
    'evaluate': 'evaluate',
    'submit': 'submit',
    'score': 'score',
    'compare': 'compare',
    'tables': 'tables',
    'profile': 'profile',
    'avoid': 'avoid',
    'predict': 'predict',
    'figures': 'figures',
    'curves': 'curves',
}


def command_module(name: str) -> ModuleType:
    return importlib.import_module(f"benchmark._cli.{COMMANDS[name]}")
