"""Versioned split files: sequence ids per subset, tied to one dataset.

A shipped tier's split is ``splits/<tier>.sim<N>.v1.json``: ``sim<N>`` is the simulator version
(``benchmark.sim.config.SIM_VERSION``) whose data it fits, ``v1`` the split file format. A file
under the name used before the simulator version was part of it (``<tier>.v1.json``) is still
read. An imported dataset keeps its split beside its data as ``<name>.v1.json``.

A split records the labels hash of the dataset it was made from, so applying it to any other
dataset (a changed generator, another tier) fails loudly instead of silently mixing subsets.

Make or refresh a split after (re)generating a tier::

    python -m benchmark.data.splits make synth_tiny [--data-root DIR] [--seed 0]
"""
from __future__ import annotations

import argparse
import hashlib
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.constants import SUBSETS
from benchmark.atomic import atomic_write_bytes
from benchmark.data.format import Dataset, open_dataset
from benchmark.data.paths import check_not_corpus, load_tier_config, resolve_data_root, tier_names
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.sim.config import SIM_VERSION

SPLIT_VERSION = 1
DEFAULT_SEED = 0
UNSEEN_SCENE_SHARE = 0.2
#: Shares of the remaining scenes' sequences.
SEQUENCE_SHARES = {"train": 0.7, "val": 0.1, "test_unseen_motions": 0.2}


@dataclass(frozen=True, kw_only=True)
class Split:
    tier: str
    version: int
    dataset_name: str
    labels_sha256: str
    subsets: dict[str, list[str]]
    sha256: str  # of the file's bytes, recorded in run results
    path: Path

    def subset(self, name: str) -> list[str]:
        if name not in self.subsets:
            raise unknown_name("subset", name, self.subsets)
        return self.subsets[name]


def split_file_name(name: str) -> str:
    """An imported dataset's own split file (beside its data) and the name shipped tiers had before
    their simulator version was part of it."""
    return f"{name}.v{SPLIT_VERSION}.json"


def tier_split_file_name(tier: str) -> str:
    """A shipped tier's split file: the simulator version of the data it fits, then the file format."""
    return f"{tier}.sim{SIM_VERSION}.v{SPLIT_VERSION}.json"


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
        split = Split(tier=str(d["tier"]), version=int(d["version"]), dataset_name=str(d["dataset"]),
                      labels_sha256=str(d["labels_sha256"]), subsets=subsets,
                      sha256=hashlib.sha256(raw).hexdigest(), path=path)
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


def _shipped(tier: str) -> Path | None:
    """The shipped split file of ``tier``: by its current name, else by its name before it carried
    the simulator version; None when there is neither."""
    folder = _splits_dir()
    return next((p for p in (folder / tier_split_file_name(tier), folder / split_file_name(tier)) if p.exists()), None)


def load_split(tier: str) -> Split:
    """The committed split of ``tier``; an unknown tier lists the tiers that have one."""
    path = _shipped(tier)
    if path is None:
        current, older = f".sim{SIM_VERSION}.v{SPLIT_VERSION}.json", f".v{SPLIT_VERSION}.json"
        names = [p.name for p in _splits_dir().iterdir()]
        valid = {n[: -len(current)] for n in names if n.endswith(current)}
        valid |= {n[: -len(older)] for n in names if n.endswith(older) and ".sim" not in n}
        raise unknown_name("split tier", tier, valid)
    return read_split(path)


def split_for_dataset(dataset: Dataset) -> Split:
    """The split of an opened dataset: the shipped file of a synth tier, else the dataset's own."""
    return find_split(dataset.name, Path(dataset.path))


def find_split(name: str, folder: Path) -> Split:
    """The split of dataset ``name`` in ``folder`` (which need not exist): the shipped file of a synth
    tier, else ``<folder>/<name>.v1.json``.

    An imported (native) dataset carries its split in its own folder (``import-official`` writes it),
    because the shipped ``splits/`` folder is read-only package data.
    """
    shipped = _shipped(name)
    if shipped is not None:
        return read_split(shipped)
    own = folder / split_file_name(name)
    if not own.exists():
        raise BenchmarkError(f"dataset {name!r} has no split: neither {own} nor a shipped split; "
                             f"make one with `python -m benchmark.data.splits make {name}`")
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
            f"(labels sha256 {dataset.labels_sha256[:12]}); regenerate the split with "
            f"`python -m benchmark.data.splits make {dataset.name}`")
    check_partition(split, dataset)


