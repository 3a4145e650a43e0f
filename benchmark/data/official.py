"""The authors' release layout (github.com/leobxpan/COPILOT, README): import it, and export ours to it.

Per ``<scene>/<sequence>/`` the release holds RGB and depth frames per view, a HuMoR
``motion_seq.npz``, ``penetration_label.npy`` and, for colliding sequences only, the per-view
``col_coords.npy`` / ``col_spot_timesteps.npy``. The importer builds a native dataset from those
files alone; docs/data.md states how each point the README leaves open is read, and why. What our
simulator knows beyond the release (camera poses, contact points, body, scene plans) is exported
in files named ``bench_*``, which the importer uses when present and never needs.

A sequence whose files break the reading is refused with one line naming it, the file and the bad
value; the others are imported, and every refusal is printed and kept in ``dataset.json``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import numbers
import pickle
import re
import shutil
import zipfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from benchmark.atomic import atomic_write_json, read_json
from benchmark.constants import FPS, INPUT_FRAMES, JOINTS, NUM_JOINTS, OFFICIAL_NO_COLLISION, SMPL22, VIEWS
from benchmark.data import format as fmt
from benchmark.data.generate import GENERATOR_FILE
from benchmark.data.paths import tier_names
from benchmark.data.splits import write_split
from benchmark.data.stats import format_statistics
from benchmark.errors import BenchmarkError
from benchmark.names import check_name
from benchmark.sim.label import windows as window_starts
from benchmark.sim.record import ScenePlan, SceneResult, SequenceRecord, WindowRecord

RGB_DIR, DEPTH_DIR = "observations", "depth"
MOTION_FILE = "motion_seq.npz"
LABEL_FILE = "penetration_label.npy"
COORDS_FILE = "col_coords.npy"
SPOT_FILE = "col_spot_timesteps.npy"
#: Not in the release: what the simulator knows beyond it (optional on import).
EXTRA_FILE = "bench_extra.npz"           # per sequence: cam_steps, cam_pos, cam_xmat, contact_points, body
PLAN_FILE = "bench_scene_plan.json"      # per scene: the ScenePlan
MOTION_KEYS = ("trans", "root_orient", "joints")      # the HuMoR keys a native dataset keeps
RGB_SUFFIXES = (".png", ".jpg", ".jpeg")
DEPTH_SUFFIXES = (".png", ".npy")
PARTS_DIR = "parts"                      # one finished folder per imported sequence while importing
#: Folder names that unzipping leaves beside the data.
_SKIPPED = re.compile(r"^(\.|__MACOSX$)")
_CLASSES = ", ".join(f"{i} {j}" for i, j in enumerate(JOINTS)) + f", or {OFFICIAL_NO_COLLISION} no collision"
#: HuMoR's contact rule (process_amass_data.py): still (< 5 mm per frame) and this close to the floor (m).
_CONTACT_HEIGHT = {SMPL22.index(j): h for j, h in [
    ("left_ankle", 0.08), ("right_ankle", 0.08), ("left_foot", 0.04), ("right_foot", 0.04),
    ("left_wrist", 0.08), ("right_wrist", 0.08), ("left_knee", 0.08), ("right_knee", 0.08)]}
_CONTACT_SPEED = 0.005


def _refuse(file: str, problem: str) -> BenchmarkError:
    """A refusal of the sequence being read: ``<file inside the sequence folder>: <problem>``."""
    return BenchmarkError(f"{file}: {problem}")


def _show(value: Any) -> str:
    """A short rendering of a bad value for a one-line message."""
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= 60 else text[:57] + "..."


def _num(x: float) -> str:
    return f"{x:g}"


# ----------------------------------------------------------------------------- export

def _per_view(entries: list[Any]) -> np.ndarray:
    """A (6,) object array, one entry per view in VIEWS order, as the release stores them."""
    out = np.empty(len(VIEWS), dtype=object)
    for v, entry in enumerate(entries):
        out[v] = entry
    return out


def humor_contacts(joints: np.ndarray) -> np.ndarray:
    """[L, 22] HuMoR contact flags: joint nearly still and near the floor (z = 0), HuMoR's thresholds."""
    speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1)
    speed = np.concatenate([speed, speed[-1:]])
    contacts = np.zeros(joints.shape[:2])
    for j, height in _CONTACT_HEIGHT.items():
        contacts[:, j] = (speed[:, j] < _CONTACT_SPEED) & (joints[:, j, 2] < height)
    return contacts


def humor_motion(arrays: dict[str, np.ndarray], steps: int) -> dict[str, np.ndarray]:
    """The HuMoR keys our walker can fill: ``pose_body``/``betas`` are zeros (it is not an SMPL body)."""
    trans, root_orient, joints = (np.asarray(arrays[k][:steps], np.float64) for k in MOTION_KEYS)
    return {"fps": np.int64(FPS), "gender": np.str_("neutral"), "floor_height": np.float64(0.0),
            "contacts": humor_contacts(joints), "trans": trans, "root_orient": root_orient,
            "pose_body": np.zeros((steps, 63)), "betas": np.zeros(16), "joints": joints,
            "joints_vel": np.gradient(joints, 1 / FPS, axis=0), "trans_vel": np.gradient(trans, 1 / FPS, axis=0)}


