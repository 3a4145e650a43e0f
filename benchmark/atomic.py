"""Crash-safe file writes and checked JSON reads, shared by datasets, runs and results.

A file written here either keeps its old content or has all of the new one: data goes to a
temporary name in the same folder (ending in ``.tmp``, which dataset checks treat as
half-written) and is renamed into place.
"""
from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from benchmark.errors import BenchmarkError


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Read once at import: ``os.umask`` can only be read by setting it, which races with threads.
_UMASK = _read_umask()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` all or nothing, with the permissions a plain ``open`` would give.

    ``mkstemp`` makes its file owner-only (0600); a shared dataset or result must stay readable.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _json_bytes(payload: Any, *, indent: int = 2, sort_keys: bool = True) -> bytes:
    return (json.dumps(payload, indent=indent, sort_keys=sort_keys, default=str) + "\n").encode()


def atomic_write_json(path: Path, payload: Any, *, indent: int = 2, sort_keys: bool = True) -> None:
    atomic_write_bytes(path, _json_bytes(payload, indent=indent, sort_keys=sort_keys))


def refuse_overwrite(path: Path, *, hint: str = "delete it or choose another run folder") -> None:
    """Fail if the finished file ``path`` exists; call it early too, before work that would end in it."""
    if path.exists():
        raise BenchmarkError(f"refusing to overwrite finished file {path}; {hint}")


def write_once_bytes(path: Path, data: bytes) -> None:
    """Write a final file that must never be replaced (a finished result), all or nothing."""
    refuse_overwrite(path)
    atomic_write_bytes(path, data)


def write_once_json(path: Path, payload: Mapping[str, Any]) -> None:
    """:func:`write_once_bytes` of ``payload`` as sorted, indented JSON."""
    write_once_bytes(path, _json_bytes(payload))


def read_json(path: Path, *, what: str = "file") -> Any:
    """Parse a JSON file; a missing or broken one is a BenchmarkError naming it (``what`` says which kind)."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise BenchmarkError(f"{what} missing: {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BenchmarkError(f"corrupt {what} {path}: {exc}") from None


def sha256_file(path: Path, *, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file's bytes, read in chunks."""
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()


#: A file inside every folder ``staged_folder`` makes, so it only ever deletes folders it made itself.
STAGING_MARK = ".copilot-bench-staging"


def _staging_name(root: Path, what: str) -> Path:
    return root.parent / f".{root.name}.{what}.tmp"


def _remove_own(folder: Path) -> None:
    """Delete a staging folder a killed earlier run left, refusing anything this function did not make
    (a symlink, a file, a folder without the mark)."""
    import shutil

    if not (folder.exists() or folder.is_symlink()):
        return
    if folder.is_symlink() or not folder.is_dir() or not (folder / STAGING_MARK).is_file():
        raise BenchmarkError(f"{folder} is in the way of staging and was not made by copilot-bench "
                             f"(no {STAGING_MARK} in it); move it away")
    shutil.rmtree(folder)


@contextmanager
def staged_folder(root: Path, *, what: str = "staging") -> Iterator[Path]:
    """Rewrite a whole folder all or nothing: yields a staging copy of ``root`` (hard links where the
    file system has them, symlinks copied as links, never followed; every write here replaces a file,
    never edits one in place), which replaces ``root`` when the block ends and is deleted when it fails.
    Leftovers of a killed earlier run (``.<root>.<what>.tmp`` and ``-old``, each marked with
    ``STAGING_MARK``) are removed first; nothing unmarked is ever deleted."""
    import shutil

    root = Path(root)
    staging, old = _staging_name(root, what), _staging_name(root, f"{what}-old")
    for leftover in (staging, old):
        _remove_own(leftover)
    if root.exists():
        try:
            shutil.copytree(root, staging, symlinks=True, copy_function=os.link)
        except OSError:                       # no hard links on this file system
            shutil.rmtree(staging, ignore_errors=True)
            shutil.copytree(root, staging, symlinks=True)
    else:
        staging.mkdir(parents=True)
    (staging / STAGING_MARK).touch()
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if root.exists():
        (root / STAGING_MARK).touch()         # so a kill before the next line leaves a removable -old
        os.rename(root, old)
    os.rename(staging, root)
    (root / STAGING_MARK).unlink()
    if old.exists():
        shutil.rmtree(old)


def _size(n: int) -> str:
    return f"{n / 1e9:.2f} GB" if n >= 1e9 else f"{n / 1e6:.1f} MB"


def reserved_memmap(path: Path, *, dtype: Any, shape: tuple[int, ...]) -> Any:
    """``numpy.lib.format.open_memmap(path, "w+")`` with its whole file allocated first. Writing through a
    memmap into a sparse file on a full disk kills the process with SIGBUS and prints nothing; allocating
    up front turns that into one line naming the folder and the bytes needed (the file is removed)."""
    import errno
    import shutil

    import numpy as np

    path = Path(path)
    mm = np.lib.format.open_memmap(path, mode="w+", dtype=dtype, shape=shape)
    size = path.stat().st_size
    try:
        fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW)   # the file open_memmap just made, never a link
        try:
            os.posix_fallocate(fd, 0, size)
        finally:
            os.close(fd)
    except OSError as exc:
        del mm
        path.unlink(missing_ok=True)
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
            raise
        free = shutil.disk_usage(path.parent).free
        raise BenchmarkError(f"out of space in {path.parent}: {path.name} needs {_size(size)}, {_size(free)} free; "
                             "free some space or point the command elsewhere") from None
    return mm


def save_array(path: Path, array: Any, **kwargs: Any) -> None:
    """``numpy.save``, with a short write (numpy raises OSError "N requested and M written" without an
    errno when the disk fills or ``ulimit -f`` is reached) as one line naming the file."""
    import numpy as np

    try:
        np.save(path, array, **kwargs)
    except OSError as exc:
        if exc.errno is not None and exc.filename is not None:
            raise
        raise BenchmarkError(f"could not write {path}: {exc} (a full disk or a file-size limit, ulimit -f)") from None
