"""The on-disk dataset format (docs/data.md): per-scene folders while generating, one folder when done.

A finished dataset is a folder whose ``dataset.json`` is written last, so its presence marks
completion; everything it describes can be opened cheaply (memory maps, one Parquet table) and
verified on demand against the content hashes it records.
"""
from __future__ import annotations

import base64
import json
import os
import shutil
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmark.atomic import atomic_write_json, read_json, reserved_memmap, save_array
from benchmark.constants import NUM_FRAMES, NUM_JOINTS, VIEWS
from benchmark.data.integrity import (
    CHECKED,
    check_contents,
    check_label_values,
    combined_sha256,
    file_sha256,
    frame_digests,
    labels_sha256,
    write_record,
)
from benchmark.data.stats import whole_statistics
from benchmark.errors import ID_LIST_LIMIT, BenchmarkError, unknown_name
from benchmark.sim.record import FurnitureItem, ScenePlan, SceneResult

FORMAT_VERSION = 1
META_FILE = "dataset.json"
WINDOWS_FILE = "windows.parquet"
SEQUENCES_FILE = "sequences.parquet"
SEQUENCE_ARRAYS_FILE = "sequences.npz"
SCENES_FILE = "scenes.json"
#: Memory-mapped arrays of a finished dataset, with their dtypes and per-row trailing rank.
ARRAYS: dict[str, np.dtype] = {
    "rgb": np.dtype(np.uint8),          # [N, V, T, H, W, 3]
    "depth": np.dtype(np.uint16),       # [N, V, T, H, W] millimetres
    "cam_pos": np.dtype(np.float32),    # [N, V, T, 3]
    "cam_xmat": np.dtype(np.float32),   # [N, V, T, 3, 3]
    "map_pixels": np.dtype(np.int32),   # [M, 4] (view, frame, y, x)
}
#: Per-sequence arrays kept in sequences.npz under "<sequence_id>/<key>".
SEQUENCE_KEYS = ("trans", "root_orient", "joints", "contact_points")
SCENE_META = "scene.json"
DEPTH_SCALE = 1000.0  # stored depth unit: millimetres


def depth_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """Metres (float) to the stored uint16 millimetres; beyond 65.535 m saturates."""
    return np.clip(np.rint(np.asarray(depth_m, dtype=np.float64) * DEPTH_SCALE), 0, 65535).astype(np.uint16)


# ----------------------------------------------------------------------------- plans

def plan_to_json(plan: ScenePlan) -> dict[str, Any]:
    """Serialise a ScenePlan; the floor mask is bit-packed so large scenes stay small."""
    mask = np.asarray(plan.floor_mask, dtype=bool)
    return {
        "scene_id": plan.scene_id,
        "rooms": [np.asarray(r, dtype=float).tolist() for r in plan.rooms],
        "items": [{"kind": it.kind, "center": np.asarray(it.center, float).tolist(),
                   "half_size": np.asarray(it.half_size, float).tolist(), "yaw": float(it.yaw),
                   "rgba": np.asarray(it.rgba, float).tolist()} for it in plan.items],
        "floor_mask": {"shape": list(mask.shape),
                       "packbits_b64": base64.b64encode(np.packbits(mask.ravel()).tobytes()).decode()},
        "floor_origin": np.asarray(plan.floor_origin, float).tolist(),
        "floor_resolution": float(plan.floor_resolution),
    }


def plan_from_json(d: dict[str, Any]) -> ScenePlan:
    shape = tuple(d["floor_mask"]["shape"])
    bits = np.frombuffer(base64.b64decode(d["floor_mask"]["packbits_b64"]), dtype=np.uint8)
    mask = np.unpackbits(bits)[: int(np.prod(shape))].reshape(shape).astype(bool)
    return ScenePlan(
        scene_id=d["scene_id"], rooms=[np.asarray(r) for r in d["rooms"]],
        items=[FurnitureItem(kind=i["kind"], center=np.asarray(i["center"]), half_size=np.asarray(i["half_size"]),
                             yaw=float(i["yaw"]), rgba=np.asarray(i["rgba"])) for i in d["items"]],
        floor_mask=mask, floor_origin=np.asarray(d["floor_origin"]), floor_resolution=float(d["floor_resolution"]),
    )


