"""Versioned split files: sequence ids per subset, tied to one dataset.

A shipped tier's split is ``splits/<tier>.sim<N>.v<V>.json``: ``sim<N>`` is the simulator version
(``benchmark.sim.config.SIM_VERSION``) whose data it fits, ``v<V>`` the split version. A file
under the name used before the simulator version was part of it (``<tier>.v1.json``) is still
read. An imported dataset keeps its split beside its data as ``<name>.v<V>.json``.

Two versions (docs/spec.md §3), both read; a tier's YAML names the one ``make`` writes
(``split_version``, default 1):

- **v1**: ~20 % of scenes held out (``test_unseen_scenes``); the other scenes' sequences cut
  70/10/20 into ``train``, ``val`` and ``test_unseen_motions``, so val shares train's scenes.
- **v2**: ~20 % of scenes held out for the test, ~10 % more held out as ``val`` (whole scenes in
  no other subset), the rest's sequences cut 78/22 into ``train`` and ``test_unseen_motions``
  (v1's 70:20). Selection and every recipe decision then see scenes the model never trained on.

A split records the labels hash of the dataset it was made from, so applying it to any other
dataset (a changed generator, another tier) fails loudly instead of silently mixing subsets.

Make or refresh a split after (re)generating a tier::

    copilot-bench make-split data=synth_tiny [split_version=1|2] [paths.data=DIR]
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.atomic import atomic_write_bytes
from benchmark.constants import ALL_SUBSETS, SUBSETS
from benchmark.data.format import Dataset
from benchmark.data.paths import check_not_corpus, load_tier_config, tier_names
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.sim.config import SIM_VERSION

#: Split versions this code reads, newest first (a folder holding two: the newest is the split).
SPLIT_VERSIONS = (2, 1)
#: The version made where a tier names none (every tier before v2 existed).
SPLIT_VERSION = 1
DEFAULT_SEED = 0
UNSEEN_SCENE_SHARE = 0.2
#: v2: the share of scenes held out as whole-scene ``val``.
VAL_SCENE_SHARE = 0.1
#: Shares of the remaining scenes' sequences, per version.
SEQUENCE_SHARES = {1: {"train": 0.7, "val": 0.1, "test_unseen_motions": 0.2},
                   2: {"train": 0.78, "test_unseen_motions": 0.22}}


@dataclass(frozen=True, kw_only=True)
class Split:
    tier: str
    version: int
    dataset_name: str
    labels_sha256: str
    subsets: dict[str, list[str]]
    sha256: str  # of the file's bytes, recorded in run results
    path: Path
    #: v2: the whole scenes ``val`` is made of (in no other subset); empty for v1.
    val_scenes: tuple[str, ...] = ()

    def subset(self, name: str) -> list[str]:
        if name not in self.subsets:
            raise unknown_name("subset", name, self.subsets)
        return self.subsets[name]


def split_file_name(name: str, version: int = SPLIT_VERSION) -> str:
    """An imported dataset's own split file (beside its data); at v1 also the name shipped tiers had
    before their simulator version was part of it."""
    return f"{name}.v{version}.json"


def tier_split_file_name(tier: str, version: int = SPLIT_VERSION) -> str:
    """A shipped tier's split file: the simulator version of the data it fits, then the split version."""
    return f"{tier}.sim{SIM_VERSION}.v{version}.json"


def _check_version(version: int) -> int:
    if version not in SPLIT_VERSIONS:
        raise BenchmarkError(f"split version {version!r} is not one of {', '.join(map(str, sorted(SPLIT_VERSIONS)))}")
    return version