def _write_png(path: Path, image: np.ndarray) -> None:
    if not cv2.imwrite(str(path), image):
        raise BenchmarkError(f"could not write {path}")


def export_official(dataset: fmt.Dataset, out: Path) -> Path:
    """Write every sequence of ``dataset`` in the release layout under ``out`` (plus ``bench_*`` extras);
    ``out`` must be new or empty, so an export never mixes with other files."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise BenchmarkError(f"export-official out={out} is not an empty folder; choose a new one or empty it")
    for scene_id, plan in sorted(dataset.scene_plans().items()):
        atomic_write_json(out / scene_id / PLAN_FILE, fmt.plan_to_json(plan), indent=1, sort_keys=False)
    rows_of = dataset.windows.groupby("sequence_id", sort=False).indices  # table rows of each sequence
    no_rows = np.zeros(0, np.int64)
    with dataset.sequence_reader() as read_sequence:
        for seq in tqdm(dataset.sequences.itertuples(index=False), total=len(dataset.sequences), desc="export",
                        unit="sequence"):
            _export_sequence(dataset, seq, read_sequence(seq.sequence_id), rows_of.get(seq.sequence_id, no_rows),
                             out / seq.scene_id / seq.sequence_id)
    return out


def _export_sequence(dataset: fmt.Dataset, seq: Any, arrays: dict[str, np.ndarray], rows: np.ndarray, d: Path) -> None:
    """One sequence folder: its windows' input frames, HuMoR motion, labels, per-view map pixels, extras."""
    w = dataset.windows
    steps, cam_pos, cam_xmat = [], [], []
    spots: list[dict[int, np.ndarray]] = [{} for _ in VIEWS]   # per view: step -> [K, 2] (x, y) pixels
    for view in VIEWS:
        (d / RGB_DIR / view).mkdir(parents=True, exist_ok=True)
        (d / DEPTH_DIR / view).mkdir(parents=True, exist_ok=True)
    for r in rows:
        start, pixels = int(w["start_step"].iat[r]), dataset.window_pixels(r)
        for f, offset in enumerate(INPUT_FRAMES):
            step = start + offset
            steps.append(step)
            cam_pos.append(dataset.cam_pos[r, :, f])
            cam_xmat.append(dataset.cam_xmat[r, :, f])
            for v, view in enumerate(VIEWS):
                rgb = np.ascontiguousarray(dataset.rgb[r, v, f][..., ::-1])
                _write_png(d / RGB_DIR / view / f"{step:05d}.png", rgb)
                _write_png(d / DEPTH_DIR / view / f"{step:05d}.png", np.asarray(dataset.depth[r, v, f]))
                at = pixels[(pixels[:, 0] == v) & (pixels[:, 1] == f)]
                if len(at):
                    spots[v][step] = at[:, [3, 2]].astype(np.int64)
    collided = not pd.isna(seq.collision_step)
    # The release's sequences end at their collision (docs/data.md), so the motion is cut there:
    # every window of the sequence lies before the collision, so none is lost.
    steps_kept = int(seq.collision_step) + 1 if collided else int(seq.num_steps)
    np.savez(d / MOTION_FILE, **humor_motion(arrays, steps_kept))
    classes = np.flatnonzero(np.asarray(seq.collision_joints)).astype(np.int64)
    np.save(d / LABEL_FILE, classes if collided else np.array([OFFICIAL_NO_COLLISION], np.int64))
    if collided:
        np.save(d / SPOT_FILE, _per_view([np.array(sorted(s), np.int64) for s in spots]), allow_pickle=True)
        np.save(d / COORDS_FILE, _per_view([[s[k] for k in sorted(s)] for s in spots]), allow_pickle=True)
    np.savez(d / EXTRA_FILE, cam_steps=np.array(steps, np.int64),
             cam_pos=np.array(cam_pos, np.float32).reshape(-1, len(VIEWS), 3),
             cam_xmat=np.array(cam_xmat, np.float32).reshape(-1, len(VIEWS), 3, 3),
             contact_points=np.asarray(arrays["contact_points"], np.float64).reshape(-1, 3), body=np.str_(seq.body))


# ----------------------------------------------------------------------------- reading files

class _PlainUnpickler(pickle.Unpickler):
    """The release stores ragged per-view lists as pickled object arrays; this unpickler builds
    numpy arrays, lists and numbers only, so a downloaded file cannot run code."""

    ALLOWED = {("numpy", "ndarray"), ("numpy", "dtype")} | {
        (m, n) for m in ("numpy.core.multiarray", "numpy._core.multiarray") for n in ("_reconstruct", "scalar")}

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in self.ALLOWED:
            raise pickle.UnpicklingError(f"it pickles {module}.{name}, which is not plain numpy data")
        return super().find_class(module, name)


