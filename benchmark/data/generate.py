"""The generation driver: per-scene parallel, resumable, shardable, deterministic from the seed.

Each scene is simulated and written to ``<out>/scenes/scene_NNNN.tmp/`` and renamed when
complete, so a killed run resumes by skipping existing scene folders. ``merge_shards`` turns the
finished scene folders into the dataset files (``dataset.json`` last) and removes them.
"""
from __future__ import annotations

import dataclasses
import json
import multiprocessing as mp
import shutil
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from tqdm import tqdm

from benchmark.atomic import atomic_write_json, read_json
from benchmark.data import format as fmt
from benchmark.data.paths import load_tier_config
from benchmark.errors import BenchmarkError
from benchmark.locking import dataset_lock_file, folder_lock

GENERATOR_FILE = "generator.json"
Simulate = Callable[[Any, int], Any]
#: Scenes this run finishes (at least one per worker) before ``generate`` says how long the rest will take.
ETA_AFTER_SCENES = 3


def scene_dir_name(index: int) -> str:
    return f"scene_{index:04d}"


def config_to_dict(config: Any) -> dict[str, Any]:
    """A JSON-safe dict of a dataclass generator config, stored in dataset.json."""
    return json.loads(json.dumps(dataclasses.asdict(config), default=list))


def _default_simulate() -> Simulate:
    """The real simulator, imported late (in each worker): importing it selects the headless GL
    backend before mujoco loads (``benchmark.sim.gl.import_mujoco``)."""
    from benchmark.sim.simulate import simulate_scene
    return simulate_scene


def _build_scene(args: tuple[Any, int, str, Simulate | None]) -> tuple[int, float]:
    config, index, scenes_root, simulate = args
    sim = simulate or _default_simulate()
    t0 = time.perf_counter()
    result = sim(config, index)
    fmt.write_scene(result, Path(scenes_root) / scene_dir_name(index))
    return index, time.perf_counter() - t0


def _minutes(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min"


def expected_time_line(name: str, done: int, todo: int, elapsed: float) -> str:
    """The wait ahead, from the ``done`` of ``todo`` scenes this run finished in ``elapsed`` seconds
    (rough: scenes differ in how many windows they render)."""
    left = elapsed / done * (todo - done)
    return (f"{name}: {done} of {todo} scenes took {_minutes(elapsed)}; expected total about "
            f"{_minutes(elapsed + left)}, about {_minutes(left)} remaining")


def _check_same_generator(stored: dict[str, Any] | None, config: dict[str, Any], *, problem: str,
                          advice: str) -> None:
    """Refuse a folder whose recorded generator config is not ``config``, naming the keys that
    differ (a key missing on one side counts): resuming or reusing it would mix two datasets."""
    if stored != config:
        stored = stored or {}
        keys = ", ".join(sorted(k for k in set(stored) | set(config) if stored.get(k) != config.get(k)))
        raise BenchmarkError(f"{problem} (differs in {keys}); {advice}")


def _start_or_resume(out_dir: Path, config: dict[str, Any]) -> None:
    """Record ``config`` in a new generation folder, or check it against the one it was started with."""
    path = out_dir / GENERATOR_FILE
    if path.exists():
        _check_same_generator(read_json(path, what="generator config"), config,
                              problem=f"{out_dir} was started with a different generator config",
                              advice="use another folder or delete it")
    else:
        out_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path, config, indent=1, sort_keys=False)


def generate_dataset(config: Any, out_dir: Path, *, workers: int = 1, shard: tuple[int, int] | None = None,
                     progress: bool = True, simulate: Simulate | None = None) -> Path:
    """Simulate the scenes of ``config`` (those with index % n == k for ``shard=(k, n)``) into ``out_dir``.

    Without a shard the dataset is assembled at the end; with one, call ``merge_shards`` once every
    shard is done. ``simulate`` replaces ``benchmark.sim.simulate.simulate_scene`` (it must be picklable).
    """
    out_dir = Path(out_dir)
    cfg = config_to_dict(config)
    if _finished(out_dir, cfg):
        return out_dir
    if workers < 1:
        raise BenchmarkError(f"workers must be >= 1, got {workers}")
    if shard is None:
        with folder_lock(out_dir, what="dataset folder", lock_file=dataset_lock_file(out_dir)):
            return _generate(config, cfg, out_dir, workers=workers, shard=None, progress=progress, simulate=simulate)
    k, n = shard
    if not (n >= 1 and 0 <= k < n):
        raise BenchmarkError(f"shard must be (k, n) with 0 <= k < n, got {shard}")
    # Shards share the folder (each writes only its own scenes): one process per shard, and none
    # while an unsharded generation or a merge holds the folder.
    with folder_lock(out_dir, what="dataset folder", shared=True, lock_file=dataset_lock_file(out_dir)), \
            folder_lock(out_dir, what=f"shard {k}/{n} of dataset folder",
                        lock_file=dataset_lock_file(out_dir, f".shard-{k}-of-{n}")):
        return _generate(config, cfg, out_dir, workers=workers, shard=shard, progress=progress, simulate=simulate)


