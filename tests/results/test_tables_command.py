"""`copilot-bench tables`: runs are published into leaderboards/, which alone rebuild the tables."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from benchmark.atomic import STAGING_MARK
from benchmark.avoid.report import SCHEMA_VERSION as AVOIDANCE_SCHEMA
from benchmark.avoid.report import publish_avoidance
from benchmark.cli import main
from benchmark.errors import BenchmarkError
from benchmark.results.publish import publish_results
from tests.results.result_factory import result_dict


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


def _run(runs, run, split="unseen_motions", **fields):
    folder = runs / "synth-tiny" / "cpu" / run / split
    folder.mkdir(parents=True)
    (folder / "result.json").write_text(json.dumps(result_dict(split=split, **fields)))
    return folder


def test_two_runs_of_one_row_are_an_error_not_a_silent_overwrite(tmp_path, capsys):
    runs, boards = tmp_path / "runs", tmp_path / "leaderboards"
    _run(runs, "copilot_4d_stv_full-all-rgb-map-tiny-seed0", run_id="seed0-run")
    _run(runs, "copilot_4d_stv_full-all-rgb-map-tiny-seed1", run_id="seed1-run", value=0.9)
    with pytest.raises(SystemExit) as exc:
        main(["tables", f"paths.runs={runs}", f"paths.leaderboards={boards}"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "two results for row copilot_4d_stv_full-all-rgb-map on unseen_motions" in err
    assert "run seed0-run (" in err and "seed0/unseen_motions/result.json" in err
    assert "run seed1-run (" in err and "seed1/unseen_motions/result.json" in err
    assert not boards.exists()  # checked before anything is published


def test_a_published_run_replaces_the_leaderboards_older_entry(tmp_path):
    runs, boards = tmp_path / "runs", tmp_path / "leaderboards"
    old = _run(tmp_path / "old", "copilot_4d_stv_full-all-rgb-map-tiny-seed0", run_id="old-run")
    (published,) = publish_results([old / "result.json"], boards)
    new = _run(runs, "copilot_4d_stv_full-all-rgb-map-tiny-seed0", run_id="new-run")
    assert publish_results([new / "result.json"], boards) == [published]
    assert json.loads(published.read_text())["run_id"] == "new-run"


def _avoidance(split="unseen_scenes") -> dict:
    rate = {"value": 0.5, "ci_low": 0.0, "ci_high": 1.0, "count": 1, "total": 2}
    return {"schema_version": AVOIDANCE_SCHEMA, "model": {"name": "copilot_3d_st", "views": "root", "modality": "rgb"},
            "checkpoint": "runs/x/model.pt", "split": {"name": split, "subset": f"test_{split}"},
            "settings": {"delta_deg": 5.0, "threshold": 0.5, "side": "each_step"},
            "counts": {"sequences": 2}, "seeds": {"bootstrap_unit": "sequence"},
            "policies": {p: {"avoided": rate, "false_intervention": rate} for p in ("none", "oracle", "model")}}


def test_publish_avoidance_copies_results_and_rebuilds_the_table_from_them(tmp_path):
    runs, boards = tmp_path / "runs", tmp_path / "leaderboards"
    for split in ("unseen_motions", "unseen_scenes"):
        folder = runs / "synth-tiny" / "cpu" / "copilot_3d_st-root-rgb-map-tiny-seed0" / split
        folder.mkdir(parents=True)
        (folder / "avoidance.json").write_text(json.dumps(_avoidance(split)))
    (table,) = publish_avoidance(runs, boards)
    assert table == boards / "synth-tiny" / "cpu" / "avoidance.md"
    assert sorted(p.name for p in (boards / "synth-tiny" / "cpu" / "avoidance").iterdir()) == [
        "copilot_3d_st-root-rgb-map-tiny-seed0__unseen_motions.json",
        "copilot_3d_st-root-rgb-map-tiny-seed0__unseen_scenes.json"]
    text = table.read_text()
    assert "| copilot_3d_st (root, rgb) | unseen_motions |" in text and "| 29 |" in text
    shutil.rmtree(runs)  # a fresh clone: the committed copies alone give the same table
    assert publish_avoidance(runs, boards) == [table] and table.read_text() == text


def _replayed_with(runs: Path, weights: bytes, split: str = "unseen_scenes") -> Path:
    """A schema-2 avoidance result of root 3D ST (with maps) replayed with ``weights``."""
    import hashlib

    folder = runs / "synth-tiny" / "cpu" / "copilot_3d_st-root-rgb-map-tiny-seed0" / split
    folder.mkdir(parents=True)
    record = _avoidance(split)
    record["model"]["map"] = True
    record.update(checkpoint_sha256=hashlib.sha256(weights).hexdigest(), data={"name": "synth-tiny"})
    (folder / "avoidance.json").write_text(json.dumps(record))
    return folder / "avoidance.json"


def test_publish_avoidance_refuses_a_replay_of_other_weights_than_the_board_publishes(tmp_path):
    runs, boards = tmp_path / "runs", tmp_path / "leaderboards"
    weights = boards / "synth-tiny" / "cpu" / "results" / "copilot_3d_st-root-rgb-map.model.pt"
    weights.parent.mkdir(parents=True)
    weights.write_bytes(b"the board's weights")
    _replayed_with(runs, b"the weights before the row was retrained")
    with pytest.raises(BenchmarkError, match=r"copilot_3d_st-root-rgb-map-tiny-seed0__unseen_scenes.json was replayed "
                                             r"with weights sha256 \w{12}…, but the board's "
                                             r"copilot_3d_st-root-rgb-map.model.pt is \w{12}… .*`copilot-bench avoid "
                                             r"model=copilot_3d_st checkpoint=\S+model.pt data=synth-tiny "
                                             r"split=unseen_scenes`, or delete it"):
        publish_avoidance(runs, boards)


def test_publish_avoidance_takes_a_replay_of_the_boards_weights_or_of_a_model_not_on_it(tmp_path):
    runs, boards = tmp_path / "runs", tmp_path / "leaderboards"
    _replayed_with(runs, b"weights of a row the board does not show")
    assert publish_avoidance(runs, boards) == [boards / "synth-tiny" / "cpu" / "avoidance.md"]
    weights = boards / "synth-tiny" / "cpu" / "results" / "copilot_3d_st-root-rgb-map.model.pt"
    weights.parent.mkdir(parents=True)
    weights.write_bytes(b"weights of a row the board does not show")
    assert publish_avoidance(tmp_path / "no-runs", boards) == [boards / "synth-tiny" / "cpu" / "avoidance.md"]


def test_publish_avoidance_names_a_result_outside_the_run_layout(tmp_path):
    stray = tmp_path / "runs" / "elsewhere" / "avoidance.json"
    stray.parent.mkdir(parents=True)
    stray.write_text(json.dumps(_avoidance()))
    with pytest.raises(BenchmarkError, match=f"{stray}: an avoidance result under .*runs must lie at "
                                             "<data>/<protocol>/<run>/<split>/avoidance.json"):
        publish_avoidance(tmp_path / "runs", tmp_path / "leaderboards")
    assert publish_avoidance(tmp_path / "no-runs", tmp_path / "leaderboards") == []


def _with_artifacts(folder, predictions=b"parquet bytes", model=b"weights"):
    from benchmark.atomic import sha256_file

    (folder / "predictions.parquet").write_bytes(predictions)
    (folder.parent / "model.pt").write_bytes(model)
    result = json.loads((folder / "result.json").read_text())
    result["artifacts"] = {"predictions": {"file": "predictions.parquet",
                                           "sha256": sha256_file(folder / "predictions.parquet")},
                           "model": {"file": "../model.pt", "sha256": sha256_file(folder.parent / "model.pt")}}
    (folder / "result.json").write_text(json.dumps(result))
    return folder


def test_published_results_carry_their_predictions_and_weights(tmp_path):
    runs, boards = tmp_path / "runs", tmp_path / "leaderboards"
    run = "copilot_4d_stv_full-all-rgb-map-tiny-seed0"
    for split in ("unseen_motions", "unseen_scenes"):
        _with_artifacts(_run(runs, run, split=split), predictions=split.encode())
    publish_results(sorted(runs.rglob("result.json")), boards)
    folder = boards / "synth-tiny" / "cpu" / "results"
    row = "copilot_4d_stv_full-all-rgb-map"
    assert (folder / f"{row}__unseen_scenes.predictions.parquet").read_bytes() == b"unseen_scenes"
    assert (folder / f"{row}__unseen_motions.predictions.parquet").read_bytes() == b"unseen_motions"
    assert (folder / f"{row}.model.pt").read_bytes() == b"weights"


def test_an_artifact_changed_after_evaluation_is_refused(tmp_path):
    runs, boards = tmp_path / "runs", tmp_path / "leaderboards"
    folder = _with_artifacts(_run(runs, "copilot_4d_stv_full-all-rgb-map-tiny-seed0"))
    (folder / "predictions.parquet").write_bytes(b"edited")
    with pytest.raises(BenchmarkError, match=r"predictions.parquet has sha256 .* recorded .* changed after evaluation"):
        publish_results([folder / "result.json"], boards)
    (folder / "predictions.parquet").unlink()
    with pytest.raises(BenchmarkError, match=r"lists .*predictions.parquet as an artifact, but it is missing"):
        publish_results([folder / "result.json"], boards)
    assert not (boards / "synth-tiny" / "cpu" / "results").exists()


def test_tables_out_writes_elsewhere_and_a_failure_leaves_the_board_as_it_was(tmp_path, capsys):
    """Issues 26.9 and 27.1: tables published results before checking they could share a table (and then
    stayed blocked), left half-written output and ``.tmp`` files behind, and had no folder of its own."""
    runs, boards, mine = tmp_path / "runs", tmp_path / "leaderboards", tmp_path / "mine"
    _run(runs, "copilot_4d_stv_full-all-rgb-map-tiny-seed0")
    main(["tables", f"paths.runs={runs}", f"paths.leaderboards={boards}", f"out={mine}"])
    printed = capsys.readouterr().out.splitlines()
    assert not boards.exists() and (mine / "synth-tiny" / "cpu" / "table1.md").is_file()
    assert all(line.startswith(str(mine)) for line in printed)
    before = {p: p.read_bytes() for p in mine.rglob("*") if p.is_file()}
    _run(runs, "copilot_3d_st-root-rgb-map-tiny-seed0", model="copilot_3d_st", views="root",
         labels_hash="x" * 64)                                                    # cannot share the table
    with pytest.raises(SystemExit):
        main(["tables", f"paths.runs={runs}", f"out={mine}"])
    assert "disagree on labels_hash" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in mine.rglob("*") if p.is_file()} == before      # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "runs"]            # nothing left aside
    (tmp_path / ".mine.tables.tmp").mkdir()                                          # a killed earlier tables
    (tmp_path / ".mine.tables.tmp" / STAGING_MARK).touch()                           # left its marked staging
    shutil.rmtree(runs / "synth-tiny" / "cpu" / "copilot_3d_st-root-rgb-map-tiny-seed0")
    main(["tables", f"paths.runs={runs}", f"out={mine}"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "runs"]
    for inside in (runs, runs / "board"):          # later tables would collect the board's copies as runs
        with pytest.raises(SystemExit):
            main(["tables", f"paths.runs={runs}", f"out={inside}"])
        assert f"tables would write the board {inside} where it collects runs from" in capsys.readouterr().err
    assert not (runs / "board").exists()


def test_a_plugin_row_gets_the_other_models_table_with_its_package_and_paired_difference(tmp_path, capsys):
    """Issue 27.1: a trained plug-in showed as "—" everywhere but the forest plots."""
    runs, boards = tmp_path / "runs", tmp_path / "leaderboards"
    ref = _run(runs, "copilot_4d_stv_full-all-rgb-map-tiny-seed0")
    plug = _run(runs, "meancolor-root-rgb-map-tiny-seed0", model="meancolor", views="root", value=0.6)
    for folder in (ref, plug):
        record = json.loads((folder / "result.json").read_text())
        record["settings"] = {"adapter_code": {"adapter": record["model"]["name"], "module": "cb_meancolor",
                                               "distribution": "cb-meancolor", "version": "1.2",
                                               "source_sha256": "0" * 64}}
        (folder / "result.json").write_text(json.dumps(record))
    main(["tables", f"paths.runs={runs}", f"paths.leaderboards={boards}"])
    folder = boards / "synth-tiny" / "cpu"
    md = (folder / "other_models.md").read_text()
    assert "## Other models" in md and "| meancolor | root | rgb | yes | cb-meancolor 1.2 | 1,234 | measured |" in md
    assert "ΔCol (M)" in md and "n/a" in md          # the factory results store no replicates: cannot be paired
    assert "\\Delta" in (folder / "other_models.tex").read_text()
    assert "diff_vs_copilot_4d_stv_full-all-rgb-map:col_acc" in (folder / "other_models.csv").read_text()
    assert "Other models" in (boards / "index.html").read_text()
    assert "meancolor" not in (folder / "table1.md").read_text()


@pytest.mark.parametrize("kind", ["folder", "symlink"])
def test_tables_never_deletes_a_staging_path_it_did_not_make(kind, tmp_path, capsys):
    """An unmarked folder, or a symlink, where tables stages is refused and left as it was."""
    runs, mine = tmp_path / "runs", tmp_path / "mine"
    _run(runs, "copilot_4d_stv_full-all-rgb-map-tiny-seed0")
    precious = tmp_path / "precious"
    precious.mkdir()
    (precious / "notes.txt").write_text("mine")
    in_the_way = tmp_path / ".mine.tables.tmp"
    if kind == "symlink":
        in_the_way.symlink_to(precious)
    else:
        shutil.copytree(precious, in_the_way)
    with pytest.raises(SystemExit):
        main(["tables", f"paths.runs={runs}", f"out={mine}"])
    assert f"{in_the_way} is in the way of staging and was not made by copilot-bench" in capsys.readouterr().err
    assert (precious / "notes.txt").read_text() == "mine" and (in_the_way / "notes.txt").read_text() == "mine"


def test_the_board_readme_shows_the_avoidance_table_and_lists_every_file(tmp_path):
    """``tables`` writes each board's avoidance table before its README, which shows it; the README lists
    every file of the folder, those other commands made (a budget curve) too. No avoidance, no section."""
    runs, boards = tmp_path / "runs", tmp_path / "leaderboards"
    run = _run(runs, "copilot_4d_stv_full-all-rgb-map-tiny-seed0")
    args = ["tables", f"paths.runs={runs}", f"paths.leaderboards={boards}"]
    main(args)
    board = boards / "synth-tiny" / "cpu"
    assert "## Closed-loop avoidance" not in (board / "README.md").read_text()
    (run / "avoidance.json").write_text(json.dumps(_avoidance("unseen_motions")))
    (board / "budget_curve.md").write_text("| budget |\n")
    main(args)
    readme = (board / "README.md").read_text()
    assert "## Closed-loop avoidance" in readme and (board / "avoidance.md").read_text() in readme
    assert readme.index("## Closed-loop avoidance") < readme.index("## Every table and picture")
    for name in ("avoidance.md", "budget_curve.md", "table1.md"):
        assert f"- [{name}]({name})" in readme