def _load_npy(d: Path, file: str) -> np.ndarray:
    """One .npy file of a sequence; object arrays through ``_PlainUnpickler``."""
    try:
        with open(d / file, "rb") as fh:
            version = np.lib.format.read_magic(fh)
            header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            dtype = header(fh)[2]
            if not dtype.hasobject:
                fh.seek(0)
                return np.load(fh, allow_pickle=False)
            raw = fh.read()
    except FileNotFoundError:
        raise _refuse(file, "missing") from None
    except (ValueError, OSError, EOFError) as e:
        raise _refuse(file, f"not a readable .npy file ({str(e).splitlines()[0]})") from None
    try:
        arr = _PlainUnpickler(io.BytesIO(raw)).load()
    except Exception as e:  # unpickling raises many unrelated types for damaged or foreign data
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise _refuse(file, f"unreadable object array: {why}") from None
    if not isinstance(arr, np.ndarray):
        raise _refuse(file, f"holds a pickled {type(arr).__name__}, not an array")
    return arr


def _numbers(value: Any) -> np.ndarray | None:
    """``value`` as a float array when it holds real numbers only (no strings, booleans or ragged
    nesting), else None."""
    try:
        a = np.asarray(value)
    except ValueError:   # ragged nested lists
        return None
    if a.dtype == object:
        flat = a.ravel().tolist()
        if not all(isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)) for x in flat):
            return None
        return np.array(flat, np.float64).reshape(a.shape)
    return a.astype(np.float64) if a.dtype.kind in "iuf" else None


def _open_npz(d: Path, file: str) -> np.lib.npyio.NpzFile:
    path = d / file
    if not path.exists():
        raise _refuse(file, "missing")
    if not zipfile.is_zipfile(path):
        raise _refuse(file, "not an .npz archive" + (" (it holds one .npy array)" if path.read_bytes()[:6] ==
                                                     b"\x93NUMPY" else ""))
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        raise _refuse(file, f"not a readable .npz archive ({str(e).splitlines()[0]})") from None


def _read_motion(d: Path) -> dict[str, np.ndarray]:
    """trans [L, 3], root_orient [L, 3], joints [L, 22, 3] of a HuMoR file; other keys are not read
    (HuMoR stores some as pickled None, which need not be unpickled)."""
    with _open_npz(d, MOTION_FILE) as z:
        missing = [k for k in MOTION_KEYS if k not in z.files]
        if missing:
            raise _refuse(MOTION_FILE, f"lacks HuMoR key(s) {', '.join(missing)} "
                                       f"(it has: {', '.join(sorted(z.files))})")
        try:
            raw = {k: z[k] for k in (*MOTION_KEYS, "fps") if k in z.files}
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
            raise _refuse(MOTION_FILE, f"unreadable entry ({str(e).splitlines()[0]})") from None
    motion = {k: _numbers(raw[k]) for k in MOTION_KEYS}
    n = len(raw["trans"]) if raw["trans"].ndim else 0
    for k, shape in zip(MOTION_KEYS, ((n, 3), (n, 3), (n, len(SMPL22), 3))):
        if motion[k] is None or motion[k].shape != shape or n == 0:
            raise _refuse(MOTION_FILE, f"{k} is {raw[k].dtype} {list(raw[k].shape)}, expected numbers of shape "
                                       f"[L, {', '.join(map(str, shape[1:]))}] "
                                       f"(L steps; trans {list(raw['trans'].shape)})")
        bad = ~np.isfinite(motion[k]).reshape(n, -1).all(axis=1)
        if bad.any():   # a NaN joint would place the body nowhere and pass as a sequence without collisions
            raise _refuse(MOTION_FILE, f"{k} holds NaN or infinite values at {int(bad.sum())} of {n} steps "
                                       f"(first: step {int(np.flatnonzero(bad)[0])})")
    if "fps" in raw:
        fps = _numbers(raw["fps"])
        if fps is None or fps.size != 1 or float(fps.ravel()[0]) != FPS:
            raise _refuse(MOTION_FILE, f"fps {_show(raw['fps'])}; the benchmark's windows are {FPS} steps at {FPS} fps")
    return motion


def _read_label(d: Path) -> np.ndarray | None:
    """The [10] int8 joint classes of a colliding sequence, None for [100] (no collision)."""
    raw = _load_npy(d, LABEL_FILE)
    values = _numbers(raw)
    if values is None:
        raise _refuse(LABEL_FILE, f"holds {raw.dtype} {_show(raw)}, expected joint class numbers ({_CLASSES})")
    values = values.ravel()
    if not len(values):
        raise _refuse(LABEL_FILE, f"is empty, expected joint class numbers ({_CLASSES})")
    bad = [x for x in values if not (x == OFFICIAL_NO_COLLISION or x in range(NUM_JOINTS))]
    if bad:
        raise _refuse(LABEL_FILE, f"class {_num(bad[0])} is not a joint class; valid: {_CLASSES}")
    if OFFICIAL_NO_COLLISION in values:
        if len(set(values.tolist())) > 1:
            raise _refuse(LABEL_FILE, f"mixes {OFFICIAL_NO_COLLISION} (no collision) with joint classes "
                                      f"{sorted({int(x) for x in values} - {OFFICIAL_NO_COLLISION})}")
        return None
    joints = np.zeros(NUM_JOINTS, np.int8)
    joints[values.astype(int)] = 1
    return joints


