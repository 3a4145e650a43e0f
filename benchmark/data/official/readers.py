"""Read one release sequence folder: every file checked, each bad value refused in one line naming it."""
from __future__ import annotations

import io
import json
import numbers
import pickle
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmark.constants import FPS, INPUT_FRAMES, NUM_JOINTS, OFFICIAL_NO_COLLISION, SMPL22, VIEWS
from benchmark.data import format as fmt
from benchmark.data.official.layout import (
    CLASSES,
    COORDS_FILE,
    DEPTH_DIR,
    DEPTH_SUFFIXES,
    EXTRA_FILE,
    LABEL_FILE,
    MOTION_FILE,
    MOTION_KEYS,
    RGB_DIR,
    RGB_SUFFIXES,
    SPOT_FILE,
    num,
    refusal,
    show,
)
from benchmark.sim.label import windows as window_starts
from benchmark.sim.record import SequenceRecord, WindowRecord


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
        raise refusal(file, "missing") from None
    except (ValueError, OSError, EOFError) as e:
        raise refusal(file, f"not a readable .npy file ({str(e).splitlines()[0]})") from None
    try:
        arr = _PlainUnpickler(io.BytesIO(raw)).load()
    except Exception as e:  # unpickling raises many unrelated types for damaged or foreign data
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise refusal(file, f"unreadable object array: {why}") from None
    if not isinstance(arr, np.ndarray):
        raise refusal(file, f"holds a pickled {type(arr).__name__}, not an array")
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
        raise refusal(file, "missing")
    if not zipfile.is_zipfile(path):
        raise refusal(file, "not an .npz archive" + (" (it holds one .npy array)" if path.read_bytes()[:6] ==
                                                     b"\x93NUMPY" else ""))
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        raise refusal(file, f"not a readable .npz archive ({str(e).splitlines()[0]})") from None


def _read_motion(d: Path) -> dict[str, np.ndarray]:
    """trans [L, 3], root_orient [L, 3], joints [L, 22, 3] of a HuMoR file; other keys are not read
    (HuMoR stores some as pickled None, which need not be unpickled)."""
    with _open_npz(d, MOTION_FILE) as z:
        missing = [k for k in MOTION_KEYS if k not in z.files]
        if missing:
            raise refusal(MOTION_FILE, f"lacks HuMoR key(s) {', '.join(missing)} "
                                       f"(it has: {', '.join(sorted(z.files))})")
        try:
            raw = {k: z[k] for k in (*MOTION_KEYS, "fps") if k in z.files}
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
            raise refusal(MOTION_FILE, f"unreadable entry ({str(e).splitlines()[0]})") from None
    motion = {k: _numbers(raw[k]) for k in MOTION_KEYS}
    n = len(raw["trans"]) if raw["trans"].ndim else 0
    for k, shape in zip(MOTION_KEYS, ((n, 3), (n, 3), (n, len(SMPL22), 3))):
        if motion[k] is None or motion[k].shape != shape or n == 0:
            raise refusal(MOTION_FILE, f"{k} is {raw[k].dtype} {list(raw[k].shape)}, expected numbers of shape "
                                       f"[L, {', '.join(map(str, shape[1:]))}] "
                                       f"(L steps; trans {list(raw['trans'].shape)})")
        bad = ~np.isfinite(motion[k]).reshape(n, -1).all(axis=1)
        if bad.any():   # a NaN joint would place the body nowhere and pass as a sequence without collisions
            raise refusal(MOTION_FILE, f"{k} holds NaN or infinite values at {int(bad.sum())} of {n} steps "
                                       f"(first: step {int(np.flatnonzero(bad)[0])})")
    if "fps" in raw:
        fps = _numbers(raw["fps"])
        if fps is None or fps.size != 1 or float(fps.ravel()[0]) != FPS:
            raise refusal(MOTION_FILE, f"fps {show(raw['fps'])}; the benchmark's windows are {FPS} steps at {FPS} fps")
    return motion


def _read_label(d: Path) -> np.ndarray | None:
    """The [10] int8 joint classes of a colliding sequence, None for [100] (no collision)."""
    raw = _load_npy(d, LABEL_FILE)
    values = _numbers(raw)
    if values is None:
        raise refusal(LABEL_FILE, f"holds {raw.dtype} {show(raw)}, expected joint class numbers ({CLASSES})")
    values = values.ravel()
    if not len(values):
        raise refusal(LABEL_FILE, f"is empty, expected joint class numbers ({CLASSES})")
    bad = [x for x in values if not (x == OFFICIAL_NO_COLLISION or x in range(NUM_JOINTS))]
    if bad:
        raise refusal(LABEL_FILE, f"class {num(bad[0])} is not a joint class; valid: {CLASSES}")
    if OFFICIAL_NO_COLLISION in values:
        if len(set(values.tolist())) > 1:
            raise refusal(LABEL_FILE, f"mixes {OFFICIAL_NO_COLLISION} (no collision) with joint classes "
                                      f"{sorted({int(x) for x in values} - {OFFICIAL_NO_COLLISION})}")
        return None
    joints = np.zeros(NUM_JOINTS, np.int8)
    joints[values.astype(int)] = 1
    return joints


