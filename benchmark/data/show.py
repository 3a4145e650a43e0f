"""Pictures of one sample: every view and input frame (RGB, depth, heatmap) and a top-down plan.

Looking at these before trusting a number is part of the workflow (docs/spec.md §8): they show
whether cameras face sensible directions, depth is exact and labels land on the right pixels.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.patches import Polygon, Rectangle  # noqa: E402

from benchmark.constants import INPUT_FRAMES, JOINTS, VIEWS, WINDOW  # noqa: E402
from benchmark.data.format import DEPTH_SCALE, Dataset  # noqa: E402
from benchmark.data.loader import gaussian_matrix, heatmaps_from_pixels  # noqa: E402
from benchmark.errors import ID_LIST_LIMIT, unknown_name  # noqa: E402
from benchmark.sim.record import ScenePlan  # noqa: E402

#: Furniture height classes for the plan (top of the item, or hanging when its bottom is high).
HEIGHT_CLASSES = (("low (< 0.6 m)", "tab:green"), ("mid (0.6-1.3 m)", "tab:orange"),
                  ("tall (> 1.3 m)", "tab:red"), ("hanging (bottom > 0.8 m)", "tab:purple"))


def height_class(center_z: float, half_z: float) -> int:
    bottom, top = center_z - half_z, center_z + half_z
    if bottom > 0.8:
        return 3
    return 0 if top < 0.6 else 1 if top < 1.3 else 2


def _row_of(dataset: Dataset, sample_id: str) -> int:
    ids = dataset.windows["sample_id"]
    hit = np.flatnonzero(ids.to_numpy() == sample_id)
    if not len(hit):
        raise unknown_name(f"{dataset.name} sample", sample_id, ids, limit=ID_LIST_LIMIT)
    return int(hit[0])


def _overlay(heat: np.ndarray) -> np.ndarray:
    """RGBA image of a heatmap whose opacity follows its value, so the scene stays visible."""
    norm = heat / heat.max()
    rgba = plt.get_cmap("autumn")(norm)
    rgba[..., 3] = np.clip(0.15 + norm, 0, 1) * (norm > 0.02)
    return rgba


def _views_figure(dataset: Dataset, row: int, sample_id: str, path: Path) -> None:
    h, w = dataset.image_size
    g = gaussian_matrix(h, 2.0), gaussian_matrix(w, 2.0).T.copy()
    maps = heatmaps_from_pixels(dataset.window_pixels(row), np.arange(len(VIEWS)), len(VIEWS), *g)
    rgb, depth = np.asarray(dataset.rgb[row]), np.asarray(dataset.depth[row]) / DEPTH_SCALE
    dmax = max(float(depth.max()), 1e-3)
    t = len(INPUT_FRAMES)
    fig, axes = plt.subplots(3 * len(VIEWS), t, figsize=(1.5 * t + 1.2, 1.5 * 3 * len(VIEWS) + 0.8), squeeze=False)
    for v, view in enumerate(VIEWS):
        for f in range(t):
            a_rgb, a_d, a_m = axes[3 * v, f], axes[3 * v + 1, f], axes[3 * v + 2, f]
            a_rgb.imshow(rgb[v, f])
            a_d.imshow(depth[v, f], cmap="viridis", vmin=0, vmax=dmax)
            a_m.imshow(rgb[v, f].mean(-1), cmap="gray", vmin=0, vmax=255)
            if maps[v, f].any():
                a_m.imshow(_overlay(maps[v, f]))
            if v == 0:
                a_rgb.set_title(f"frame {INPUT_FRAMES[f]}", fontsize=8)
        for k, what in enumerate(("rgb", "depth", "map")):
            axes[3 * v + k, 0].set_ylabel(f"{view}\n{what}", fontsize=7)
    for a in axes.flat:
        a.set_xticks([])
        a.set_yticks([])
    r = dataset.windows.iloc[row]
    joints = [JOINTS[j] for j in np.flatnonzero(r["joint"])] or ["none"]
    fig.suptitle(f"{sample_id}  col={int(r['col'])}  joints={','.join(joints)}  depth 0-{dmax:.1f} m", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.99))
    fig.savefig(path, dpi=80)
    plt.close(fig)


def draw_plan(ax: Axes, plan: ScenePlan, *, alpha: float = 0.6) -> None:
    """Floor mask, room outlines and furniture coloured by height class, in world metres."""
    mask = plan.floor_mask
    x0, y0 = plan.floor_origin
    res = plan.floor_resolution
    ax.imshow(mask, origin="lower", cmap="Greys", alpha=0.15, vmin=0, vmax=1,
              extent=(x0, x0 + mask.shape[1] * res, y0, y0 + mask.shape[0] * res))
    for room in plan.rooms:
        ax.add_patch(Rectangle((room[0], room[1]), room[2] - room[0], room[3] - room[1], fill=False, lw=1.5))
    for it in plan.items:
        c, s = np.cos(it.yaw), np.sin(it.yaw)
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * it.half_size[:2]
        pts = corners @ np.array([[c, s], [-s, c]]) + it.center[:2]
        color = "dimgray" if it.kind == "wall" else HEIGHT_CLASSES[height_class(it.center[2], it.half_size[2])][1]
        ax.add_patch(Polygon(pts, closed=True, color=color, alpha=alpha))


def _plan_figure(dataset: Dataset, row: int, sample_id: str, path: Path) -> None:
    r = dataset.windows.iloc[row]
    plan = dataset.scene_plans()[r["scene_id"]]
    seq = dataset.sequence_arrays(r["sequence_id"])
    fig, ax = plt.subplots(figsize=(9, 6.5))
    draw_plan(ax, plan)
    xy = seq["trans"][:, :2]
    ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:blue", lw=1, label="walked path")
    start = int(r["start_step"])
    ax.plot(xy[start: start + WINDOW, 0], xy[start: start + WINDOW, 1], "-", color="tab:cyan", lw=4,
            label=f"window steps {start}-{start + WINDOW - 1}")
    frames = [start + f for f in INPUT_FRAMES if start + f < len(xy)]
    ax.plot(xy[frames, 0], xy[frames, 1], "o", color="navy", ms=4, label="input frames")
    ax.plot(*xy[0], "s", color="tab:blue", ms=7, label="start (step 0)")
    if len(seq["contact_points"]):
        cp = seq["contact_points"]
        ax.plot(cp[:, 0], cp[:, 1], "x", color="black", ms=10, mew=2,
                label=f"collision (step {int(r['collision_step'])})")
    for name, color in HEIGHT_CLASSES:
        ax.add_patch(Rectangle((0, 0), 0, 0, color=color, alpha=0.6, label=name))
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"{r['scene_id']} / {r['sequence_id']} / {sample_id}", fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def show_sample(dataset: Dataset, sample_id: str, out_dir: Path) -> list[Path]:
    """Write ``<sample_id>_views.png`` (6 views x 5 frames x rgb/depth/map) and ``<sample_id>_plan.png``."""
    row = _row_of(dataset, sample_id)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    views, plan = out_dir / f"{sample_id}_views.png", out_dir / f"{sample_id}_plan.png"
    _views_figure(dataset, row, sample_id, views)
    _plan_figure(dataset, row, sample_id, plan)
    return [views, plan]