def _entries(d: Path, file: str) -> np.ndarray:
    """The (6,) per-view entries of col_coords.npy / col_spot_timesteps.npy."""
    arr = _load_npy(d, file)
    if arr.ndim == 0 or len(arr) != len(VIEWS):
        raise _refuse(file, f"holds an array of shape {list(arr.shape)} ({arr.dtype}), expected a "
                            f"({len(VIEWS)},) array, one entry per view ({', '.join(VIEWS)})")
    return arr


def _items(entry: Any) -> list[Any]:
    """The items a per-view entry lists; a scalar is one item."""
    try:
        return list(entry)
    except TypeError:
        return [entry]


def _read_spots(d: Path, steps: int) -> list[dict[int, np.ndarray]]:
    """Per view, step -> [K, 2] (x, y) image coordinates of the collision in that view's frame."""
    spot, coords = _entries(d, SPOT_FILE), _entries(d, COORDS_FILE)
    out = []
    for v, view in enumerate(VIEWS):
        listed = _numbers(spot[v])
        if listed is None or listed.ndim != 1:
            raise _refuse(SPOT_FILE, f"view {view} holds {_show(spot[v])}, expected a list of step numbers")
        bad = [s for s in listed if not (s == np.floor(s) and 0 <= s < steps)]
        if bad:
            raise _refuse(SPOT_FILE, f"view {view} lists step {_num(bad[0])}, outside the sequence's {steps} steps "
                                     f"(0..{steps - 1})")
        items = _items(coords[v])
        if len(items) != len(listed):
            raise _refuse(COORDS_FILE, f"view {view} holds {len(items)} coordinate entries, but {SPOT_FILE} "
                                       f"lists {len(listed)} steps for it")
        per: dict[int, np.ndarray] = {}
        for s, item in zip(listed.astype(int).tolist(), items):
            xy = _numbers(item)
            if xy is None or xy.ndim not in (1, 2) or xy.shape[-1] != 2 or not np.isfinite(xy).all():
                raise _refuse(COORDS_FILE, f"view {view}, step {s}: {_show(item)} is not (x, y) image coordinates "
                                           "(expected numbers of shape [2] or [K, 2])")
            per[s] = np.concatenate([per[s], xy.reshape(-1, 2)]) if s in per else xy.reshape(-1, 2)
        out.append(per)
    return out


def _check_no_spots(d: Path) -> None:
    """A sequence labelled 100: the README gives it no collision files; empty ones are tolerated."""
    for file in (SPOT_FILE, COORDS_FILE):
        if (d / file).exists():
            entries = _entries(d, file)
            full = [VIEWS[v] for v, e in enumerate(entries) if _items(e)]
            if full:
                raise _refuse(file, f"lists collision data for view {full[0]}, but {LABEL_FILE} says "
                                    f"{OFFICIAL_NO_COLLISION} (no collision)")


@dataclass
class _Extra:
    """What ``bench_extra.npz`` adds (our export only): poses, contact points, body."""

    pose_index: dict[int, int]
    cam_pos: np.ndarray
    cam_xmat: np.ndarray
    contact_points: np.ndarray
    body: dict[str, float]

    def poses(self, steps: list[int]) -> tuple[np.ndarray, np.ndarray]:
        absent = [s for s in steps if s not in self.pose_index]
        if absent:
            raise _refuse(EXTRA_FILE, f"has no camera pose for step {absent[0]}")
        idx = [self.pose_index[s] for s in steps]
        return self.cam_pos[idx].transpose(1, 0, 2), self.cam_xmat[idx].transpose(1, 0, 2, 3)


def _read_extra(d: Path) -> _Extra | None:
    if not (d / EXTRA_FILE).exists():
        return None
    try:
        with _open_npz(d, EXTRA_FILE) as z:
            e = _Extra(pose_index={int(s): i for i, s in enumerate(z["cam_steps"])}, cam_pos=z["cam_pos"],
                       cam_xmat=z["cam_xmat"], contact_points=z["contact_points"], body=json.loads(str(z["body"])))
    except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile) as err:
        raise _refuse(EXTRA_FILE, f"malformed ({str(err).splitlines()[0]})") from None
    n = len(e.pose_index)
    v = len(VIEWS)
    if e.cam_pos.shape != (n, v, 3) or e.cam_xmat.shape != (n, v, 3, 3) or e.contact_points.shape[1:] != (3,):
        raise _refuse(EXTRA_FILE, f"cam_pos {list(e.cam_pos.shape)} / cam_xmat {list(e.cam_xmat.shape)} / "
                                  f"contact_points {list(e.contact_points.shape)} do not fit {n} cam_steps")
    return e


def _norm(name: str) -> str:
    return re.sub(r"[\s\-]+", "_", name.strip().lower())


