"""A release folder built to the COPILOT README's description, not by our exporter (a test fixture).

Matterport scene ids, AMASS/HuMoR sequence names, a HuMoR ``motion_seq.npz`` with every key
HuMoR's ``process_amass_data.py`` saves (``pose_hand`` and ``mojo_verts`` as the pickled None it
writes when they are off), frames for every step of 32x24 px named by unpadded step numbers,
``penetration_label.npy`` and, for colliding sequences only, (6,) object arrays of per-view
steps and (x, y) coordinates, ragged as the release stores them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmark.constants import VIEWS

WIDTH, HEIGHT = 32, 24
SEQ_A = "BioMotionLab_NTroje_rub025_0027_jumping1_poses_457_frames_30_fps_b9346seq0"


@dataclass
class Seq:
    name: str
    steps: int
    label: list[Any]                      # penetration_label.npy; [100] = no collision
    spots: dict[int, list[tuple[int, Any]]] = field(default_factory=dict)  # view -> [(step, coordinates)]


#: 6 sequences, 10 windows, 3 positive (each colliding sequence's last window).
SCENES: dict[str, list[Seq]] = {
    "17DRP5sb8fy": [
        # 70 steps, collision at 69: windows at 0 (negative) and 30 (positive; input steps 30 35 41 47 53)
        Seq(SEQ_A, 70, [3, 4], {
            0: [(35, [[31.0, 23.9], [0.0, 0.0]]), (41, [10.5, 12.25]), (60, [[5, 5]]), (69, [[6, 6]])],
            2: [(47, [[1, 2]]), (47, [[3, 4]])],          # one step listed twice: its points are joined
            3: [(53, [[16.0, 12.0]])],
            5: [(30, np.zeros((0, 2)))],                   # a step without points
        }),
        Seq("CMU_07_07_12_poses_421_frames_30_fps_b112seq1", 65, [100]),
        Seq("KIT_317_walking_slow08_poses_300_frames_30_fps_b77seq0", 95, [5], {1: [(77, [[2, 3]])]}),
    ],
    "29hnd4uzFmX": [
        Seq("ACCAD_Female1Walking_c3d_B3_-_walk1_poses_200_frames_30_fps_b12seq0", 64, [100]),
        Seq("BMLmovi_Subject_11_F_MoSh_Subject_11_F_2_poses_120_frames_30_fps_b3seq2", 40, [0], {4: [(23, [[0, 0]])]}),
        Seq("HumanEva_S2_Walking_1_poses_900_frames_30_fps_b40seq0", 90, [100]),
    ],
}
#: Map pixel rows (view, frame, y, x) of SEQ_A's positive window imported at 16 px (x * 16/32, y * 16/24).
SEQ_A_PIXELS_16 = [(0, 1, 0, 0), (0, 1, 15, 15), (0, 2, 8, 5), (2, 3, 1, 0), (2, 3, 2, 1), (3, 4, 8, 8)]


def _per_view(entries: list[Any]) -> np.ndarray:
    out = np.empty(len(VIEWS), dtype=object)
    for v, e in enumerate(entries):
        out[v] = e
    return out


def humor_npz(path: Path, rng: np.random.Generator, steps: int) -> None:
    trans = np.cumsum(rng.normal(0.01, 0.005, (steps, 3)), axis=0)
    np.savez(path, fps=30, gender="female", floor_height=-0.012, contacts=np.zeros((steps, 22)), trans=trans,
             root_orient=rng.normal(0, 0.1, (steps, 3)), pose_body=rng.normal(0, 0.1, (steps, 63)), pose_hand=None,
             betas=rng.normal(0, 1, 16), joints=trans[:, None] + rng.normal(0, 0.3, (steps, 22, 3)), mojo_verts=None,
             joints_vel=np.zeros((steps, 22, 3)), mojo_verts_vel=None, trans_vel=np.zeros((steps, 3)),
             root_orient_vel=np.zeros((steps, 3)), joint_orient_vel_seq=np.zeros(steps),
             pose_body_vel=np.zeros((steps, 21, 3)), world2aligned_rot=np.tile(np.eye(3), (steps, 1, 1)))


def write_sequence(d: Path, seq: Seq, rng: np.random.Generator) -> None:
    for view in VIEWS:
        (d / "observations" / view).mkdir(parents=True)
        (d / "depth" / view).mkdir(parents=True)
        for step in range(seq.steps):
            rgb, depth = rng.integers(0, 256, (HEIGHT, WIDTH, 3), np.uint8), rng.integers(500, 4000, (HEIGHT, WIDTH))
            cv2.imwrite(str(d / "observations" / view / f"{step}.png"), rgb)
            cv2.imwrite(str(d / "depth" / view / f"{step:04d}.png"), depth.astype(np.uint16))
    humor_npz(d / "motion_seq.npz", rng, seq.steps)
    np.save(d / "penetration_label.npy", np.array(seq.label))
    if seq.label != [100]:
        per = [seq.spots.get(v, []) for v in range(len(VIEWS))]
        np.save(d / "col_spot_timesteps.npy", _per_view([np.array([s for s, _ in p], np.int64) for p in per]))
        np.save(d / "col_coords.npy", _per_view([[np.asarray(c, np.float64) for _, c in p] for p in per]))


def build_release(root: Path, scenes: dict[str, list[Seq]] = SCENES) -> Path:
    """``root/copilot_dataset/<scene>/<sequence>/...``; returns the copilot_dataset folder."""
    rng = np.random.default_rng(0)
    top = root / "copilot_dataset"
    for scene, seqs in scenes.items():
        for seq in seqs:
            write_sequence(top / scene / seq.name, seq, rng)
    return top
