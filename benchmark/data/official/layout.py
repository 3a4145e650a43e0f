"""The release's layout: its folder and file names, HuMoR's contact rule, and the one-line refusal
every reader raises (``<file inside the sequence folder>: <problem>``)."""
from __future__ import annotations

import re
from typing import Any

import numpy as np

from benchmark.constants import JOINTS, OFFICIAL_NO_COLLISION, SMPL22
from benchmark.errors import BenchmarkError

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
SKIPPED = re.compile(r"^(\.|__MACOSX$)")
CLASSES = ", ".join(f"{i} {j}" for i, j in enumerate(JOINTS)) + f", or {OFFICIAL_NO_COLLISION} no collision"
#: HuMoR's contact rule (process_amass_data.py): still (< 5 mm per frame) and this close to the floor (m).
CONTACT_HEIGHT = {SMPL22.index(j): h for j, h in [
    ("left_ankle", 0.08), ("right_ankle", 0.08), ("left_foot", 0.04), ("right_foot", 0.04),
    ("left_wrist", 0.08), ("right_wrist", 0.08), ("left_knee", 0.08), ("right_knee", 0.08)]}
CONTACT_SPEED = 0.005


def refusal(file: str, problem: str) -> BenchmarkError:
    """A refusal of the sequence being read: ``<file inside the sequence folder>: <problem>``."""
    return BenchmarkError(f"{file}: {problem}")


def show(value: Any) -> str:
    """A short rendering of a bad value for a one-line message."""
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= 60 else text[:57] + "..."


def num(x: float) -> str:
    return f"{x:g}"