class _Frames:
    """One sequence's frame files, indexed by the step number in their names, read and resized on demand.

    Coordinates in col_coords.npy refer to a view's RGB frames, whose size is that of its
    lowest-step frame; every RGB frame read must have it.
    """

    def __init__(self, d: Path, size: int) -> None:
        self.d, self.size = d, size
        self.dirs = {kind: self._view_dirs(kind) for kind in (RGB_DIR, DEPTH_DIR)}
        self._index: dict[tuple[str, int], dict[int, Path]] = {}
        self._reference: dict[int, tuple[int, int]] = {}
        self.rgb_sizes: set[tuple[int, int]] = set()
        self.depth_sizes: set[tuple[int, int]] = set()

    def _view_dirs(self, kind: str) -> list[Path]:
        folder = self.d / kind
        if not folder.is_dir():
            raise _refuse(f"{kind}/", "missing folder")
        found = {p.name: p for p in folder.iterdir() if p.is_dir()}
        dirs = []
        for v, view in enumerate(VIEWS):
            hits = sorted(name for name in found if _norm(name) in (view, str(v)))
            if not hits:
                raise _refuse(f"{kind}/{view}/", f"missing view folder (found: {', '.join(sorted(found)) or 'none'}; "
                                                 f"expected {', '.join(VIEWS)}, or 0..5 in that order)")
            if len(hits) > 1:
                raise _refuse(f"{kind}/", f"folders {hits[0]} and {hits[1]} both name view {view}")
            dirs.append(found[hits[0]])
        return dirs

    def _rel(self, path: Path) -> str:
        return path.relative_to(self.d).as_posix()

    def _files(self, kind: str, v: int) -> dict[int, Path]:
        """step -> file of one view; the step is the last number in the file name."""
        if (kind, v) not in self._index:
            folder, suffixes = self.dirs[kind][v], RGB_SUFFIXES if kind == RGB_DIR else DEPTH_SUFFIXES
            index: dict[int, Path] = {}
            for p in sorted(folder.iterdir()):
                digits = re.findall(r"\d+", p.stem)
                if p.suffix.lower() not in suffixes or not digits or not p.is_file():
                    continue
                step = int(digits[-1])
                if step in index:
                    raise _refuse(self._rel(folder), f"{index[step].name} and {p.name} both hold step {step}")
                index[step] = p
            self._index[kind, v] = index
        return self._index[kind, v]

    def _path(self, kind: str, v: int, step: int) -> Path:
        files = self._files(kind, v)
        if step not in files:
            held = f", steps {min(files)}..{max(files)}" if files else ""
            raise _refuse(self._rel(self.dirs[kind][v]), f"no frame for step {step} ({len(files)} frames{held}; "
                                                         "file names carry the 0-based step number)")
        return files[step]

    def _decode_rgb(self, path: Path) -> np.ndarray:
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise _refuse(self._rel(path), "unreadable image")
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] not in (3, 4):
            raise _refuse(self._rel(path), f"must be an 8-bit RGB image, got {img.dtype} {list(img.shape)}")
        return img[..., 2::-1]  # BGR(A) -> RGB

    def reference(self, v: int) -> tuple[int, int]:
        """(height, width) of view ``v``'s RGB frames."""
        if v not in self._reference:
            files = self._files(RGB_DIR, v)
            if not files:
                raise _refuse(self._rel(self.dirs[RGB_DIR][v]),
                              "holds no frames (expected .png or .jpg files named by step)")
            self._reference[v] = self._decode_rgb(files[min(files)]).shape[:2]
        return self._reference[v]

    def rgb(self, v: int, step: int) -> np.ndarray:
        path = self._path(RGB_DIR, v, step)
        img = self._decode_rgb(path)
        if img.shape[:2] != self.reference(v):
            (h, w), (rh, rw) = img.shape[:2], self.reference(v)
            raise _refuse(self._rel(path), f"is {w}x{h}, the view's other frames are {rw}x{rh}")
        self.rgb_sizes.add(img.shape[:2])
        return self._fit(img, cv2.INTER_AREA)

    def depth(self, v: int, step: int) -> np.ndarray:
        """Metres: 16-bit PNGs are millimetres, .npy files float metres."""
        path = self._path(DEPTH_DIR, v, step)
        if path.suffix.lower() == ".npy":
            try:
                img = np.load(path, allow_pickle=False)
            except (ValueError, OSError, EOFError) as e:
                raise _refuse(self._rel(path), f"not a readable .npy file ({str(e).splitlines()[0]})") from None
            if img.ndim != 2 or img.dtype.kind != "f":
                raise _refuse(self._rel(path),
                              f"must be a 2-D float array of metres, got {img.dtype} {list(img.shape)}")
            metres = img.astype(np.float64)
        else:
            img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise _refuse(self._rel(path), "unreadable image")
            if img.dtype != np.uint16 or img.ndim != 2:
                raise _refuse(self._rel(path), f"must be a 16-bit single-channel PNG of millimetres, got {img.dtype} "
                                               f"{list(img.shape)} (8-bit depth has no known unit)")
            metres = img.astype(np.float64) / fmt.DEPTH_SCALE
        if np.isnan(metres).any() or (metres < 0).any():
            raise _refuse(self._rel(path), "holds negative or NaN depth")
        self.depth_sizes.add(metres.shape)
        return self._fit(metres, cv2.INTER_NEAREST)  # nearest: no depth blended across an edge

    def _fit(self, img: np.ndarray, interpolation: int) -> np.ndarray:
        if img.shape[:2] == (self.size, self.size):
            return np.ascontiguousarray(img)
        return cv2.resize(np.ascontiguousarray(img), (self.size, self.size), interpolation=interpolation)


