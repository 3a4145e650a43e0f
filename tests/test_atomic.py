"""Atomic writes: all-or-nothing, and readable like a plain open() would make them."""
import os
import stat

import pytest

from benchmark.atomic import (
    atomic_write_bytes,
    atomic_write_json,
    read_json,
    refuse_overwrite,
    write_once_bytes,
    write_once_json,
)
from benchmark.errors import BenchmarkError


def test_written_file_has_umask_permissions_not_mkstemps_0600(tmp_path):
    mask = os.umask(0)
    os.umask(mask)
    path = tmp_path / "dataset.json"
    atomic_write_json(path, {"a": 1})
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
    assert read_json(path) == {"a": 1} and not list(tmp_path.glob("*.tmp"))


def test_failed_write_keeps_the_old_content_and_no_temp_file(tmp_path):
    path = tmp_path / "f.bin"
    atomic_write_bytes(path, b"old")
    with pytest.raises(TypeError):
        atomic_write_bytes(path, "not bytes")          # type: ignore[arg-type]
    assert path.read_bytes() == b"old" and not list(tmp_path.glob(".*.tmp"))


def test_write_once_refuses_to_replace(tmp_path):
    path = tmp_path / "result.json"
    write_once_json(path, {"x": 1})
    with pytest.raises(BenchmarkError, match=f"refusing to overwrite finished file {path}"):
        write_once_json(path, {"x": 2})
    assert read_json(path) == {"x": 1}


def test_write_once_bytes_refuses_to_replace_and_refuse_overwrite_takes_a_hint(tmp_path):
    path = tmp_path / "avoidance.json"
    refuse_overwrite(path)  # nothing there yet
    write_once_bytes(path, b"first")
    with pytest.raises(BenchmarkError, match=f"refusing to overwrite finished file {path}; "
                                             "delete it or choose another"):
        write_once_bytes(path, b"second")
    with pytest.raises(BenchmarkError, match=f"refusing to overwrite finished file {path}; delete it or pass out=DIR"):
        refuse_overwrite(path, hint="delete it or pass out=DIR")
    assert path.read_bytes() == b"first"
