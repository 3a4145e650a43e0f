"""Plots come from stored curves only; results without a PR curve are left out."""
from __future__ import annotations

from pathlib import Path

from benchmark.results.plots import write_plots
from benchmark.results.schema import validate_result
from tests.results.result_factory import result_dict


def test_writes_pngs_per_split(tmp_path: Path) -> None:
    records = [
        validate_result(result_dict(split="unseen_motions")),
        validate_result(result_dict(split="unseen_scenes", model="time2col", views="root")),
    ]
    paths = write_plots(records, tmp_path)
    assert [p.name for p in paths] == [
        "pr_unseen_motions.png", "reliability_unseen_motions.png",
        "pr_unseen_scenes.png", "reliability_unseen_scenes.png",
    ]
    assert all(p.read_bytes().startswith(b"\x89PNG") for p in paths)


def test_skips_missing_curves(tmp_path: Path) -> None:
    no_pr = result_dict()
    no_pr["curves"]["pr"] = None  # an all-negative split has no PR curve
    empty = result_dict(model="time2col", views="root")
    empty["curves"] = {}
    paths = write_plots([validate_result(no_pr), validate_result(empty)], tmp_path)
    assert [p.name for p in paths] == ["reliability_unseen_motions.png"]