def _check_inside(spots: list[dict[int, np.ndarray]], frames: _Frames) -> None:
    for v, per in enumerate(spots):
        for s, xy in per.items():
            h, w = frames.reference(v)
            out = xy[(xy[:, 0] < 0) | (xy[:, 0] >= w) | (xy[:, 1] < 0) | (xy[:, 1] >= h)]
            if len(out):
                raise _refuse(COORDS_FILE, f"view {VIEWS[v]}, step {s}: (x {_num(out[0, 0])}, y {_num(out[0, 1])}) "
                                           f"lies outside the {w}x{h} image (x 0..{w - 1}, y 0..{h - 1}; read as x, y)")


def _map_pixels(spots: list[dict[int, np.ndarray]], steps: list[int], frames: _Frames) -> tuple[np.ndarray, int]:
    """[M, 4] (view, frame, y, x) rows of one positive window at the stored size, and how many
    (view, step) entries they use; per view and frame sorted, as the simulator writes them."""
    rows, used, size = [np.zeros((0, 4), np.int64)], 0, frames.size
    for v, per in enumerate(spots):
        for f, s in enumerate(steps):
            if s not in per:
                continue
            h, w = frames.reference(v)
            used += 1
            xy = per[s]
            y = np.minimum(np.floor(xy[:, 1] * size / h), size - 1)
            x = np.minimum(np.floor(xy[:, 0] * size / w), size - 1)
            px = np.unique(np.stack([y, x], axis=1).astype(np.int64), axis=0).reshape(-1, 2)
            rows.append(np.column_stack([np.full((len(px), 2), (v, f)), px]))
    return np.concatenate(rows).astype(np.int32), used


@dataclass
class _SequenceRead:
    """One imported sequence and what the summary reports about it."""

    record: SequenceRecord
    rgb_sizes: set[tuple[int, int]]
    depth_sizes: set[tuple[int, int]]
    spots: int
    spots_used: int
    depth_median_m: float | None


def read_sequence(d: Path, scene_id: str, sequence_id: str, size: int) -> _SequenceRead:
    """Read one release sequence folder at ``size`` px; a BenchmarkError names the file and bad value."""
    motion = _read_motion(d)
    steps = len(motion["trans"])
    joints = _read_label(d)
    if joints is None:
        _check_no_spots(d)
        spots: list[dict[int, np.ndarray]] = [{} for _ in VIEWS]
    else:
        absent = [f for f in (COORDS_FILE, SPOT_FILE) if not (d / f).exists()]
        if absent:
            raise _refuse(absent[0], f"missing, though {LABEL_FILE} holds joint classes "
                                     f"{np.flatnonzero(joints).tolist()} (the README gives colliding sequences "
                                     f"{COORDS_FILE} and {SPOT_FILE})")
        spots = _read_spots(d, steps)
    extra = _read_extra(d)
    frames = _Frames(d, size)
    _check_inside(spots, frames)
    collision = None if joints is None else steps - 1  # the release's sequences end at their collision
    wins, used, depths = [], 0, []
    v_t = (len(VIEWS), len(INPUT_FRAMES))
    no_poses = np.full((*v_t, 3), np.nan), np.full((*v_t, 3, 3), np.nan)  # the release has no camera poses
    for k, (start, col) in enumerate(window_starts(steps, collision)):
        at = [start + o for o in INPUT_FRAMES]
        rgb = np.stack([np.stack([frames.rgb(v, s) for s in at]) for v in range(len(VIEWS))])
        depth = np.stack([np.stack([frames.depth(v, s) for s in at]) for v in range(len(VIEWS))])
        depths.append(float(np.median(depth[..., ::4, ::4])))  # for the unit check: a sample is enough
        pixels, n_used = _map_pixels(spots, at, frames) if col else (np.zeros((0, 4), np.int32), 0)
        used += n_used
        cam_pos, cam_xmat = extra.poses(at) if extra else no_poses
        wins.append(WindowRecord(window_index=k, start_step=start, col=col,
                                 joint=joints.copy() if col else np.zeros(NUM_JOINTS, np.int8), rgb=rgb,
                                 depth=depth.astype(np.float32), cam_pos=cam_pos, cam_xmat=cam_xmat, map_pixels=pixels))
    record = SequenceRecord(
        scene_id=scene_id, sequence_id=sequence_id, num_steps=steps, collision_step=collision,
        collision_joints=np.zeros(NUM_JOINTS, np.int8) if joints is None else joints,
        contact_points=extra.contact_points if extra else np.zeros((0, 3)), trans=motion["trans"],
        root_orient=motion["root_orient"], joints=motion["joints"], body=extra.body if extra else {}, windows=wins)
    return _SequenceRead(record=record, rgb_sizes=frames.rgb_sizes, depth_sizes=frames.depth_sizes,
                         spots=sum(len(p) for p in spots), spots_used=used,
                         depth_median_m=float(np.median(depths)) if depths else None)


# ----------------------------------------------------------------------------- import driver

