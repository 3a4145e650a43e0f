"""Adding a split is its YAML and its subset in a split file: nothing else in the harness names splits.

The harness reads its split records when it is imported, so the test runs a copy of the package with one
more ``conf/split/*.yaml`` in a subprocess, as a user who adds a split would.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

_SPLIT_YAML = """\
# Sequences recorded in rooms of a kind no other subset holds.
name: unseen_rooms
subset: test_unseen_rooms
title: "Unseen Rooms"
short: "R"
"""

_SCRIPT = """\
import json, sys
from pathlib import Path

from benchmark.cli import main
from benchmark.data.splits import read_split
from tests.results.result_factory import result_dict

work = Path(sys.argv[1])
subsets = {"train": ["s0"], "val": ["s1"], "test_unseen_motions": ["s2"], "test_unseen_scenes": ["s3"],
           "test_unseen_rooms": ["s4", "s5"]}
split_file = work / "rooms.v1.json"
split_file.write_text(json.dumps({"tier": "rooms", "version": 1, "dataset": "rooms", "labels_sha256": "l" * 64,
                                  "subsets": subsets}))
assert read_split(split_file).subset("test_unseen_rooms") == ["s4", "s5"]
for split in ("unseen_motions", "unseen_scenes", "unseen_rooms"):
    folder = work / "runs" / "synth-tiny" / "cpu" / "copilot_4d_stv_full-all-rgb-map-tiny-seed0" / split
    folder.mkdir(parents=True)
    (folder / "result.json").write_text(json.dumps(result_dict(split=split)))
main(["tables", f"paths.runs={work / 'runs'}", f"out={work / 'board'}"])
"""


def test_a_split_added_as_a_yaml_reaches_split_files_and_every_table(tmp_path):
    package = tmp_path / "package"
    shutil.copytree(REPO / "benchmark", package / "benchmark", ignore=shutil.ignore_patterns("__pycache__"))
    (package / "benchmark" / "conf" / "split" / "unseen_rooms.yaml").write_text(_SPLIT_YAML)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(package), str(REPO)])}
    proc = subprocess.run([sys.executable, "-c", _SCRIPT, str(tmp_path)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    board = tmp_path / "board" / "synth-tiny" / "cpu"
    assert "Col (R)" in (board / "table1.md").read_text()
    assert "Unseen Rooms" in (board / "table1.tex").read_text()
    assert any(",unseen_rooms,col_acc," in line for line in (board / "table1.csv").read_text().splitlines())
    assert json.loads((board / "results" / "copilot_4d_stv_full-all-rgb-map__unseen_rooms.json").read_text())[
        "split"]["name"] == "unseen_rooms"
    page = next((tmp_path / "board").rglob("*.html")).read_text()
    assert "Unseen Rooms" in page
