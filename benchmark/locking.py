"""One writer per folder: an ``flock`` on a lock file for as long as a command writes there
(``<run folder>/.lock``; a dataset's beside it, ``<data>/.<name>.lock``).

The kernel drops the lock when its process ends, however it ends (SIGKILL too), so a killed
run never leaves a stale lock. The file itself stays (deleting it would race with a process
that has just opened it) and holds its last holder's pid, host and command, which the error
of the process refused names. Locks nest within one process: a command that locks a dataset
folder can call a function that locks it again.
"""
from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path

from benchmark.errors import BenchmarkError

LOCK_FILE = ".lock"
#: Locks this process holds: lock file -> nesting depth.
_HELD: dict[Path, int] = {}


def _command() -> str:
    """The command line of this process as the user typed it (the CLI hides the command from Hydra)."""
    command = os.environ.get("COPILOT_BENCH_COMMAND")
    words = ["copilot-bench", command, *sys.argv[1:]] if command else sys.argv
    text = " ".join(words)
    return text if len(text) <= 200 else text[:197] + "..."


def _holder(fd: int) -> str:
    """Who holds the lock, from what they wrote into the file (their pid, host, command, start)."""
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode() or "null")
        return (f"pid {info['pid']} on {info['host']} ({info['command']}, since {info['since']})"
                if isinstance(info, dict) else "another process")
    except (ValueError, KeyError, OSError):
        return "another process"


def dataset_lock_file(folder: Path, suffix: str = "") -> Path:
    """A dataset folder's lock file, beside it (``<data>/.<name>.lock``), so that locking never
    creates the folder itself: a refused or failed import leaves nothing behind."""
    return folder.parent / f".{folder.name}{suffix}.lock"


@contextmanager
def folder_lock(folder: Path, *, what: str, shared: bool = False, lock_file: Path | None = None) -> Iterator[None]:
    """Hold ``lock_file`` (default ``<folder>/.lock``) exclusively (``shared``: alongside other
    shared holders) or fail at once with one line naming the holder; ``what`` says what ``folder`` is."""
    folder = Path(folder)
    lock_file = folder / LOCK_FILE if lock_file is None else lock_file
    try:
        lock_file.parent.mkdir(parents=True, exist_ok=True)
        path = lock_file.parent.resolve() / lock_file.name   # the lock file itself is never followed
        if path in _HELD:
            _HELD[path] += 1
            try:
                yield
            finally:
                _HELD[path] -= 1
            return
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)
    except OSError as exc:
        link = lock_file.parent / lock_file.name
        if link.is_symlink():   # O_NOFOLLOW: writing through it would truncate whatever it points at
            raise BenchmarkError(f"cannot lock {what} {folder}: lock file {link} is a symbolic link (to "
                                 f"{os.readlink(link)}); remove it") from None
        dangling = next((p for p in (lock_file.parent, *lock_file.parent.parents)
                         if p.is_symlink() and not p.exists()), None)
        if dangling is not None:   # mkdir's "File exists" would name the link, not what is missing
            raise BenchmarkError(f"cannot lock {what} {folder}: {dangling} is a symbolic link to "
                                 f"{os.readlink(dangling)}, which does not exist; create it or remove the link"
                                 ) from None
        raise BenchmarkError(f"cannot lock {what} {folder}: {exc.strerror}: {exc.filename or lock_file}") from None
    try:
        try:
            fcntl.flock(fd, (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BenchmarkError(f"{what} {folder} is in use by {_holder(fd)}; wait for it to finish or use "
                                 "another folder") from None
        info = {"pid": os.getpid(), "host": socket.gethostname(), "command": _command(),
                "since": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        _HELD[path] = 1
        try:
            yield
        finally:
            del _HELD[path]
    finally:
        os.close(fd)  # closing the last descriptor releases the flock
