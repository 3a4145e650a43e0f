"""`copilot-bench tables`: runs are published into leaderboards/, which alone rebuild the tables."""
from __future__ import annotations

import json
import shutil

from result_factory import result_dict

from benchmark.cli import main


def test_tables_publish_runs_and_rebuild_byte_for_byte(tmp_path, capsys):
    runs, boards = tmp_path / "runs", tmp_path / "leaderboards"
    for split in ("unseen_motions", "unseen_scenes"):
        folder = runs / "synth-tiny" / "cpu" / "copilot_4d_stv_full-all-rgb-map-tiny-seed0" / split
        folder.mkdir(parents=True)
        (folder / "result.json").write_text(json.dumps(result_dict(split=split)))
    args = ["tables", f"paths.runs={runs}", f"paths.leaderboards={boards}"]
    main(args)
    first = {p: p.read_bytes() for p in boards.rglob("*") if p.is_file()}
    assert boards / "synth-tiny" / "cpu" / "table1.md" in first
    assert len(list((boards / "synth-tiny" / "cpu" / "results").glob("*.json"))) == 2
    # A fresh clone has no runs/: the committed results alone rebuild the same bytes.
    shutil.rmtree(runs)
    main(args)
    assert {p: p.read_bytes() for p in boards.rglob("*") if p.is_file()} == first