def _entries(d: Path, file: str) -> np.ndarray:
    """The (6,) per-view entries of col_coords.npy / col_spot_timesteps.npy."""
    arr = _load_npy(d, file)
    if arr.ndim == 0 or len(arr) != len(VIEWS):
        raise refusal(file, f"holds an array of shape {list(arr.shape)} ({arr.dtype}), expected a "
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
            raise refusal(SPOT_FILE, f"view {view} holds {show(spot[v])}, expected a list of step numbers")
        bad = [s for s in listed if not (s == np.floor(s) and 0 <= s < steps)]
        if bad:
            raise refusal(SPOT_FILE, f"view {view} lists step {num(bad[0])}, outside the sequence's {steps} steps "
                                     f"(0..{steps - 1})")
        items = _items(coords[v])
        if len(items) != len(listed):
            raise refusal(COORDS_FILE, f"view {view} holds {len(items)} coordinate entries, but {SPOT_FILE} "
                                       f"lists {len(listed)} steps for it")
        per: dict[int, np.ndarray] = {}
        for s, item in zip(listed.astype(int).tolist(), items):
            xy = _numbers(item)
            if xy is None or xy.ndim not in (1, 2) or xy.shape[-1] != 2 or not np.isfinite(xy).all():
                raise refusal(COORDS_FILE, f"view {view}, step {s}: {show(item)} is not (x, y) image coordinates "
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
                raise refusal(file, f"lists collision data for view {full[0]}, but {LABEL_FILE} says "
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
            raise refusal(EXTRA_FILE, f"has no camera pose for step {absent[0]}")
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
        raise refusal(EXTRA_FILE, f"malformed ({str(err).splitlines()[0]})") from None
    n = len(e.pose_index)
    v = len(VIEWS)
    if e.cam_pos.shape != (n, v, 3) or e.cam_xmat.shape != (n, v, 3, 3) or e.contact_points.shape[1:] != (3,):
        raise refusal(EXTRA_FILE, f"cam_pos {list(e.cam_pos.shape)} / cam_xmat {list(e.cam_xmat.shape)} / "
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
            raise refusal(f"{kind}/", "missing folder")
        found = {p.name: p for p in folder.iterdir() if p.is_dir()}
        dirs = []
        for v, view in enumerate(VIEWS):
            hits = sorted(name for name in found if _norm(name) in (view, str(v)))
            if not hits:
                raise refusal(f"{kind}/{view}/", f"missing view folder (found: {', '.join(sorted(found)) or 'none'}; "
                                                 f"expected {', '.join(VIEWS)}, or 0..5 in that order)")
            if len(hits) > 1:
                raise refusal(f"{kind}/", f"folders {hits[0]} and {hits[1]} both name view {view}")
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
                    raise refusal(self._rel(folder), f"{index[step].name} and {p.name} both hold step {step}")
                index[step] = p
            self._index[kind, v] = index
        return self._index[kind, v]

    def _path(self, kind: str, v: int, step: int) -> Path:
        files = self._files(kind, v)
        if step not in files:
            held = f", steps {min(files)}..{max(files)}" if files else ""
            raise refusal(self._rel(self.dirs[kind][v]), f"no frame for step {step} ({len(files)} frames{held}; "
                                                         "file names carry the 0-based step number)")
        return files[step]

    def _decode_rgb(self, path: Path) -> np.ndarray:
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise refusal(self._rel(path), "unreadable image")
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] not in (3, 4):
            raise refusal(self._rel(path), f"must be an 8-bit RGB image, got {img.dtype} {list(img.shape)}")
        return img[..., 2::-1]  # BGR(A) -> RGB

    def reference(self, v: int) -> tuple[int, int]:
        """(height, width) of view ``v``'s RGB frames."""
        if v not in self._reference:
            files = self._files(RGB_DIR, v)
            if not files:
                raise refusal(self._rel(self.dirs[RGB_DIR][v]),
                              "holds no frames (expected .png or .jpg files named by step)")
            self._reference[v] = self._decode_rgb(files[min(files)]).shape[:2]
        return self._reference[v]

    def rgb(self, v: int, step: int) -> np.ndarray:
        path = self._path(RGB_DIR, v, step)
        img = self._decode_rgb(path)
        if img.shape[:2] != self.reference(v):
            (h, w), (rh, rw) = img.shape[:2], self.reference(v)
            raise refusal(self._rel(path), f"is {w}x{h}, the view's other frames are {rw}x{rh}")
        self.rgb_sizes.add(img.shape[:2])
        return self._fit(img, cv2.INTER_AREA)

    def depth(self, v: int, step: int) -> np.ndarray:
        """Metres: 16-bit PNGs are millimetres, .npy files float metres."""
        path = self._path(DEPTH_DIR, v, step)
        if path.suffix.lower() == ".npy":
            try:
                img = np.load(path, allow_pickle=False)
            except (ValueError, OSError, EOFError) as e:
                raise refusal(self._rel(path), f"not a readable .npy file ({str(e).splitlines()[0]})") from None
            if img.ndim != 2 or img.dtype.kind != "f":
                raise refusal(self._rel(path),
                              f"must be a 2-D float array of metres, got {img.dtype} {list(img.shape)}")
            metres = img.astype(np.float64)
        else:
            img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise refusal(self._rel(path), "unreadable image")
            if img.dtype != np.uint16 or img.ndim != 2:
                raise refusal(self._rel(path), f"must be a 16-bit single-channel PNG of millimetres, got {img.dtype} "
                                               f"{list(img.shape)} (8-bit depth has no known unit)")
            metres = img.astype(np.float64) / fmt.DEPTH_SCALE
        if np.isnan(metres).any() or (metres < 0).any():
            raise refusal(self._rel(path), "holds negative or NaN depth")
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
                raise refusal(COORDS_FILE, f"view {VIEWS[v]}, step {s}: (x {num(out[0, 0])}, y {num(out[0, 1])}) "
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
            raise refusal(absent[0], f"missing, though {LABEL_FILE} holds joint classes "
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