def _finished(out_dir: Path, cfg: dict[str, Any]) -> bool:
    """True when ``out_dir`` holds a finished dataset of this generator config; another config is an error."""
    if not (out_dir / fmt.META_FILE).exists():
        return False
    _check_same_generator(read_json(out_dir / fmt.META_FILE, what="dataset file").get("generator"), cfg,
                          problem=f"{out_dir} already holds a dataset made with a different generator config",
                          advice="use another folder or delete it")
    return True


def _generate(config: Any, cfg: dict[str, Any], out_dir: Path, *, workers: int, shard: tuple[int, int] | None,
              progress: bool, simulate: Simulate | None) -> Path:
    if _finished(out_dir, cfg):  # another process finished it between the first check and the lock
        return out_dir
    _start_or_resume(out_dir, cfg)
    scenes_root = out_dir / "scenes"
    scenes_root.mkdir(exist_ok=True)
    indices = [i for i in range(int(config.num_scenes)) if shard is None or i % shard[1] == shard[0]]
    for i in indices:  # leftovers of a killed run; finished scene folders are never touched
        stale = scenes_root / (scene_dir_name(i) + ".tmp")
        if stale.exists():
            shutil.rmtree(stale)
    todo = [i for i in indices if not (scenes_root / scene_dir_name(i)).is_dir()]
    jobs = [(config, i, str(scenes_root), simulate) for i in todo]
    desc = f"simulate {cfg.get('name', '')}"
    bar = tqdm(total=len(indices), initial=len(indices) - len(todo), desc=desc, unit="scene", disable=not progress)
    t0, tell_after = time.perf_counter(), max(ETA_AFTER_SCENES, workers)

    def finished(done: int) -> None:
        bar.update()
        if progress and done == tell_after < len(jobs):
            bar.write(expected_time_line(desc, done, len(jobs), time.perf_counter() - t0))

    if workers == 1 or len(jobs) <= 1:
        for done, job in enumerate(jobs, 1):
            _build_scene(job)
            finished(done)
    else:
        # spawn: a fresh interpreter per worker, so each sets MUJOCO_GL before mujoco/EGL load.
        with mp.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
            for done, _ in enumerate(pool.imap_unordered(_build_scene, jobs), 1):
                finished(done)
    bar.close()
    if shard is not None:
        return out_dir
    return merge_shards(out_dir, progress=progress)


def merge_shards(out_dir: Path, *, progress: bool = True) -> Path:
    """Assemble the final dataset once every scene folder exists; otherwise name the missing ones."""
    out_dir = Path(out_dir)
    if (out_dir / fmt.META_FILE).exists():
        return out_dir
    with folder_lock(out_dir, what="dataset folder", lock_file=dataset_lock_file(out_dir)):
        return _merge(out_dir, progress=progress)


def _merge(out_dir: Path, *, progress: bool) -> Path:
    from benchmark.data.stats import format_statistics

    if (out_dir / fmt.META_FILE).exists():  # another process merged it between the first check and the lock
        return out_dir
    gen_path = out_dir / GENERATOR_FILE
    if not gen_path.exists():
        raise BenchmarkError(f"{out_dir} is not a generation folder: {gen_path} is missing")
    cfg = read_json(gen_path, what="generator config")
    scenes_root = out_dir / "scenes"
    dirs = [scenes_root / scene_dir_name(i) for i in range(int(cfg["num_scenes"]))]
    missing = [d.name for d in dirs if not d.is_dir()]
    if missing:
        shown = ", ".join(missing[:10]) + (f" and {len(missing) - 10} more" if len(missing) > 10 else "")
        raise BenchmarkError(f"cannot merge {out_dir}: {len(missing)} of {len(dirs)} scenes missing ({shown})")
    fmt.assemble(out_dir, dirs, name=str(cfg.get("name", out_dir.name)), generator=cfg,
                 seed=int(cfg.get("seed", 0)))
    shutil.rmtree(scenes_root)
    gen_path.unlink()
    if progress:
        meta = read_json(out_dir / fmt.META_FILE, what="dataset file")
        print(format_statistics(meta["statistics"], title=f"{meta['name']}: {meta['counts']}"))
    return out_dir


def ensure_dataset(tier: str, data_root: Path, *, workers: int, generator: Mapping[str, Any] | None = None,
                   expected: str | None = None) -> Path:
    """The tier's dataset folder: generated when missing (saying so, with ``expected``, the size and time
    its tier YAML records as measured), validated when present.

    ``generator`` is the composed ``data.generator`` of the command (so ``run data.generator.seed=5``
    is honoured, never silently replaced by the YAML); None reads the tier's YAML (scripts, tests)."""
    from benchmark.sim.config import SynthConfig

    config = SynthConfig.from_dict(dict(generator) if generator is not None else load_tier_config(tier)["generator"])
    out = Path(data_root) / tier
    if (out / fmt.META_FILE).exists():
        _check_same_generator(fmt.open_dataset(out).meta["generator"], config_to_dict(config),
                              problem=f"dataset {out} was made with a different generator config than "
                                      f"this command's data.generator (benchmark/conf/data/{tier}.yaml and overrides)",
                              advice="delete it to regenerate, or set paths.data to another folder")
        return out
    measured = f"; measured before: {expected}" if expected else ""
    print(f"dataset {tier} not found at {out}: generating it ({config.num_scenes} scenes, {workers} workers{measured})",
          flush=True)
    return generate_dataset(config, out, workers=workers)
