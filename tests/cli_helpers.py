"""Shared test helper for CLI error paths (``from tests.cli_helpers import cli_fails`` in every test folder)."""
from __future__ import annotations

import pytest

from benchmark.cli import main


def cli_fails(capsys, args, *fragments) -> str:
    """Run ``copilot-bench args``: it must exit 2 with one error line holding every fragment."""
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("copilot-bench: error: ") and err.count("\n") == 1, err
    for fragment in fragments:
        assert fragment in err, err
    return err
