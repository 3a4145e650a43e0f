"""One exception type for every user-facing error, so the CLI prints it as one line."""
from __future__ import annotations

import difflib
from collections.abc import Iterable

#: How many valid choices an error lists when they are data ids (thousands of sequences or
#: samples) rather than a registry: enough to show their pattern, short enough to read.
ID_LIST_LIMIT = 20


class BenchmarkError(Exception):
    """A problem with the user's input or files; the CLI prints ``error: <message>``."""


def exception_line(exc: BaseException, limit: int = 400) -> str:
    """An exception as one line, for an error that wraps it: its type and its whole message with the
    line breaks folded (a state dict mismatch names its keys after the first line), cut at ``limit``."""
    text = " ".join(str(exc).split()) or "no message"
    return f"{type(exc).__name__}: {text if len(text) <= limit else text[:limit - 3] + '...'}"


def unknown_name(kind: str, name: object, choices: Iterable[str], *, limit: int | None = None) -> BenchmarkError:
    """Build the error for a name that is not registered: "did you mean" plus the valid choices.

    With ``limit``, a list longer than that is cut to its first ``limit`` entries and says how
    many there are, with up to three close matches instead of one, since the rest is not shown.
    """
    valid = sorted(choices)
    cut = limit is not None and len(valid) > limit
    close = difflib.get_close_matches(str(name), valid, n=3 if cut else 1)
    shown = ", ".join(repr(c) for c in close)
    hint = f" Did you mean {'one of ' if len(close) > 1 else ''}{shown}?" if close else ""
    listed = (f" ({len(valid)}): {', '.join(valid[:limit])} and {len(valid) - limit} more" if cut
              else f": {', '.join(valid) or '(none)'}")
    return BenchmarkError(f"unknown {kind} {name!r}.{hint} Valid{listed}")
