"""``retain_freed_memory``: takes effect under glibc, changes nothing (and says so) without mallopt."""
from __future__ import annotations

import platform

import pytest

from benchmark import memory


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc only")
def test_glibc_takes_the_settings():
    assert memory.retain_freed_memory() is True


def test_without_a_c_library_nothing_changes(monkeypatch):
    monkeypatch.setattr(memory.ctypes.util, "find_library", lambda name: None)
    assert memory.retain_freed_memory() is False


def test_a_c_library_without_mallopt_changes_nothing(monkeypatch):
    class _NoMallopt:
        def __init__(self, name: str) -> None:
            pass

    monkeypatch.setattr(memory.ctypes, "CDLL", _NoMallopt)
    assert memory.retain_freed_memory() is False