def _splits_dir() -> Path:
    """The shipped split folder; a source checkout whose editable install predates the
    ``benchmark.splits`` package mapping falls back to the repository's ``splits/``."""
    try:
        return Path(str(resources.files("benchmark.splits")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "splits"


def read_split(path: Path) -> Split:
    """Parse and check one split file (any location)."""
    try:
        raw = path.read_bytes()
        d = json.loads(raw)
        subsets = {k: [str(s) for s in d["subsets"][k]] for k in SUBSETS}
        subsets |= {k: [str(s) for s in d["subsets"][k]] for k in ALL_SUBSETS[len(SUBSETS):] if k in d["subsets"]}
        version = _check_version(int(d["version"]))
        split = Split(tier=str(d["tier"]), version=version, dataset_name=str(d["dataset"]),
                      labels_sha256=str(d["labels_sha256"]), subsets=subsets,
                      sha256=hashlib.sha256(raw).hexdigest(), path=path,
                      val_scenes=tuple(str(x) for x in d["val_scenes"]) if version >= 2 else ())
    except BenchmarkError as e:
        raise BenchmarkError(f"malformed split file {path}: {e}") from None
    except FileNotFoundError:
        raise BenchmarkError(f"split file missing: {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError) as e:
        raise BenchmarkError(f"malformed split file {path}: {type(e).__name__} {e}") from None
    seen: dict[str, str] = {}
    for name, ids in subsets.items():
        for s in ids:
            if s in seen:
                raise BenchmarkError(f"malformed split file {path}: sequence {s!r} in both {seen[s]} and {name}")
            seen[s] = name
    return split


def _is_shipped(path: Path) -> bool:
    return path.resolve().parent == _splits_dir().resolve()


def _shipped(tier: str) -> Path | None:
    """The shipped split file of ``tier``: the newest version by its current name, else by its name
    before it carried the simulator version; None when there is none."""
    folder = _splits_dir()
    names = [*(tier_split_file_name(tier, v) for v in SPLIT_VERSIONS), split_file_name(tier, 1)]
    return next((folder / n for n in names if (folder / n).exists()), None)


def _own(name: str, folder: Path) -> Path | None:
    """An imported dataset's split in its own folder, newest version first."""
    return next((folder / split_file_name(name, v) for v in SPLIT_VERSIONS
                 if (folder / split_file_name(name, v)).exists()), None)


def load_split(tier: str) -> Split:
    """The committed split of ``tier``; an unknown tier lists the tiers that have one."""
    path = _shipped(tier)
    if path is None:
        names = [p.name for p in _splits_dir().iterdir() if p.name.endswith(".json")]
        valid = {n.split(".")[0] for n in names
                 if any(n.endswith(f".sim{SIM_VERSION}.v{v}.json") for v in SPLIT_VERSIONS)}
        valid |= {n[: -len(".v1.json")] for n in names if n.endswith(".v1.json") and ".sim" not in n}
        raise unknown_name("split tier", tier, valid)
    return read_split(path)


def split_for_dataset(dataset: Dataset) -> Split:
    """The split of an opened dataset: the shipped file of a synth tier, else the dataset's own."""
    return find_split(dataset.name, Path(dataset.path))


def find_split(name: str, folder: Path) -> Split:
    """The split of dataset ``name`` in ``folder`` (which need not exist): the shipped file of a synth
    tier, else ``<folder>/<name>.v<V>.json`` (the newest version there).

    An imported (native) dataset carries its split in its own folder (``import-official`` writes it),
    because the shipped ``splits/`` folder is read-only package data.
    """
    shipped = _shipped(name)
    if shipped is not None:
        return read_split(shipped)
    own = _own(name, folder)
    if own is None:
        raise BenchmarkError(f"dataset {name!r} has no split: neither {folder / split_file_name(name)} nor a shipped "
                             f"split; make one with `copilot-bench make-split data={name}`")
    return read_split(own)


#: The one subset of ``whole_dataset_split``.
CORPUS_SUBSET = "all"


def whole_dataset_split(dataset: Dataset) -> Split:
    """Every sequence of ``dataset`` in one subset, ``all``: how a pretraining corpus is read. It has
    no split file because nothing in it is ever trained on by a benchmark run or evaluated."""
    ids = sorted(map(str, dataset.sequences["sequence_id"]))
    body = json.dumps({"dataset": dataset.name, "labels_sha256": dataset.labels_sha256,
                       "subsets": {CORPUS_SUBSET: ids}}, sort_keys=True).encode()
    return Split(tier=dataset.name, version=SPLIT_VERSION, dataset_name=dataset.name,
                 labels_sha256=dataset.labels_sha256, subsets={CORPUS_SUBSET: ids},
                 sha256=hashlib.sha256(body).hexdigest(), path=Path(dataset.path))


def check_split_matches(split: Split, dataset: Dataset) -> None:
    """Fail unless ``split`` was made from exactly this dataset's labels and still partitions its
    sequences as a split must (an edited file can keep the labels hash it records)."""
    if split.labels_sha256 != dataset.labels_sha256:
        raise BenchmarkError(
            f"split {split.path.name} (made for dataset {split.dataset_name!r}, labels sha256 "
            f"{split.labels_sha256[:12]}) does not match dataset {dataset.name!r} at {dataset.path} "
            f"(labels sha256 {dataset.labels_sha256[:12]}); "
            + (f"regenerate the dataset with `copilot-bench generate data={dataset.name}` (a shipped split is fixed)"
               if _is_shipped(split.path) else
               f"delete {split.path} and remake it with `copilot-bench make-split data={dataset.name}`"))
    check_partition(split, dataset)


def check_partition(split: Split, dataset: Dataset) -> None:
    """Every sequence with a window sits in exactly one subset (read_split checks "at most one"),
    no id is foreign, no scene of ``test_unseen_scenes`` appears in another subset, and (v2) ``val``
    is exactly its recorded scenes, none of which appears in another subset."""
    def problem(text: str) -> BenchmarkError:
        return BenchmarkError(f"split {split.path}: {text}; restore the file or remake it with "
                              f"`copilot-bench make-split data={dataset.name}`")

    scene_of = dict(zip(dataset.sequences["sequence_id"], dataset.sequences["scene_id"]))
    listed = {s: name for name, ids in split.subsets.items() for s in ids}
    foreign = sorted(s for s in listed if s not in scene_of)
    if foreign:
        raise problem(f"{len(foreign)} sequence(s) not in dataset {dataset.name!r}, e.g. {foreign[0]!r}")
    unlisted = sorted(set(dataset.windows["sequence_id"]) - set(listed))
    if unlisted:
        raise problem(f"{len(unlisted)} sequence(s) with windows in no subset, e.g. {unlisted[0]!r}")
    unseen = {scene_of[s] for s in split.subsets.get("test_unseen_scenes", [])}   # a corpus has none
    leaked = sorted((scene_of[s], name, s) for s, name in listed.items()
                    if name != "test_unseen_scenes" and scene_of[s] in unseen)
    if leaked:
        scene, name, seq = leaked[0]
        raise problem(f"scene {scene} is held out (test_unseen_scenes) but its sequence {seq} is in {name}")
    if split.version >= 2:
        val_scenes = set(split.val_scenes)
        outside = sorted((scene_of[s], name, s) for s, name in listed.items()
                         if (name == "val") != (scene_of[s] in val_scenes))
        if outside:
            scene, name, seq = outside[0]
            where = "a val scene" if scene in val_scenes else "not a val scene"
            raise problem(f"scene {scene} is {where} but its sequence {seq} is in {name} (v2 val is whole scenes)")


def _cut(ids: list[str], shares: dict[str, float]) -> dict[str, list[str]]:
    """Divide ``ids`` by ``shares`` (largest remainder), keeping every subset non-empty when possible."""
    n = len(ids)
    raw = {k: v * n for k, v in shares.items()}
    counts = {k: int(np.floor(x)) for k, x in raw.items()}
    for k in sorted(raw, key=lambda k: raw[k] - counts[k], reverse=True)[: n - sum(counts.values())]:
        counts[k] += 1
    for k in counts:  # borrow from the largest subset so small tiers still have every subset
        if counts[k] == 0 and n >= len(shares):
            donor = max(counts, key=counts.get)
            counts[donor] -= 1
            counts[k] += 1
    out, at = {}, 0
    for k in shares:
        out[k] = sorted(ids[at: at + counts[k]])
        at += counts[k]
    return out


def make_split(dataset: Dataset, seed: int = DEFAULT_SEED, version: int = SPLIT_VERSION) -> dict[str, Any]:
    """A split dict from ``seed`` only: ~20 % of scenes unseen; v1 cuts the rest's sequences 70/10/20,
    v2 holds ~10 % more scenes out as val and cuts the rest's sequences 78/22."""
    _check_version(version)
    rng = np.random.default_rng(seed)
    scenes = sorted(dataset.sequences["scene_id"].unique())
    needed = 2 if version == 1 else 3
    if len(scenes) < needed:
        raise BenchmarkError(f"dataset {dataset.name!r} has {len(scenes)} scene(s); a split needs at least "
                             f"{needed} (v{version})")
    order = [scenes[i] for i in rng.permutation(len(scenes))]
    n_unseen = max(1, int(round(UNSEEN_SCENE_SHARE * len(scenes))))
    n_val = max(1, int(round(VAL_SCENE_SHARE * len(scenes)))) if version >= 2 else 0
    unseen = set(order[:n_unseen])
    val_scenes = set(order[n_unseen:n_unseen + n_val])
    # Only sequences with a window: a rollout colliding at step 29 passes the >= 30 steps rule
    # (docs/spec.md §2) but its one window ends after the collision, so it has none.
    seqs = dataset.sequences[dataset.sequences["sequence_id"].isin(dataset.windows["sequence_id"])]
    seqs = seqs.sort_values("sequence_id")
    held = sorted(seqs.loc[seqs["scene_id"].isin(unseen), "sequence_id"])
    rest = list(seqs.loc[~seqs["scene_id"].isin(unseen | val_scenes), "sequence_id"])
    rest = [rest[i] for i in rng.permutation(len(rest))]
    subsets = {**_cut(rest, SEQUENCE_SHARES[version]), "test_unseen_scenes": held}
    record: dict[str, Any] = {"tier": dataset.name, "version": version, "dataset": dataset.name, "seed": seed,
                              "labels_sha256": dataset.labels_sha256, "unseen_scenes": sorted(unseen)}
    if version >= 2:
        subsets["val"] = sorted(seqs.loc[seqs["scene_id"].isin(val_scenes), "sequence_id"])
        record["val_scenes"] = sorted(val_scenes)
    return {**record, "subsets": {k: subsets[k] for k in SUBSETS}}


def tier_split_version(name: str) -> int:
    """The split version ``make`` writes for dataset ``name``: its tier YAML's ``split_version``, 1 for
    a tier naming none and for an imported dataset."""
    if name not in tier_names():
        return SPLIT_VERSION
    return _check_version(int(load_tier_config(name).get("split_version", SPLIT_VERSION)))


def write_split(dataset: Dataset, *, seed: int = DEFAULT_SEED, folder: Path | None = None,
                version: int | None = None) -> Path:
    """Make the split of ``dataset`` and write it as ``<folder>/<tier>.sim<N>.v<V>.json`` for a shipped
    tier, ``<folder>/<name>.v<V>.json`` for an imported dataset; ``version`` defaults to
    :func:`tier_split_version`.

    Default folder: the shipped ``splits/`` for a synth tier, the dataset's own folder otherwise
    (where ``split_for_dataset`` looks).
    """
    tier = dataset.name in tier_names()
    if tier:
        check_not_corpus(load_tier_config(dataset.name))
    own_version = tier_split_version(dataset.name)
    version = own_version if version is None else _check_version(version)
    if folder is None:
        folder = _splits_dir() if tier else Path(dataset.path)
    path = folder / (tier_split_file_name if tier else split_file_name)(dataset.name, version)
    if tier and version != own_version and _is_shipped(path):
        raise BenchmarkError(f"tier {dataset.name!r} uses split version {own_version} (split_version in "
                             f"benchmark/conf/data/{dataset.name}.yaml); a v{version} file among the shipped splits "
                             "would replace it for every command: change that YAML first")
    body = (json.dumps(make_split(dataset, seed, version), indent=1) + "\n").encode()
    existing = path.read_bytes() if path.is_file() else None
    if existing is not None and existing != body:
        raise BenchmarkError(f"{path} already holds another split of {dataset.name!r} (sha256 "
                             f"{hashlib.sha256(existing).hexdigest()[:12]}, not the "
                             f"{hashlib.sha256(body).hexdigest()[:12]} this dataset makes); a split file is never "
                             "replaced, so no test subset moves under finished results: "
                             + (f"regenerate the dataset with `copilot-bench generate data={dataset.name}` to match "
                                "the shipped split" if tier else "delete that file first to make a new one"))
    atomic_write_bytes(path, body)
    return path