def _read_plan(scene: Path) -> ScenePlan:
    """The exported plan when present (its id follows the folder), else an empty one."""
    if (scene / PLAN_FILE).exists():
        plan = read_json(scene / PLAN_FILE, what="scene plan")
        try:
            return dataclasses.replace(fmt.plan_from_json(plan), scene_id=scene.name)
        except (KeyError, TypeError, ValueError) as e:
            raise BenchmarkError(f"official layout: malformed {scene / PLAN_FILE} ({type(e).__name__} {e})") from None
    return ScenePlan(scene_id=scene.name, rooms=[], items=[], floor_mask=np.zeros((1, 1), bool),
                     floor_origin=np.zeros(2), floor_resolution=1.0)


def _list_release(src: Path) -> list[tuple[str, list[str]]]:
    """(scene, sorted sequence folder names) for every scene folder of ``src``."""
    if not src.is_dir():
        raise BenchmarkError(f"official layout: folder not found: {src}")
    if next(src.glob(f"*/*/{MOTION_FILE}"), None) is None:   # probed lazily: a release has thousands
        hint = ""
        if (src / MOTION_FILE).exists():
            hint = f"; {src} is a sequence folder"
        elif next(src.glob(f"*/{MOTION_FILE}"), None):
            hint = f"; {src} is a scene folder"
        elif deeper := next(src.glob(f"*/*/*/{MOTION_FILE}"), None):
            hint = f"; did you mean {deeper.parents[2]}?"
        raise BenchmarkError(f"official layout: no <scene>/<sequence>/{MOTION_FILE} in {src} (pass the folder that "
                             f"holds the scene folders, e.g. copilot_dataset/){hint}")

    def subdirs(p: Path) -> list[str]:
        return sorted(c.name for c in p.iterdir() if c.is_dir() and not _SKIPPED.match(c.name))

    return [(s, subdirs(src / s)) for s in subdirs(src)]


@dataclass(frozen=True)
class Refusal:
    """One sequence (or scene) not imported, and why, in one line."""

    where: str   # "<scene>/<sequence>" as in the release folder
    reason: str  # "<file>: <problem naming the bad value>"

    def __str__(self) -> str:
        return f"{self.where}: {self.reason}"


@dataclass(kw_only=True)
class ImportSummary:
    """What an import read and refused; printed at the end and kept in dataset.json."""

    path: Path
    scenes: int
    sequences: int
    read: int
    windows: int
    positive: int
    map_pixels: int
    image_size: int
    rgb_sizes: list[list[int]]
    depth_sizes: list[list[int]]
    spots: int
    spots_used: int
    depth_median_m: float | None
    refused: list[Refusal] = field(default_factory=list)
    split: Path | None = None

    def lines(self) -> list[str]:
        sizes = ", ".join(f"{w}x{h}" for h, w in self.rgb_sizes) or "none"
        out = [f"read {self.read} of {self.sequences} sequences in {self.scenes} scenes: {self.windows} windows "
               f"({self.positive} positive), {self.map_pixels} map pixels",
               f"frames {sizes}, stored at {self.image_size}x{self.image_size}; col_spot_timesteps entries "
               f"{self.spots}, of which {self.spots_used} on an input frame of a positive window",
               f"split: {self.split}" if self.split else "split: none written (a split needs at least 2 scenes)"]
        if self.depth_median_m is not None:
            note = "" if 0.2 <= self.depth_median_m <= 20 else " (implausible for rooms: PNG depth is read as mm)"
            out.append(f"depth median {self.depth_median_m:.2f} m{note}")
        if self.refused:
            out.append(f"refused {len(self.refused)}:")
            out.extend(f"  {r}" for r in self.refused)
        return out


def _sequence_ids(scenes: list[tuple[str, list[str]]]) -> dict[tuple[str, str], str]:
    """Folder names as ids; a name found in two scenes gets its scene as prefix in both."""
    count = Counter(seq for _, seqs in scenes for seq in seqs)
    return {(s, q): q if count[q] == 1 else f"{s}_{q}" for s, seqs in scenes for q in seqs}


def _start_or_resume(out_dir: Path, cfg: dict[str, Any]) -> None:
    """Start an import in a new or empty folder, or resume the unfinished one it holds; a folder
    holding anything else is refused, so the import never writes over or deletes files it did not make."""
    path = out_dir / GENERATOR_FILE
    if not path.exists() and out_dir.is_dir() and any(out_dir.iterdir()):
        first = sorted(p.name for p in out_dir.iterdir())[0]
        raise BenchmarkError(f"import target {out_dir} is not empty (it holds {first!r} and is no unfinished import); "
                             "choose another name or empty it")
    if path.exists():
        stored = read_json(path, what="import config")
        if stored != cfg:
            keys = ", ".join(sorted(k for k in set(stored) | set(cfg) if stored.get(k) != cfg.get(k)))
            raise BenchmarkError(f"import into {out_dir} was started with other settings (differs in {keys}); "
                                 "delete it or choose another name")
    else:
        out_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path, cfg, indent=1, sort_keys=False)


