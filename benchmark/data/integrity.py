"""Content checks of a finished dataset: labels on every open, every other file whenever it may have changed.

``dataset.json`` records the labels and frames hashes. Recomputing the labels hash is cheap
(one canonical JSON of the windows table), so every open does it. Hashing the frames reads
every byte (4.8 GB on synth_full), so ``verified.json`` beside the data records, per file, the
size, mtime and ctime at the last full check and the digest of its content then: an open
re-hashes only the files whose stamp changed (an edit, a copy, a restore from backup), and a
folder without that record (made before it existed, or whose record was deleted) is checked in
full once. ``copilot-bench verify`` re-hashes everything regardless of stamps.

The record is a cache, never a reference: the frames hash it was made under must equal
dataset.json's, and it is rewritten only after a check that matched. Files dataset.json holds
no hash for (camera poses, sequences, scene plans) are trusted when first recorded (at
generation, or on the first check of an older folder) and refused when they change afterwards.
"""
from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmark.atomic import atomic_write_json
from benchmark.errors import BenchmarkError

VERIFIED_FILE = "verified.json"
RECORD_VERSION = 1
#: Arrays hashed as the frames hash streams them (C-order data bytes), in this order.
FRAME_ARRAYS = ("rgb", "depth", "map_pixels")
#: Arrays outside the frames hash (camera poses for the official export), digested the same way.
POSE_ARRAYS = ("cam_pos", "cam_xmat")
#: Files digested byte for byte.
PLAIN_FILES = ("sequences.parquet", "sequences.npz", "scenes.json")
#: Everything check_contents covers besides windows.parquet (whose labels and offsets are hashed on every open).
CHECKED = (*FRAME_ARRAYS, *POSE_ARRAYS, *PLAIN_FILES)
#: Bytes to hash beyond which an open says why it is slow.
ANNOUNCE_BYTES = 256 << 20
_HASH_CHUNK = 1 << 24

#: Columns of the labels hash: physics-only, so a split stays valid on a machine whose renderer
#: differs in the last bit; map pixels and their offsets depend on rendered depth and are hashed
#: with the frames.
LABEL_COLUMNS = ["sample_id", "scene_id", "sequence_id", "window_index", "start_step", "col", "joint",
                 "collision_step"]


#: Label columns that hold integers, and the values each may take (None: any integer >= 0).
_INTEGER_LABELS: dict[str, tuple[int, ...] | None] = {"window_index": None, "start_step": None, "col": (0, 1)}


def check_label_values(windows: pd.DataFrame) -> None:
    """Labels are integers of their allowed values, checked on every open: the hash reads labels as
    integers, so a fractional ``col`` (0.9) would hash as its truncation (0) and pass unnoticed while
    the loader trained on the float. Raises ValueError naming the column, a bad row and the rule."""
    def bad(column: str, rule: str, where: np.ndarray) -> ValueError:
        row = int(np.flatnonzero(where)[0])
        value = windows[column].iloc[row]
        return ValueError(f"column {column!r} must hold {rule}; row {row} (sample {windows['sample_id'].iloc[row]}) "
                          f"holds {value!r}")

    for column, allowed in _INTEGER_LABELS.items():
        values = windows[column]
        if not pd.api.types.is_integer_dtype(values.dtype) or pd.api.types.is_bool_dtype(values.dtype):
            raise ValueError(f"column {column!r} must be of an integer type, not {values.dtype}")
        array = values.to_numpy()
        outside = ~np.isin(array, allowed) if allowed is not None else array < 0
        if outside.any():
            raise bad(column, f"{' or '.join(map(str, allowed))}" if allowed else "integers >= 0", outside)
    step = windows["collision_step"]
    if not pd.api.types.is_integer_dtype(step.dtype) and not step.isna().all():
        raise ValueError(f"column 'collision_step' must be of an (optionally null) integer type, not {step.dtype}")
    rows = [np.asarray(j) for j in windows["joint"]]
    kinds = {r.dtype.kind for r in rows}
    joint = np.stack(rows) if rows and len({r.shape for r in rows}) == 1 else None
    if rows and (not kinds <= {"i", "u"} or joint is None or not np.isin(joint, (0, 1)).all()):
        row = next(i for i, r in enumerate(rows) if r.dtype.kind not in "iu" or r.shape != rows[0].shape
                   or not np.isin(r, (0, 1)).all())
        raise ValueError(f"column 'joint' must hold lists of 0 or 1 integers; row {row} (sample "
                         f"{windows['sample_id'].iloc[row]}) holds {rows[row].tolist()!r}")


