"""The task's fixed constants (docs/spec.md §2). Every module imports them from here."""
from __future__ import annotations

from typing import Any, Final

#: Body-mounted camera views, in the dataset's view order; index 0 is the "root" view.
VIEWS: Final[tuple[str, ...]] = (
    "pelvis", "head", "left_wrist", "right_wrist", "left_knee", "right_knee",
)
ROOT_VIEW: Final[str] = "pelvis"

#: The 10 joint classes, in label index order.
JOINTS: Final[tuple[str, ...]] = (
    "torso", "left_elbow", "right_elbow", "left_hand", "right_hand",
    "head", "left_leg", "right_leg", "left_foot", "right_foot",
)
NUM_JOINTS: Final[int] = len(JOINTS)
#: Value the authors' released label files use for "no collision".
OFFICIAL_NO_COLLISION: Final[int] = 100

#: SMPL-22 joint names in SMPL order.
SMPL22: Final[tuple[str, ...]] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee",
    "spine2", "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot",
    "neck", "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)
_CLASS_MEMBERS: Final[dict[str, tuple[int, ...]]] = {
    "torso": (0, 1, 2, 3, 6, 9, 13, 14, 16, 17),
    "left_elbow": (18,), "right_elbow": (19,),
    "left_hand": (20,), "right_hand": (21,),
    "head": (12, 15),
    "left_leg": (4,), "right_leg": (5,),
    "left_foot": (7, 10), "right_foot": (8, 11),
}
#: SMPL-22 joint index -> joint class index.
SMPL_TO_CLASS: Final[tuple[int, ...]] = tuple(
    next(JOINTS.index(c) for c, members in _CLASS_MEMBERS.items() if i in members)
    for i in range(len(SMPL22))
)

#: Joint groups per evaluation resolution N (lists of joint class indices).
GROUPS: Final[dict[int, tuple[tuple[int, ...], ...]]] = {
    10: tuple((j,) for j in range(NUM_JOINTS)),
    6: ((5,), (0,), (4, 2), (3, 1), (9, 7), (8, 6)),
    4: ((5,), (0,), (1, 2, 3, 4), (6, 7, 8, 9)),
}

FPS: Final[int] = 30
MAX_STEPS: Final[int] = 300
MIN_STEPS: Final[int] = 30
WINDOW: Final[int] = 30
STRIDE: Final[int] = 30
HORIZON: Final[int] = 30
FLOOR_MARGIN_M: Final[float] = 0.1
MIN_CONTACTS: Final[int] = 2
#: Window-relative frame indices fed to the model (the paper's 1st, 6th, 12th, 18th, 24th).
INPUT_FRAMES: Final[tuple[int, ...]] = (0, 5, 11, 17, 23)
#: Frames the closed-loop controller uses, so each new frame is appended at the tail.
CONTROL_FRAMES: Final[tuple[int, ...]] = (6, 11, 17, 23, 29)
NUM_FRAMES: Final[int] = len(INPUT_FRAMES)

def _split_configs() -> dict[str, dict[str, Any]]:
    """``benchmark/conf/split/<name>.yaml``: the one record of a split's name, test subset, title, table
    suffix and the paper's avoidance share (None where the paper reports none)."""
    from importlib import resources

    import yaml

    folder = resources.files("benchmark") / "conf" / "split"
    entries = (yaml.safe_load(p.read_text()) for p in sorted(folder.iterdir(), key=lambda p: p.name)
               if p.name.endswith(".yaml"))
    return {e["name"]: {"subset": e["subset"], "title": e["title"], "short": e.get("short", e["name"]),
                        "paper_avoided": e.get("paper_avoided")} for e in entries}


_SPLITS = _split_configs()
#: Split names as the CLI spells them -> the test subset in a split file.
SPLIT_TEST_SUBSET: Final[dict[str, str]] = {name: e["subset"] for name, e in _SPLITS.items()}
#: Split names -> the paper's column titles.
SPLIT_TITLE: Final[dict[str, str]] = {name: e["title"] for name, e in _SPLITS.items()}
#: Split names -> the column suffix in tables (``Col (M&S)``).
SPLIT_SHORT: Final[dict[str, str]] = {name: e["short"] for name, e in _SPLITS.items()}
#: Split names -> the share of collisions the paper's controller avoids there (Sec. 5.4), where it says.
PAPER_AVOIDED: Final[dict[str, float]] = {name: float(e["paper_avoided"]) for name, e in _SPLITS.items()
                                          if e["paper_avoided"] is not None}
#: Input modalities an adapter can read.
MODALITIES: Final[tuple[str, ...]] = ("rgb", "depth")
#: The subsets every split file holds (what ``make-split`` writes).
SUBSETS: Final[tuple[str, ...]] = ("train", "val", "test_unseen_motions", "test_unseen_scenes")
#: Every subset a split file may hold: those, and the test subset a split YAML adds beyond them.
ALL_SUBSETS: Final[tuple[str, ...]] = (*SUBSETS, *dict.fromkeys(s for s in SPLIT_TEST_SUBSET.values()
                                                              if s not in SUBSETS))