def import_official(src: Path, out_dir: Path, *, name: str, image_size: int, progress: bool = True) -> ImportSummary:
    """Read a release folder into a native dataset at ``out_dir``, frames resized to ``image_size``.

    Resumable: each sequence is written to its own part folder, and a rerun skips finished ones.
    With two or more scenes the dataset gets its split (``<out_dir>/<name>.v1.json``), so
    ``copilot-bench run data=<name>`` works right away.
    """
    check_name("name", name)
    if name in tier_names():
        raise BenchmarkError(f"import name {name!r} is a shipped synth tier; choose another "
                             f"(taken: {', '.join(tier_names())})")
    if isinstance(image_size, bool) or not isinstance(image_size, int) or image_size < 1:
        raise BenchmarkError(f"import image size must be a positive integer, got {image_size!r}")
    src, out_dir = Path(src), Path(out_dir)
    if (out_dir / fmt.META_FILE).exists():
        raise BenchmarkError(f"import target {out_dir} already holds a dataset; delete it or choose another name")
    scenes = _list_release(src)
    ids = _sequence_ids(scenes)
    listing = "\n".join(f"{s}/{q}" for s, seqs in scenes for q in seqs)
    cfg: dict[str, Any] = {"kind": "official", "name": name, "source": str(src.resolve()), "image_size": image_size,
                           "listing_sha256": hashlib.sha256(listing.encode()).hexdigest()}
    _start_or_resume(out_dir, cfg)
    parts = out_dir / PARTS_DIR
    parts.mkdir(exist_ok=True)
    logs, dirs = [], []
    bar = tqdm(total=len(ids), desc=f"import {name}", unit="sequence", disable=not progress)
    for i, (scene, seqs) in enumerate(scenes):
        plan = None
        for j, seq in enumerate(seqs):
            part = parts / f"{i:05d}_{j:06d}"
            log_path = part.with_suffix(".json")
            # A refused sequence is read again on every run: its source may have been fixed since.
            if not log_path.exists() or read_json(log_path, what="import log")["refused"] is not None:
                plan = plan or _read_plan(src / scene)
                log = _import_one(src / scene / seq, part, scene, ids[(scene, seq)], image_size, plan)
                atomic_write_json(log_path, log, indent=None, sort_keys=True)
            logs.append(read_json(log_path, what="import log"))
            if logs[-1]["refused"] is None:
                dirs.append(part)
            bar.update()
    bar.close()
    refused = [Refusal(f"{scene}/", f"no sequence folders (expected {scene}/<sequence>/{MOTION_FILE})")
               for scene, seqs in scenes if not seqs]
    refused += [Refusal(log["where"], log["refused"]) for log in logs if log["refused"] is not None]
    read = [log for log in logs if log["refused"] is None]
    if not sum(log["windows"] for log in read):
        first = f"; first refusal: {refused[0]}" if refused else ""
        raise BenchmarkError(f"official layout: nothing to import from {src}: {len(read)} of {len(logs)} sequences "
                             f"read, with no 30-step window among them{first}")
    medians = [log["depth_median_m"] for log in read if log["depth_median_m"] is not None]
    summary = ImportSummary(
        path=out_dir, scenes=len({log["where"].split("/")[0] for log in read}), sequences=len(logs), read=len(read),
        windows=sum(log["windows"] for log in read), positive=sum(log["positive"] for log in read),
        map_pixels=sum(log["map_pixels"] for log in read), image_size=image_size,
        rgb_sizes=sorted({tuple(s) for log in read for s in log["rgb_sizes"]}),
        depth_sizes=sorted({tuple(s) for log in read for s in log["depth_sizes"]}),
        spots=sum(log["spots"] for log in read), spots_used=sum(log["spots_used"] for log in read),
        depth_median_m=float(np.median(medians)) if medians else None, refused=refused)
    generator = {**cfg, "sequences": summary.sequences, "read": summary.read,
                 "source_image_sizes": {"rgb": [list(s) for s in summary.rgb_sizes],
                                        "depth": [list(s) for s in summary.depth_sizes]},
                 "depth_png_unit": "millimetres", "refused": [str(r) for r in refused]}
    fmt.assemble(out_dir, dirs, name=name, generator=generator, seed=0)
    shutil.rmtree(parts)
    (out_dir / GENERATOR_FILE).unlink()
    dataset = fmt.open_dataset(out_dir)
    if dataset.sequences["scene_id"].nunique() >= 2:
        summary.split = write_split(dataset, folder=out_dir)
    if progress:
        print(format_statistics(dataset.meta["statistics"], title=f"{name}: {dataset.meta['counts']}"))
        print("\n".join(summary.lines()))
    return summary


def _import_one(d: Path, part: Path, scene: str, sequence_id: str, size: int, plan: ScenePlan) -> dict[str, Any]:
    """Read one sequence into its part folder; the log says what was read, or why it was refused."""
    where = f"{scene}/{d.name}"
    try:
        got = read_sequence(d, scene, sequence_id, size)
    except BenchmarkError as e:
        return {"where": where, "refused": str(e)}
    fmt.write_scene(SceneResult(plan=plan, sequences=[got.record]), part)
    wins = got.record.windows
    return {"where": where, "refused": None, "windows": len(wins), "positive": sum(w.col for w in wins),
            "map_pixels": sum(len(w.map_pixels) for w in wins), "rgb_sizes": sorted(got.rgb_sizes),
            "depth_sizes": sorted(got.depth_sizes), "spots": got.spots, "spots_used": got.spots_used,
            "depth_median_m": got.depth_median_m}
