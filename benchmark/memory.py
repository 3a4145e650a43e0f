"""Keep freed tensor memory in the process (glibc), so large batches stop page-faulting.

glibc hands every block above its mmap threshold (at most 32 MB, adjusted at run time) to the
kernel on allocation and back on free. An evaluation batch (32 six-view windows at 64 px: q/k/v
of 70 MB, tokens of 24 MB) therefore maps fresh, zeroed pages for its activations on every
forward — about 50,000 page faults per batch, a quarter of the forward's CPU time on this
machine (docs/protocol.md, "Evaluation speed"). Serving those blocks from the heap and keeping
freed memory there removes the faults; no number changes, only where memory comes from. The
process keeps its peak footprint instead of returning it between batches.
"""
from __future__ import annotations

import ctypes
import ctypes.util

#: mallopt parameters (malloc.h) and the size below which blocks come from the heap and freed heap stays.
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
RETAIN_BYTES = 1 << 30


def retain_freed_memory() -> bool:
    """Serve blocks up to ``RETAIN_BYTES`` from the heap and do not trim it back; True where glibc took
    both settings (False elsewhere, e.g. macOS or musl, where nothing changes)."""
    name = ctypes.util.find_library("c")
    try:
        mallopt = ctypes.CDLL(name).mallopt if name else None
    except (OSError, AttributeError):
        mallopt = None
    if mallopt is None:
        return False
    return bool(mallopt(M_MMAP_THRESHOLD, RETAIN_BYTES)) and bool(mallopt(M_TRIM_THRESHOLD, RETAIN_BYTES))