def check_partition(split: Split, dataset: Dataset) -> None:
    """Every sequence with a window sits in exactly one subset (read_split checks "at most one"),
    no id is foreign, and no scene of ``test_unseen_scenes`` appears in another subset."""
    def problem(text: str) -> BenchmarkError:
        return BenchmarkError(f"split {split.path}: {text}; restore the file or remake it with "
                              f"`python -m benchmark.data.splits make {dataset.name}`")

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


def make_split(dataset: Dataset, seed: int = DEFAULT_SEED) -> dict[str, Any]:
    """A split dict: ~20 % of scenes unseen, the rest's sequences 70/10/20, from ``seed`` only."""
    rng = np.random.default_rng(seed)
    scenes = sorted(dataset.sequences["scene_id"].unique())
    if len(scenes) < 2:
        raise BenchmarkError(f"dataset {dataset.name!r} has {len(scenes)} scene(s); a split needs at least 2")
    order = [scenes[i] for i in rng.permutation(len(scenes))]
    n_unseen = max(1, int(round(UNSEEN_SCENE_SHARE * len(scenes))))
    unseen = set(order[:n_unseen])
    # Only sequences with a window: a rollout colliding at step 29 passes the >= 30 steps rule
    # (docs/spec.md §2) but its one window ends after the collision, so it has none.
    seqs = dataset.sequences[dataset.sequences["sequence_id"].isin(dataset.windows["sequence_id"])]
    seqs = seqs.sort_values("sequence_id")
    held = sorted(seqs.loc[seqs["scene_id"].isin(unseen), "sequence_id"])
    rest = list(seqs.loc[~seqs["scene_id"].isin(unseen), "sequence_id"])
    rest = [rest[i] for i in rng.permutation(len(rest))]
    subsets = {**_cut(rest, SEQUENCE_SHARES), "test_unseen_scenes": held}
    return {"tier": dataset.name, "version": SPLIT_VERSION, "dataset": dataset.name, "seed": seed,
            "labels_sha256": dataset.labels_sha256, "unseen_scenes": sorted(unseen),
            "subsets": {k: subsets[k] for k in SUBSETS}}


def write_split(dataset: Dataset, *, seed: int = DEFAULT_SEED, folder: Path | None = None) -> Path:
    """Make the split of ``dataset`` and write it as ``<folder>/<tier>.sim<N>.v1.json`` for a shipped
    tier, ``<folder>/<name>.v1.json`` for an imported dataset.

    Default folder: the shipped ``splits/`` for a synth tier, the dataset's own folder otherwise
    (where ``split_for_dataset`` looks).
    """
    tier = dataset.name in tier_names()
    if tier:
        check_not_corpus(load_tier_config(dataset.name))
    if folder is None:
        folder = _splits_dir() if tier else Path(dataset.path)
    path = folder / (tier_split_file_name if tier else split_file_name)(dataset.name)
    atomic_write_bytes(path, (json.dumps(make_split(dataset, seed), indent=1) + "\n").encode())
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmark.data.splits")
    sub = parser.add_subparsers(dest="cmd", required=True)
    mk = sub.add_parser("make", help="write splits/<tier>.sim<N>.v1.json (an imported dataset: <name>.v1.json "
                                     "in its folder)")
    mk.add_argument("tier")
    mk.add_argument("--data-root", default=None)
    mk.add_argument("--seed", type=int, default=DEFAULT_SEED)
    args = parser.parse_args(argv)
    ds = open_dataset(resolve_data_root(args.data_root) / args.tier)
    path = write_split(ds, seed=args.seed)
    split = read_split(path)
    print(f"wrote {path}: " + ", ".join(f"{k}={len(v)}" for k, v in split.subsets.items()))


if __name__ == "__main__":
    main()
