from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from benchmark.constants import INPUT_FRAMES, JOINTS, VIEWS, WINDOW
from benchmark.data.format import DEPTH_SCALE, Dataset
from benchmark.data.show import height_class, show_sample
from benchmark.errors import BenchmarkError


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> dict[str, Figure]:
    """Every figure show_sample saves, by file name: what was drawn, not just the picture's size."""
    figures: dict[str, Figure] = {}
    save = Figure.savefig

    def keep(fig: Figure, path, *args, **kwargs):
        figures[Path(path).name] = fig
        return save(fig, path, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    return figures


def test_show_positive_sample(fake_dataset: Dataset, tmp_path: Path, drawn: dict[str, Figure]) -> None:
    w = fake_dataset.windows
    row = int(np.flatnonzero(w["map_count"].to_numpy() > 0)[0])
    r = w.iloc[row]
    sid = r["sample_id"]
    paths = show_sample(fake_dataset, sid, tmp_path)
    assert [p.name for p in paths] == [f"{sid}_views.png", f"{sid}_plan.png"]
    for p in paths:
        with Image.open(p) as im:
            assert im.size[0] > 300 and im.size[1] > 300
    # views: per view three rows (rgb, depth, map) of the five input frames, from this window's arrays
    views = drawn[f"{sid}_views.png"]
    t = len(INPUT_FRAMES)
    assert len(views.axes) == 3 * len(VIEWS) * t
    pixels = fake_dataset.window_pixels(row)
    rgb, depth = np.asarray(fake_dataset.rgb[row]), np.asarray(fake_dataset.depth[row]) / DEPTH_SCALE
    for v in range(len(VIEWS)):
        for f in range(t):
            a_rgb, a_depth, a_map = (views.axes[(3 * v + k) * t + f] for k in range(3))
            assert np.array_equal(a_rgb.images[0].get_array(), rgb[v, f])
            assert np.allclose(a_depth.images[0].get_array(), depth[v, f])
            has_map = bool(((pixels[:, 0] == v) & (pixels[:, 1] == f)).any())
            assert len(a_map.images) == 1 + has_map, (v, f)  # the heatmap overlay only where the window has pixels
    joints = ",".join(JOINTS[j] for j in np.flatnonzero(r["joint"]))
    assert views.get_suptitle().startswith(f"{sid}  col={int(r['col'])}  joints={joints}  depth 0-")
    # plan: the walked path, the window's steps and the input frames of this sequence
    (plan,) = drawn[f"{sid}_plan.png"].axes
    lines = {line.get_label(): line.get_xydata() for line in plan.lines}
    sequence = fake_dataset.sequence_arrays(r["sequence_id"])
    xy = sequence["trans"][:, :2]
    start = int(r["start_step"])
    assert np.allclose(lines["walked path"], xy)
    assert np.allclose(lines[f"window steps {start}-{start + WINDOW - 1}"], xy[start: start + WINDOW])
    assert np.allclose(lines["input frames"], xy[[start + f for f in INPUT_FRAMES if start + f < len(xy)]])
    assert np.allclose(lines[f"collision (step {int(r['collision_step'])})"], sequence["contact_points"][:, :2])
    assert plan.get_title() == f"{r['scene_id']} / {r['sequence_id']} / {sid}"


def test_unknown_sample(fake_dataset: Dataset, tmp_path: Path) -> None:
    """Forty sample ids: the message lists 20 of them, says how many, and keeps the close matches."""
    with pytest.raises(BenchmarkError, match=r"unknown fake_tiny sample 'scene_0000_seq_000_w9'\. Did you mean one of "
                       r"'scene_0000_seq_000_w0\d'.*\? Valid \(40\): scene_0000_seq_000_w00, .* and 20 more$"):
        show_sample(fake_dataset, "scene_0000_seq_000_w9", tmp_path)


def test_height_classes() -> None:
    assert [height_class(0.2, 0.2), height_class(0.5, 0.5), height_class(1.0, 1.0),
            height_class(1.9, 0.1)] == [0, 1, 2, 3]
