"""Import a release folder into a native dataset: sequence by sequence, resumable, refusals kept."""
from __future__ import annotations

import dataclasses
import hashlib
import shutil
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from benchmark.atomic import atomic_write_json, read_json
from benchmark.data import format as fmt
from benchmark.data.generate import GENERATOR_FILE
from benchmark.data.official.layout import MOTION_FILE, PARTS_DIR, PLAN_FILE, SKIPPED
from benchmark.data.official.readers import read_sequence
from benchmark.data.paths import tier_names
from benchmark.data.splits import write_split
from benchmark.data.stats import format_statistics
from benchmark.errors import BenchmarkError
from benchmark.names import check_name
from benchmark.sim.record import ScenePlan, SceneResult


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
        return sorted(c.name for c in p.iterdir() if c.is_dir() and not SKIPPED.match(c.name))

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
