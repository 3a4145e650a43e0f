"""One exception type for every user-facing error, so the CLI prints it as one line."""
from __future__ import annotations

import difflib
from collections.abc import Iterable


class BenchmarkError(Exception):
    """A problem with the user's input or files; the CLI prints ``error: <message>``."""


def unknown_name(kind: str, name: object, choices: Iterable[str]) -> BenchmarkError:
    """Build the error for a name that is not registered: "did you mean" plus the full list."""
    valid = sorted(choices)
    close = difflib.get_close_matches(str(name), valid, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    return BenchmarkError(f"unknown {kind} {name!r}.{hint} Valid: {', '.join(valid) or '(none)'}")