def labels_sha256(windows: pd.DataFrame) -> str:
    """Hash of the window labels: a canonical JSON of LABEL_COLUMNS of the windows table, row by row.

    Built column-wise (every open computes it): ``[sample_id, scene_id, sequence_id, window_index,
    start_step, col, [joint...], collision_step or null]`` per row, the format split files are keyed by.
    """
    ids = [windows[c].astype(str).tolist() for c in LABEL_COLUMNS[:3]]
    ints = [windows[c].to_numpy(dtype=np.int64).tolist() for c in LABEL_COLUMNS[3:6]]
    joint = [[int(x) for x in j] for j in windows["joint"]]
    step = [None if pd.isna(v) else int(v) for v in windows["collision_step"]]
    records = [list(r) for r in zip(*ids, *ints, joint, step)]
    return hashlib.sha256(json.dumps(records, separators=(",", ":")).encode()).hexdigest()


def _hash_array(arr: np.ndarray, *targets: "hashlib._Hash") -> None:
    """Feed the C-order data bytes of ``arr`` to every hash in ``targets``, 16 MiB at a time."""
    flat = arr.reshape(-1) if arr.size else arr
    view = flat.view(np.uint8) if flat.size else np.zeros(0, np.uint8)
    for i in range(0, view.size, _HASH_CHUNK):
        chunk = view[i: i + _HASH_CHUNK].tobytes()
        for h in targets:
            h.update(chunk)


def _offsets(windows: pd.DataFrame) -> list[bytes]:
    return [np.ascontiguousarray(windows[c].to_numpy(), dtype=np.int64).tobytes() for c in ("map_start", "map_count")]


def offsets_sha256(windows: pd.DataFrame) -> str:
    """Digest of the map offsets (the part of windows.parquet in the frames hash, not the labels hash)."""
    h = hashlib.sha256()
    for part in _offsets(windows):
        h.update(part)
    return h.hexdigest()


def frame_digests(arrays: Mapping[str, np.ndarray], windows: pd.DataFrame,
                  names: tuple[str, ...] = FRAME_ARRAYS) -> tuple[str, dict[str, str]]:
    """The frames hash (shapes and bytes of rgb, depth, map_pixels, then the map offsets) and, from
    the same pass, one digest per frame array and per other array in ``names``, so a later check
    can re-hash one changed file alone."""
    frames = hashlib.sha256()
    parts: dict[str, str] = {}
    for name in [*FRAME_ARRAYS, *(n for n in names if n not in FRAME_ARRAYS)]:  # the frames hash's order
        own = hashlib.sha256()
        if name in FRAME_ARRAYS:
            frames.update(f"{name}{arrays[name].shape}".encode())
            _hash_array(arrays[name], frames, own)
        else:
            _hash_array(arrays[name], own)
        parts[name] = own.hexdigest()
    for part in _offsets(windows):
        frames.update(part)
    return frames.hexdigest(), parts


def combined_sha256(labels: str, frames: str) -> str:
    return hashlib.sha256(f"labels:{labels};frames:{frames}".encode()).hexdigest()


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(_HASH_CHUNK), b""):
            h.update(chunk)
    return h.hexdigest()


def _stamp(path: Path) -> list[int]:
    try:
        st = path.stat()
    except FileNotFoundError:
        raise BenchmarkError(f"dataset file missing: {path}") from None
    return [st.st_size, st.st_mtime_ns, st.st_ctime_ns]


def _file_of(name: str) -> str:
    return name if "." in name else f"{name}.npy"


