"""`copilot-bench submit BUNDLE`: a team's predictions, without code, scored into results the board ranks."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from benchmark.cli import main
from tests.cli_helpers import cli_fails

META = {"name": "team_x_net", "dataset": "synth_tiny", "protocol": "smoke", "views": "root", "modality": "rgb",
        "map": True, "num_parameters": 4321, "package": "team-x", "version": "0.3", "description": "a test entry"}


@pytest.fixture(scope="module")
def bundle(tmp_path_factory, tiny_data_root):
    """A bundle made from a smoke run's unseen-scenes predictions (and maps), plus the run they came from."""
    runs = tmp_path_factory.mktemp("runs")
    main(["run", "model=copilot_3d_st", "model.views=root", "split=unseen_scenes", "data=synth_tiny",
          "protocol=smoke", f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=20"])
    folder = next(runs.rglob("unseen_scenes"))
    out = tmp_path_factory.mktemp("bundle")
    shutil.copyfile(folder / "predictions.parquet", out / "unseen_scenes.parquet")
    shutil.copyfile(folder / "maps.npy", out / "unseen_scenes.maps.npy")
    (out / "submission.json").write_text(json.dumps(META))
    return out, runs, folder


def test_a_bundle_is_scored_into_a_result_and_ranked(bundle, capsys, tmp_path, tiny_data_root):
    out, runs, run_folder = bundle
    main(["submit", str(out), f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=20"])
    printed = capsys.readouterr().out.strip().splitlines()
    folder = Path(printed[-1])
    result = json.loads((folder / "unseen_scenes" / "result.json").read_text())
    assert result["model"]["name"] == "team_x_net" and result["model"]["size"] == "submission"
    assert result["settings"]["adapter_code"]["distribution"] == "team-x"
    ran = json.loads((run_folder / "result.json").read_text())
    assert result["metrics"]["col_acc"] == ran["metrics"]["col_acc"]       # the same predictions, the same numbers
    assert result["metrics"]["kl"]["value"] == pytest.approx(ran["metrics"]["kl"]["value"], rel=1e-4)
    board = tmp_path / "board"
    main(["tables", f"paths.runs={runs}", f"out={board}"])
    md = (board / "synth_tiny" / "smoke" / "other_models.md").read_text()
    assert "| team_x_net | root | rgb | yes | team-x 0.3 | 4,321 | measured |" in md
    cli_fails(capsys, ["submit", str(out), f"paths.data={tiny_data_root}", f"paths.runs={runs}"],
              "was scored already; delete that folder to score it again")


@pytest.mark.parametrize("edit, message", [
    (lambda m: m.pop("protocol"), "missing key(s) protocol; valid: name, dataset, protocol"),
    (lambda m: m.update(colour="red"), "unknown key(s) colour"),
    (lambda m: m.update(name="../up"), "submission.json name='../up': must be one folder name"),
    (lambda m: m.update(modality="ir"), "unknown submission.json modality 'ir'"),
    (lambda m: m.update(num_parameters=-1), "num_parameters must be an integer >= 0, got -1"),
    (lambda m: m.update(map="yes"), "map must be true or false, got 'yes'"),
    (lambda m: m.update(views="elbow"), "elbow"),
])
def test_bad_metadata_is_one_line(edit, message, bundle, capsys, tmp_path, tiny_data_root):
    out, _, _ = bundle
    copy = tmp_path / "b"
    shutil.copytree(out, copy)
    meta = dict(META)
    edit(meta)
    (copy / "submission.json").write_text(json.dumps(meta))
    cli_fails(capsys, ["submit", str(copy), f"paths.data={tiny_data_root}", f"paths.runs={tmp_path / 'runs'}"], message)


def test_predictions_for_other_windows_are_refused(bundle, capsys, tmp_path, tiny_data_root):
    out, _, _ = bundle
    copy = tmp_path / "b"
    shutil.copytree(out, copy)
    (copy / "unseen_scenes.parquet").rename(copy / "unseen_motions.parquet")     # wrong split's windows
    (copy / "unseen_scenes.maps.npy").rename(copy / "unseen_motions.maps.npy")
    cli_fails(capsys, ["submit", str(copy), f"paths.data={tiny_data_root}", f"paths.runs={tmp_path / 'runs'}"],
              "predictions")
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "submission.json").write_text(json.dumps(META))
    cli_fails(capsys, ["submit", str(empty), f"paths.data={tiny_data_root}"], "holds no predictions: expected")


def test_a_bundle_that_is_no_bundle_is_one_line(capsys, tmp_path, tiny_data_root):
    args = [f"paths.data={tiny_data_root}", f"paths.runs={tmp_path / 'runs'}"]
    cli_fails(capsys, ["submit", str(tmp_path / "nowhere"), *args], "is not a folder (it holds submission.json")
    (tmp_path / "b").mkdir()
    cli_fails(capsys, ["submit", str(tmp_path / "b"), *args], "has no submission.json")
    (tmp_path / "b" / "submission.json").write_text("{not json")
    cli_fails(capsys, ["submit", str(tmp_path / "b"), *args], "submission.json: not valid JSON")
    cli_fails(capsys, ["submit", *args], "submit needs a bundle folder")