def sample_id(sequence_id: str, window_index: int) -> str:
    """``<sequence_id>_w<NN>``; sequence ids already carry their scene (e.g. scene_0007_seq_012)."""
    return f"{sequence_id}_w{window_index:02d}"


# ----------------------------------------------------------------------------- one scene

def write_scene(result: SceneResult, scene_dir: Path) -> None:
    """Write one simulated scene into ``scene_dir`` atomically (``<dir>.tmp`` then rename).

    A scene folder either does not exist or is complete, so a killed run never leaves a finished
    scene half-overwritten and resuming only needs to look for folder names.
    """
    tmp = scene_dir.with_name(scene_dir.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    windows = [(seq, w) for seq in result.sequences for w in seq.windows]
    rows, pixels, start = [], [], 0
    for seq, w in windows:
        pix = np.asarray(w.map_pixels, dtype=np.int32).reshape(-1, 4)
        rows.append({
            "sample_id": sample_id(seq.sequence_id, w.window_index), "scene_id": seq.scene_id,
            "sequence_id": seq.sequence_id, "window_index": int(w.window_index), "start_step": int(w.start_step),
            "col": int(w.col), "joint": [int(x) for x in np.asarray(w.joint).reshape(NUM_JOINTS)],
            "collision_step": None if seq.collision_step is None else int(seq.collision_step),
            "map_start": start, "map_count": len(pix),
        })
        pixels.append(pix)
        start += len(pix)
    shape_hint = (0, len(VIEWS), NUM_FRAMES)
    arrays = {
        "rgb": [np.asarray(w.rgb, dtype=np.uint8) for _, w in windows],
        "depth": [depth_to_mm(w.depth) for _, w in windows],
        "cam_pos": [np.asarray(w.cam_pos, dtype=np.float32) for _, w in windows],
        "cam_xmat": [np.asarray(w.cam_xmat, dtype=np.float32) for _, w in windows],
    }
    for name, parts in arrays.items():
        arr = np.stack(parts) if parts else np.zeros(shape_hint, ARRAYS[name])
        save_array(tmp / f"{name}.npy", arr)
    save_array(tmp / "map_pixels.npy", np.concatenate(pixels) if pixels else np.zeros((0, 4), np.int32))
    seq_arrays = {f"{s.sequence_id}/{k}": np.asarray(getattr(s, k), dtype=np.float64) for s in result.sequences
                  for k in SEQUENCE_KEYS}
    np.savez(tmp / SEQUENCE_ARRAYS_FILE, **seq_arrays)
    sequences = [{"scene_id": s.scene_id, "sequence_id": s.sequence_id, "num_steps": int(s.num_steps),
                  "collision_step": None if s.collision_step is None else int(s.collision_step),
                  "collision_joints": [int(x) for x in np.asarray(s.collision_joints).reshape(NUM_JOINTS)],
                  "body": {k: float(v) for k, v in s.body.items()}} for s in result.sequences]
    meta = {"plan": plan_to_json(result.plan), "windows": rows, "sequences": sequences,
            "timings": {k: float(v) for k, v in result.timings.items()}}
    (tmp / SCENE_META).write_text(json.dumps(meta, sort_keys=True))
    if scene_dir.exists():  # only reachable when a caller forces a rewrite
        shutil.rmtree(scene_dir)
    os.rename(tmp, scene_dir)


# ----------------------------------------------------------------------------- assembly

#: Columns of windows.parquet, in file order.
WINDOW_COLUMNS = ("sample_id", "scene_id", "sequence_id", "window_index", "start_step", "col", "joint",
                  "collision_step", "map_start", "map_count")


def _windows_frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    df = pd.DataFrame(rows, columns=list(WINDOW_COLUMNS))
    for c in ("window_index", "start_step", "col", "map_count"):
        df[c] = df[c].astype("int32")
    df["map_start"] = df["map_start"].astype("int64")
    df["collision_step"] = df["collision_step"].astype("Int32")
    return df


def assemble(out_dir: Path, scene_dirs: list[Path], *, name: str, generator: dict[str, Any], seed: int) -> Path:
    """Concatenate finished scene folders into the final dataset files, ``dataset.json`` last."""
    metas = [read_json(d / SCENE_META, what="scene file") for d in scene_dirs]
    rows, sequences, plans, offset = [], [], [], 0
    for meta in metas:
        for r in meta["windows"]:
            rows.append({**r, "map_start": r["map_start"] + offset})
        offset += sum(r["map_count"] for r in meta["windows"])
        sequences.extend(meta["sequences"])
        if meta["plan"]["scene_id"] not in {p["scene_id"] for p in plans}:  # a scene may come in several folders
            plans.append(meta["plan"])
    if not rows:
        raise BenchmarkError(f"generation in {out_dir} produced no windows ({len(scene_dirs)} scenes); "
                             "check the generator config")
    windows = _windows_frame(rows)
    dup = windows["sample_id"][windows["sample_id"].duplicated()]
    if len(dup):
        raise BenchmarkError(f"duplicate sample id {dup.iloc[0]!r} in {out_dir}: sequence ids must be unique")
    tmp_names: list[tuple[Path, Path]] = []

    def target(fname: str) -> Path:
        final = out_dir / fname
        tmp = out_dir / (fname + ".tmp")
        tmp_names.append((tmp, final))
        return tmp

    arrays: dict[str, np.ndarray] = {}
    for arr_name, dtype in ARRAYS.items():
        parts = [np.load(d / f"{arr_name}.npy", mmap_mode="r") for d in scene_dirs]
        total = sum(p.shape[0] for p in parts)
        trailing = next((p.shape[1:] for p in parts if p.shape[0]), parts[0].shape[1:])
        tmp = target(f"{arr_name}.npy")
        mm = reserved_memmap(tmp, dtype=dtype, shape=(total, *trailing))
        at = 0
        for p in parts:
            if p.shape[0]:
                mm[at: at + p.shape[0]] = p
                at += p.shape[0]
        mm.flush()
        arrays[arr_name] = mm
    windows.to_parquet(target(WINDOWS_FILE), index=False)
    seq_df = pd.DataFrame(sequences)
    seq_df["body"] = [json.dumps(b, sort_keys=True) for b in seq_df["body"]]
    seq_df["collision_step"] = seq_df["collision_step"].astype("Int32")
    seq_df.to_parquet(target(SEQUENCES_FILE), index=False)
    seq_arrays: dict[str, np.ndarray] = {}
    for d in scene_dirs:
        with np.load(d / SEQUENCE_ARRAYS_FILE) as z:
            seq_arrays.update({k: z[k] for k in z.files})
    with open(target(SEQUENCE_ARRAYS_FILE), "wb") as fh:
        np.savez(fh, **seq_arrays)
    target(SCENES_FILE).write_text(json.dumps(plans, sort_keys=True))
    labels = labels_sha256(windows)
    frames, digests = frame_digests(arrays, windows, tuple(ARRAYS))
    shapes = {k: list(v.shape) for k, v in arrays.items()}
    statistics = whole_statistics(windows, arrays["map_pixels"])
    del arrays
    for tmp, final in tmp_names:
        os.replace(tmp, final)
    digests.update({n: file_sha256(out_dir / n) for n in CHECKED if n not in ARRAYS})
    write_record(out_dir, frames=frames, digests=digests, windows=windows)  # before dataset.json: a check's cache
    meta = {
        "name": name, "format_version": FORMAT_VERSION, "generator": generator, "seed": seed,
        "counts": {"scenes": len(plans), "sequences": len(sequences), "windows": len(windows),
                   "map_pixels": int(offset)},
        "views": list(VIEWS), "depth_unit": "millimetres (uint16)", "shapes": shapes,
        "sha256": {"labels": labels, "frames": frames, "dataset": combined_sha256(labels, frames)},
        "timings": _sum_timings(m["timings"] for m in metas), "statistics": statistics,
    }
    atomic_write_json(out_dir / META_FILE, meta, indent=1, sort_keys=False)
    return out_dir


def _sum_timings(items: Iterable[dict[str, float]]) -> dict[str, float]:
    total: dict[str, float] = {}
    for t in items:
        for k, v in t.items():
            total[k] = total.get(k, 0.0) + v
    return total


# ----------------------------------------------------------------------------- reading

@dataclass(kw_only=True)
class Dataset:
    """An opened dataset: metadata, label tables and memory-mapped arrays (nothing loaded eagerly)."""

    path: Path
    meta: dict[str, Any]
    windows: pd.DataFrame
    sequences: pd.DataFrame
    rgb: np.ndarray
    depth: np.ndarray
    cam_pos: np.ndarray
    cam_xmat: np.ndarray
    map_pixels: np.ndarray
    #: Recomputed from windows.parquet when the dataset was opened (and equal to dataset.json's).
    labels_sha256: str
    #: dataset.json's frames hash, re-checked for every file that changed since the last check.
    frames_sha256: str
    _plans: dict[str, ScenePlan] | None = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return str(self.meta["name"])

    @property
    def dataset_sha256(self) -> str:
        """The combined hash of the two checked ones (not dataset.json's copy)."""
        return combined_sha256(self.labels_sha256, self.frames_sha256)

    @property
    def image_size(self) -> tuple[int, int]:
        return int(self.rgb.shape[3]), int(self.rgb.shape[4])

    def scene_plans(self) -> dict[str, ScenePlan]:
        """ScenePlans by scene id (parsed on first use; only pictures and exports need them)."""
        if self._plans is None:
            plans = [plan_from_json(p) for p in read_json(self.path / SCENES_FILE, what="dataset file")]
            self._plans = {p.scene_id: p for p in plans}
        return self._plans

    def sequence_arrays(self, sequence_id: str) -> dict[str, np.ndarray]:
        """Per-step trans/root_orient/joints and the contact points of one sequence."""
        with self.sequence_reader() as read:
            return read(sequence_id)

    @contextmanager
    def sequence_reader(self) -> Iterator[Callable[[str], dict[str, np.ndarray]]]:
        """``sequence_arrays`` for many sequences from one open sequences.npz: opening it parses
        the zip index of every sequence (~40 ms on synth_small), too slow once per sequence."""
        with np.load(self.path / SEQUENCE_ARRAYS_FILE) as z:
            stored = set(z.files)

            def read(sequence_id: str) -> dict[str, np.ndarray]:
                if f"{sequence_id}/trans" not in stored:
                    raise unknown_name("sequence", sequence_id, self.sequences["sequence_id"], limit=ID_LIST_LIMIT)
                return {k: z[f"{sequence_id}/{k}"] for k in SEQUENCE_KEYS}

            yield read

    def window_pixels(self, row: int) -> np.ndarray:
        """Stored (view, frame, y, x) map pixels of the window at table row ``row``."""
        start, count = int(self.windows["map_start"].iat[row]), int(self.windows["map_count"].iat[row])
        return np.asarray(self.map_pixels[start: start + count])


def _load_array(path: Path, name: str) -> np.ndarray:
    try:
        arr = np.load(path, mmap_mode="r")
    except FileNotFoundError:
        raise BenchmarkError(f"dataset file missing: {path}") from None
    except (ValueError, OSError) as e:
        raise BenchmarkError(f"corrupt dataset file {path}: {str(e).splitlines()[0]}") from None
    if arr.dtype != ARRAYS[name]:
        raise BenchmarkError(f"corrupt dataset file {path}: dtype {arr.dtype}, expected {ARRAYS[name]}")
    return arr


def _read_parquet(path: Path) -> pd.DataFrame:
    try:
        return pd.read_parquet(path)
    except FileNotFoundError:
        raise BenchmarkError(f"dataset file missing: {path}") from None
    except Exception as e:  # pyarrow raises several unrelated types for damaged files
        raise BenchmarkError(f"corrupt dataset file {path}: {str(e).splitlines()[0]}") from None


#: dataset.json fields an open reads, by section.
META_FIELDS = {"name": None, "shapes": tuple(ARRAYS), "counts": ("windows", "sequences"),
               "sha256": ("labels", "frames")}


def _check_meta(meta: dict[str, Any], path: Path) -> None:
    """The dataset.json fields an open uses exist, so a damaged file is named instead of a KeyError."""
    for key, inner in META_FIELDS.items():
        value = meta.get(key)
        missing = [key] if value is None else [f"{key}.{k}" for k in inner or () if k not in value]
        if missing:
            raise BenchmarkError(f"corrupt dataset file {path}: missing {', '.join(missing)}")


def _check_rows(path: Path, table: pd.DataFrame, meta: dict[str, Any], what: str, columns: list[str]) -> None:
    """A table has its columns and the row count dataset.json records (a dropped row is named here,
    not later as an array of the wrong length)."""
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise BenchmarkError(f"corrupt dataset file {path}: missing column(s) {', '.join(missing)}")
    if len(table) != int(meta["counts"][what]):
        raise BenchmarkError(f"corrupt dataset file {path}: {len(table)} rows, dataset.json counts "
                             f"{meta['counts'][what]} {what}")


def open_dataset(path: Path | str, *, verify: bool = False, check_files: bool = True) -> Dataset:
    """Open a finished dataset and check it: structure, the labels hash (recomputed on every open)
    and every data file that changed since its last check (``verify``: all of them, every byte).

    ``check_files=False`` skips the files (labels are still checked): for a DataLoader worker
    reopening a dataset its parent process has just checked.
    """
    path = Path(path)
    if not path.is_dir():
        raise BenchmarkError(f"dataset folder not found: {path}")
    if not (path / META_FILE).exists():
        state = "half-written (generation unfinished; rerun it to resume)" if any(path.iterdir()) else "empty"
        raise BenchmarkError(f"dataset {path} is {state}: {path / META_FILE} is missing")
    meta = read_json(path / META_FILE, what="dataset file")
    if not isinstance(meta, dict) or meta.get("format_version") != FORMAT_VERSION:
        version = meta.get("format_version") if isinstance(meta, dict) else None
        raise BenchmarkError(f"{path / META_FILE}: format version {version!r}, this code reads {FORMAT_VERSION}")
    _check_meta(meta, path / META_FILE)
    leftovers = sorted(p.name for p in path.glob("*.tmp"))
    if leftovers:
        raise BenchmarkError(f"dataset {path} has unfinished temporary file {path / leftovers[0]}")
    windows = _read_parquet(path / WINDOWS_FILE)
    sequences = _read_parquet(path / SEQUENCES_FILE)
    _check_rows(path / WINDOWS_FILE, windows, meta, "windows", [*WINDOW_COLUMNS])
    _check_rows(path / SEQUENCES_FILE, sequences, meta, "sequences", ["scene_id", "sequence_id"])
    arrays = {name: _load_array(path / f"{name}.npy", name) for name in ARRAYS}
    n = len(windows)
    for name, arr in arrays.items():
        expected = meta["shapes"][name]
        if list(arr.shape) != expected or (name != "map_pixels" and arr.shape[0] != n):
            raise BenchmarkError(f"corrupt dataset file {path / (name + '.npy')}: shape {list(arr.shape)}, "
                                 f"expected {expected} for {n} windows")
    if n and int((windows["map_start"] + windows["map_count"]).max()) > arrays["map_pixels"].shape[0]:
        raise BenchmarkError(f"corrupt dataset file {path / WINDOWS_FILE}: map offsets beyond map_pixels.npy")
    try:
        check_label_values(windows)
        labels = labels_sha256(windows)
    except (TypeError, ValueError) as e:  # a column of the wrong type
        raise BenchmarkError(f"corrupt dataset file {path / WINDOWS_FILE}: {str(e).splitlines()[0]}") from None
    if labels != meta["sha256"]["labels"]:
        raise BenchmarkError(f"hash mismatch in {path / WINDOWS_FILE}: labels sha256 {labels[:12]}, dataset.json "
                             f"says {str(meta['sha256']['labels'])[:12]} (a label, row or row order changed); "
                             "regenerate the dataset or restore the file")
    frames = (check_contents(path, meta, arrays, windows, full=verify) if check_files or verify
              else str(meta["sha256"]["frames"]))
    return Dataset(path=path, meta=meta, windows=windows, sequences=sequences, labels_sha256=labels,
                   frames_sha256=frames, **arrays)