def _digests(folder: Path, arrays: Mapping[str, np.ndarray], windows: pd.DataFrame,
             names: list[str]) -> tuple[str | None, dict[str, str]]:
    """Digests of ``names`` (array names or plain file names); the frames hash too when all frame arrays are asked."""
    frames = None
    wanted = tuple(n for n in (*FRAME_ARRAYS, *POSE_ARRAYS) if n in names)
    if set(FRAME_ARRAYS) <= set(wanted):
        frames, digests = frame_digests(arrays, windows, wanted)
    else:
        digests = {}
        for name in wanted:
            h = hashlib.sha256()
            _hash_array(arrays[name], h)
            digests[name] = h.hexdigest()
    digests.update({n: file_sha256(folder / n) for n in names if n in PLAIN_FILES})
    return frames, digests


def write_record(folder: Path, *, frames: str, digests: Mapping[str, str], windows: pd.DataFrame) -> None:
    """Record a check that matched. A read-only folder keeps no record: its next open checks again."""
    files = {n: {"stamp": _stamp(folder / _file_of(n)), "sha256": digests[n]} for n in sorted(digests)}
    record = {"version": RECORD_VERSION, "verified": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "frames": frames, "offsets": offsets_sha256(windows), "files": files}
    try:
        atomic_write_json(folder / VERIFIED_FILE, record, indent=1)
    except OSError:
        pass


def _read_record(folder: Path, frames: str) -> dict[str, Any] | None:
    """The last check's record if it is usable: readable, this version, made under dataset.json's frames hash."""
    try:
        record = json.loads((folder / VERIFIED_FILE).read_text())
    except (OSError, ValueError):
        return None
    if (not isinstance(record, dict) or record.get("version") != RECORD_VERSION or record.get("frames") != frames
            or not isinstance(record.get("files"), dict) or set(record["files"]) != set(CHECKED)):
        return None
    return record



def _to_check(folder: Path, record: dict[str, Any] | None, windows: pd.DataFrame) -> list[str]:
    """The files whose stamp differs from the record (all without one); all frame arrays when the offsets changed."""
    if record is None:
        return list(CHECKED)
    todo = [n for n in CHECKED if _stamp(folder / _file_of(n)) != record["files"][n]["stamp"]]
    if offsets_sha256(windows) != record["offsets"]:
        todo = list(dict.fromkeys([*FRAME_ARRAYS, *todo]))  # only the frames hash covers the offsets
    return todo


def check_contents(folder: Path, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray],
                   windows: pd.DataFrame, *, full: bool) -> str:
    """Check the data files against dataset.json and the last check (every file with ``full``,
    else those whose stamp changed); returns the frames hash, now known to hold."""
    expected = str(meta["sha256"]["frames"])
    previous = _read_record(folder, expected)
    todo = list(CHECKED) if full else _to_check(folder, previous, windows)
    if not todo:
        return expected
    size = sum(_stamp(folder / _file_of(n))[0] for n in todo)
    if size > ANNOUNCE_BYTES:
        why = "full check" if full else ("first check" if previous is None else "changed since the last check")
        print(f"verifying {', '.join(_file_of(n) for n in todo)} of {folder} ({size / 1e9:.1f} GB, {why})",
              file=sys.stderr)
    frames, digests = _digests(folder, arrays, windows, todo)
    if frames is not None and frames != expected:
        changed = [_file_of(n) for n in FRAME_ARRAYS
                   if previous is not None and digests[n] != previous["files"][n]["sha256"]]
        where = ", ".join(changed) or "rgb.npy, depth.npy, map_pixels.npy or the map offsets in windows.parquet"
        raise BenchmarkError(f"hash mismatch in {folder}: {where}: frames sha256 {frames[:12]}, "
                             f"dataset.json says {expected[:12]}; regenerate the dataset or restore its files")
    if previous is not None:
        for name in todo:
            was = previous["files"][name]["sha256"]
            if digests[name] != was and not (frames is not None and name in FRAME_ARRAYS):
                raise BenchmarkError(f"hash mismatch in {folder / _file_of(name)}: sha256 {digests[name][:12]}, "
                                     f"the check of {previous['verified']} recorded {was[:12]} ({VERIFIED_FILE}); "
                                     "restore the file or regenerate the dataset")
        digests = {**{n: f["sha256"] for n, f in previous["files"].items()}, **digests}
    write_record(folder, frames=expected, digests=digests, windows=windows)
    return expected
