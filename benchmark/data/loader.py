"""The PyTorch dataset of windows (docs/spec.md §4): memmap slicing plus heatmaps built on the fly.

Heatmaps are built here from the stored collision pixels so the Gaussian width is a loader
setting, not baked into the data. Smoothing is two small matrix products (a separable Gaussian
with zero padding), and only for positive windows; negative windows skip it entirely.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from torch.utils.data import Dataset as TorchDataset

from benchmark.constants import MODALITIES, NUM_FRAMES, NUM_JOINTS, VIEWS
from benchmark.data.format import DEPTH_SCALE, Dataset, open_dataset
from benchmark.data.splits import Split, check_split_matches
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.views import resolve_views


def gaussian_matrix(n: int, sigma: float) -> np.ndarray:
    """[n, n] matrix whose product blurs one image axis with a truncated (4 sigma) Gaussian."""
    if sigma == 0:
        return np.eye(n, dtype=np.float32)
    d = np.arange(n)[:, None] - np.arange(n)[None, :]
    k = np.exp(-0.5 * (d / sigma) ** 2)
    k[np.abs(d) > 4 * sigma] = 0.0
    return k.astype(np.float32)


def heatmaps_from_pixels(pix: np.ndarray, view_pos: np.ndarray, n_views: int, ky: np.ndarray,
                         kxt: np.ndarray) -> np.ndarray:
    """[n_views, T, H, W] maps from (view, frame, y, x) pixels: ones, blurred, normalised to sum 1.

    ``view_pos`` maps a dataset view index to its output position (-1 drops the view);
    ``ky`` and ``kxt`` are the row and (transposed) column blur matrices of gaussian_matrix.
    """
    maps = np.zeros((n_views, NUM_FRAMES, ky.shape[0], kxt.shape[0]), np.float32)
    if len(pix):
        pos = view_pos[pix[:, 0]]
        pix, pos = pix[pos >= 0], pos[pos >= 0]
        maps[pos, pix[:, 1], pix[:, 2], pix[:, 3]] = 1.0
        hit = np.unique(pos * NUM_FRAMES + pix[:, 1])
        hv, hf = hit // NUM_FRAMES, hit % NUM_FRAMES
        sm = ky @ maps[hv, hf] @ kxt
        maps[hv, hf] = sm / sm.sum(axis=(1, 2), keepdims=True)
    return maps


def frames_to_input(x: np.ndarray, modality: str) -> torch.Tensor:
    """Stored frames -> model input, the one conversion training, ``avoid`` and ``predict`` share.

    ``rgb``: ``[..., H, W, 3]`` uint8 -> ``[..., 3, H, W]`` float in [0, 1]; ``depth``: ``[..., H, W]``
    uint16 millimetres (as stored; see ``depth_to_mm``) -> ``[..., 1, H, W]`` float metres. Frames
    made at run time go through ``depth_to_mm`` first, so a model sees depth exactly as in training.
    """
    if modality == "rgb":
        return torch.from_numpy(x).movedim(-1, -3).float().div_(255.0)
    if modality == "depth":
        return torch.from_numpy(x.astype(np.float32) / DEPTH_SCALE).unsqueeze(-3)
    raise unknown_name("modality", modality, MODALITIES)


class WindowDataset(TorchDataset):
    """The windows of one split subset, as dicts of tensors per docs/spec.md §4."""

    def __init__(self, dataset: Dataset | Path, split: Split, subset: str, *, views: str | Sequence[str] = "all",
                 modality: str = "rgb", heatmap_sigma: float = 2.0) -> None:
        self.dataset = dataset if isinstance(dataset, Dataset) else open_dataset(dataset)
        check_split_matches(split, self.dataset)
        if modality not in MODALITIES:
            raise unknown_name("modality", modality, MODALITIES)
        if not heatmap_sigma >= 0:
            raise BenchmarkError(f"heatmap_sigma must be >= 0, got {heatmap_sigma}")
        self.split, self.subset, self.modality = split, subset, modality
        self.views = list(resolve_views(views))
        self._view_idx = np.array([VIEWS.index(v) for v in self.views])
        self._view_pos = np.full(len(VIEWS), -1)
        self._view_pos[self._view_idx] = np.arange(len(self.views))
        ids = split.subset(subset)
        w = self.dataset.windows
        self._rows = np.flatnonzero(w["sequence_id"].isin(ids).to_numpy())
        h, wd = self.dataset.image_size
        self._ky, self._kxt = gaussian_matrix(h, heatmap_sigma), gaussian_matrix(wd, heatmap_sigma).T.copy()
        self._col = w["col"].to_numpy()
        self._joint = (np.stack(w["joint"].to_numpy()).astype(np.float32) if len(w)
                       else np.zeros((0, NUM_JOINTS), np.float32))
        self._start = w["map_start"].to_numpy()
        self._count = w["map_count"].to_numpy()
        self._cstep = w["collision_step"].fillna(-1).astype(int).to_numpy()
        self._ids = {k: w[k].to_numpy() for k in ("sample_id", "scene_id", "sequence_id", "window_index")}

    def __getstate__(self) -> dict[str, Any]:
        """Pickle the dataset by path: DataLoader workers reopen the memmaps instead of copying them."""
        state = self.__dict__.copy()
        state["dataset"] = self.dataset.path
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.dataset = open_dataset(state["dataset"], check_files=False)  # the parent checked the files

    def __len__(self) -> int:
        return len(self._rows)

    def labels_frame(self) -> pd.DataFrame:
        """The subset's rows of windows.parquet, in item order."""
        return self.dataset.windows.iloc[self._rows].reset_index(drop=True)

    def targets(self) -> dict[str, np.ndarray]:
        """Fast path for evaluation: col [N] and joint [N, 10] of all items, without reading frames."""
        return {"col": self._col[self._rows].astype(np.float32), "joint": self._joint[self._rows]}

    def frames(self, i: int) -> torch.Tensor:
        r = self._rows[i]
        store = self.dataset.rgb if self.modality == "rgb" else self.dataset.depth
        return frames_to_input(np.asarray(store[r, self._view_idx]), self.modality)   # [V, T, C, H, W]

    def heatmaps(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        """map [V, T, H, W] (each sums to 1 or is zero) and map_valid [V, T] of item ``i``."""
        r = self._rows[i]
        pix = np.asarray(self.dataset.map_pixels[self._start[r]: self._start[r] + self._count[r]])
        m = torch.from_numpy(heatmaps_from_pixels(pix, self._view_pos, len(self.views), self._ky, self._kxt))
        return m, m.flatten(2).sum(-1) > 0

    def __getitem__(self, i: int) -> dict[str, Any]:
        if not 0 <= i < len(self._rows):
            raise IndexError(f"item {i} out of range for {len(self._rows)} windows")
        r = self._rows[i]
        maps, valid = self.heatmaps(i)
        return {
            "frames": self.frames(i),
            "col": torch.tensor(float(self._col[r])),
            "joint": torch.from_numpy(self._joint[r].copy()),
            "map": maps,
            "map_valid": valid,
            "sample_id": str(self._ids["sample_id"][r]),
            "scene_id": str(self._ids["scene_id"][r]),
            "sequence_id": str(self._ids["sequence_id"][r]),
            "window_index": int(self._ids["window_index"][r]),
            "collision_step": int(self._cstep[r]),
        }
