"""End to end on a generated synth_tiny: run, reuse, resume, refuse, re-score."""
from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pandas as pd
import pytest

from benchmark.cli import main


def _run(capsys, tiny_data_root, runs, *extra):
    """``run`` on synth_tiny under smoke, with 50 replicates unless ``extra`` sets them (a key is given once)."""
    replicates = [] if any(a.startswith("bootstrap.replicates=") for a in extra) else ["bootstrap.replicates=50"]
    main(["run", "data=synth_tiny", "protocol=smoke", f"paths.data={tiny_data_root}", f"paths.runs={runs}",
          *replicates, *extra])
    out = capsys.readouterr().out.strip().splitlines()
    return out


@pytest.fixture(scope="module")
def finished(tmp_path_factory, tiny_data_root):
    """One smoke training of the paper's model, evaluated on unseen scenes."""
    runs = tmp_path_factory.mktemp("runs")
    main(["run", "model=copilot_4d_stv_full", "split=unseen_scenes", "data=synth_tiny", "protocol=smoke",
          f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=50"])
    (folder,) = [p.parent for p in runs.rglob("result.json")]
    return runs, folder


def test_run_folder_has_everything(finished):
    runs, folder = finished
    result = json.loads((folder / "result.json").read_text())
    assert result["schema_version"] == 1 and result["status"] == "complete"
    assert result["model"]["name"] == "copilot_4d_stv_full" and result["split"]["name"] == "unseen_scenes"
    for key in ("col_acc", "f1@4", "f1@6", "f1@10", "prec@10", "rec@10", "kl", "col_auroc", "gated_f1@4", "gated_kl"):
        assert key in result["metrics"]
    assert result["curves"]["bootstrap"]["n_boot"] == 50  # replicates for paired pictures
    acc = result["metrics"]["col_acc"]
    assert acc["ci_low"] <= acc["value"] <= acc["ci_high"]
    assert len(result["split"]["sha256"]) == 64 and result["data"]["labels_hash"]
    assert result["provenance"]["git_revision"] is None or len(result["provenance"]["git_revision"]) == 40
    assert result["timing"]["train_wall_s"] > 0
    predictions = pd.read_parquet(folder / "predictions.parquet")
    assert list(predictions.columns[:3]) == ["sample_id", "col_prob", "joint_prob"]
    assert len(predictions) == result["counts"]["windows"]
    assert (folder / "maps.npy").exists() and (folder / "config.yaml").exists()
    assert (folder.parent / "model.pt").exists() and (folder.parent / "checkpoints" / "last.ckpt").exists()


def test_finished_run_is_reused_and_prints_folder_last(finished, capsys, tiny_data_root):
    runs, folder = finished
    before = (folder / "result.json").read_bytes()
    out = _run(capsys, tiny_data_root, runs, "model=copilot_4d_stv_full", "split=unseen_scenes")
    assert out[-1] == str(folder)
    assert any("reusing" in line for line in out)
    assert (folder / "result.json").read_bytes() == before


def test_other_split_reuses_the_training(finished, capsys, tiny_data_root):
    runs, folder = finished
    model_mtime = (folder.parent / "model.pt").stat().st_mtime_ns
    out = _run(capsys, tiny_data_root, runs, "model=copilot_4d_stv_full", "split=unseen_motions")
    assert out[-1] == str(folder.parent / "unseen_motions")
    assert any("finished training found" in line for line in out)
    assert (folder.parent / "model.pt").stat().st_mtime_ns == model_mtime
    assert (json.loads((folder.parent / "unseen_motions" / "result.json").read_text())["split"]["subset"]
            == "test_unseen_motions")


def test_interrupted_training_needs_resume(tmp_path, capsys, tiny_data_root):
    runs = tmp_path / "runs"
    _run(capsys, tiny_data_root, runs, "model=copilot_3d_st", "model.views=root", "split=unseen_motions")
    (result,) = runs.rglob("result.json")
    train_dir = result.parent.parent
    # Simulate a kill after the last checkpoint was written but before the training was marked done.
    shutil.rmtree(result.parent)
    (train_dir / "train.json").unlink()
    (train_dir / "model.pt").unlink()
    with pytest.raises(SystemExit) as exc:
        _run(capsys, tiny_data_root, runs, "model=copilot_3d_st", "model.views=root", "split=unseen_motions")
    assert exc.value.code == 2
    assert "holds an interrupted training (last checkpoint after epoch 0); pass resume=true" in capsys.readouterr().err
    out = _run(capsys, tiny_data_root, runs, "model=copilot_3d_st", "model.views=root", "split=unseen_motions",
               "resume=true")
    assert out[-1] == str(result.parent)
    assert any("resuming the interrupted training" in line for line in out)
    assert json.loads((train_dir / "train.json").read_text())["resumed_at_epochs"] == [1]


def _refused(capsys, tiny_data_root, runs, *extra) -> str:
    with pytest.raises(SystemExit) as exc:
        _run(capsys, tiny_data_root, runs, "model=copilot_4d_stv_full", *extra)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def test_finished_run_is_not_reused_under_another_protocol(finished, capsys, tiny_data_root):
    """Issue 11.3: `protocol.max_epochs=2` after a smoke run printed "finished run found, reusing it"."""
    runs, folder = finished
    err = _refused(capsys, tiny_data_root, runs, "split=unseen_scenes", "protocol.max_epochs=2")
    assert f"finished run {folder} was made with other settings: protocol.max_epochs (1 there, 2 now)" in err
    err = _refused(capsys, tiny_data_root, runs, "split=unseen_scenes", "bootstrap.replicates=10")
    assert "bootstrap.replicates (50 there, 10 now)" in err


def test_other_split_names_the_protocol_key_not_other_data(finished, tmp_path, capsys, tiny_data_root):
    """The other split's refusal used to say "made for other data" for a protocol change."""
    runs, folder = finished
    copy = tmp_path / "runs"
    shutil.copytree(runs, copy, ignore=shutil.ignore_patterns("unseen_motions"))
    train_dir = copy / folder.parent.relative_to(runs)
    err = _refused(capsys, tiny_data_root, copy, "split=unseen_motions", "protocol.max_epochs=2")
    assert f"training in {train_dir} was made with other settings: protocol.max_epochs (1 there, 2 now)" in err
    assert "other data" not in err and "protocol_sha256" not in err


def test_result_records_its_settings(finished):
    runs, folder = finished
    settings = json.loads((folder / "result.json").read_text())["settings"]
    assert settings["protocol"]["name"] == "smoke" and settings["protocol"]["max_epochs"] == 1
    assert settings["bootstrap"] == {"replicates": 50, "seed": 0, "unit": "auto"} and settings["seed"] == 0
    assert (settings["trainer"]["precision"] == "32-true"
            and settings["adapter_code"]["module"] == "baselines.copilot_4d")
    assert settings["model"]["name"] == "copilot_4d_stv_full" and settings["model"]["size"] == "tiny"


def _copy_with_result(finished, tmp_path, edit):
    """A copy of the finished runs root whose run's result.json went through ``edit``; (root, run folder)."""
    runs, folder = finished
    copy = tmp_path / "runs"
    shutil.copytree(runs, copy)
    target = copy / folder.relative_to(runs)
    result = json.loads((target / "result.json").read_text())
    edit(result)
    (target / "result.json").write_text(json.dumps(result))
    return copy, target


def test_older_result_without_settings_is_compared_through_its_config(finished, tmp_path, capsys, tiny_data_root):
    """A result written before results recorded their settings: config.yaml beside it decides."""
    copy, target = _copy_with_result(finished, tmp_path, lambda result: result.pop("settings"))
    out = _run(capsys, tiny_data_root, copy, "model=copilot_4d_stv_full", "split=unseen_scenes")
    assert any("reusing" in line for line in out)
    err = _refused(capsys, tiny_data_root, copy, "split=unseen_scenes", "protocol.batch_size=2")
    assert "protocol.batch_size (4 there, 2 now)" in err
    (target / "config.yaml").unlink()
    err = _refused(capsys, tiny_data_root, copy, "split=unseen_scenes")
    assert "records no settings and has no config.yaml to compare" in err


def test_finished_run_of_another_split_file_is_not_reused(finished, tmp_path, capsys, tiny_data_root):
    copy, _ = _copy_with_result(finished, tmp_path, lambda result: result["split"].update(sha256="0" * 64))
    err = _refused(capsys, tiny_data_root, copy, "split=unseen_scenes")
    assert "split_sha256 ('0000000000000000" in err


def test_prior_floor_row_needs_no_training(tmp_path, capsys, tiny_data_root):
    out = _run(capsys, tiny_data_root, tmp_path, "model=prior", "split=unseen_scenes")
    result = json.loads((Path(out[-1]) / "result.json").read_text())
    assert result["model"]["name"] == "prior"
    assert result["training"]["epochs"] == 0
    # the prior's map is the uniform map, so gating cannot change its KL
    assert result["metrics"]["gated_kl"]["value"] == pytest.approx(result["metrics"]["kl"]["value"], rel=1e-5)


def test_score_rescoring_matches_the_run(finished, capsys, tiny_data_root):
    runs, folder = finished
    main(["score", str(folder / "predictions.parquet"), "split=unseen_scenes", "data=synth_tiny",
          "protocol=smoke", f"paths.data={tiny_data_root}", "bootstrap.replicates=50"])
    out = capsys.readouterr().out
    result = json.loads((folder / "result.json").read_text())
    line = next(row for row in out.splitlines() if row.startswith("col_acc"))
    assert f"{result['metrics']['col_acc']['value']:.4f}" in line
    kl_line = next(row for row in out.splitlines() if row.startswith("kl "))
    assert f"{result['metrics']['kl']['value']:.4f}" in kl_line
    gated_line = next(row for row in out.splitlines() if row.startswith("gated_kl "))  # the uniform terms of both paths
    assert f"{result['metrics']['gated_kl']['value']:.4f}" in gated_line


def test_validate_predictions_file(finished, capsys, tiny_data_root):
    runs, folder = finished
    main(["validate", f"predictions={folder / 'predictions.parquet'}", "split=unseen_scenes", "data=synth_tiny",
          f"paths.data={tiny_data_root}"])
    assert capsys.readouterr().out.startswith("ok: ")


def test_imported_dataset_runs_with_its_own_split(tmp_path, capsys, tiny_data_root):
    """export-official -> import-official -> run: a native dataset needs no tier config or shipped split."""
    import hashlib

    from benchmark.data.format import open_dataset
    from benchmark.data.official import export_official

    release = export_official(open_dataset(tiny_data_root / "synth_tiny"), tmp_path / "release")
    data = tmp_path / "data"
    main(["import-official", str(release), "name=imported", f"paths.data={data}"])
    main(["run", "model=prior", "data=imported", "split=unseen_scenes", "protocol=smoke", f"paths.data={data}",
          f"paths.runs={tmp_path / 'runs'}", "bootstrap.replicates=50"])
    folder = Path(capsys.readouterr().out.strip().splitlines()[-1])
    result = json.loads((folder / "result.json").read_text())
    split_file = data / "imported" / "imported.v1.json"
    assert result["data"]["name"] == "imported" and "runs/imported/smoke/" in str(folder)
    assert result["split"]["sha256"] == hashlib.sha256(split_file.read_bytes()).hexdigest()


def test_score_reads_the_views_of_maps_from_the_run_config(finished, capsys, tmp_path, tiny_data_root):
    """Maps of a custom view list score when config.yaml names the views; otherwise a clear error."""
    import numpy as np

    runs, folder = finished
    sub = tmp_path / "two_views"
    sub.mkdir()
    shutil.copy(folder / "predictions.parquet", sub)
    args = ["score", str(sub / "predictions.parquet"), "split=unseen_scenes", "data=synth_tiny", "protocol=smoke",
            f"paths.data={tiny_data_root}", "bootstrap.replicates=20"]
    np.save(sub / "maps.npy", np.load(folder / "maps.npy")[:, 1])            # one view, no view axis
    with pytest.raises(SystemExit):
        main(args)
    assert "maps.npy has shape" in capsys.readouterr().err
    np.save(sub / "maps.npy", np.load(folder / "maps.npy")[:, [1, 5]])      # head, right_knee
    with pytest.raises(SystemExit):
        main(args)
    assert "maps.npy has 2 views; without a config.yaml (model.views) beside it" in capsys.readouterr().err
    (sub / "config.yaml").write_text("model:\n  views: [right_knee, head]\n")
    main(args)
    assert any(line.startswith("kl ") for line in capsys.readouterr().out.splitlines())
    (sub / "config.yaml").write_text("model:\n  views: root\n")
    with pytest.raises(SystemExit):
        main(args)
    assert "maps.npy has 2 views but" in capsys.readouterr().err


def test_edited_weights_or_predictions_are_never_reused(capsys, tiny_data_root, tmp_path):
    """A finished training is reused only with the model.pt it wrote, a finished result only with the
    files it hashed (before, the edited weights were evaluated and the edited predictions shown)."""
    from tests.cli_helpers import cli_fails

    runs = tmp_path / "runs"
    args = ["model=copilot_3d_st", "model.views=root"]
    _run(capsys, tiny_data_root, runs, *args, "split=unseen_scenes")
    (folder,) = [p.parent for p in runs.rglob("result.json")]
    train = json.loads((folder.parent / "train.json").read_text())
    assert len(train["checkpoint_sha256"]) == 64
    predictions = folder / "predictions.parquet"
    original = predictions.read_bytes()
    frame = pd.read_parquet(predictions)
    frame["col_prob"] = 1 - frame["col_prob"]
    frame.to_parquet(predictions)
    base = ["run", "data=synth_tiny", "protocol=smoke", f"paths.data={tiny_data_root}", f"paths.runs={runs}",
            "bootstrap.replicates=50", *args]
    cli_fails(capsys, [*base, "split=unseen_scenes"], f"{predictions} has sha256", "it was changed after evaluation")
    predictions.write_bytes(original)
    kl_terms = folder / "kl_terms.parquet"
    kept = kl_terms.read_bytes()
    kl_terms.unlink()
    cli_fails(capsys, [*base, "split=unseen_scenes"], f"lists {kl_terms} as an artifact, but it is missing")
    kl_terms.write_bytes(kept)
    model = folder.parent / "model.pt"
    model.write_bytes(model.read_bytes() + b"\0")
    cli_fails(capsys, [*base, "split=unseen_motions"], f"{model} is not the file its training wrote",
              "restore it or delete")
    assert not (folder.parent / "unseen_motions").exists()
    record = folder.parent / "train.json"
    record.write_text(json.dumps({**train, "epochs": "x"}))
    cli_fails(capsys, [*base, "split=unseen_motions"], f"{record}: field 'epochs' is 'x'; must be a whole number")


@pytest.mark.parametrize(("record", "message"), [
    ([1, 2], "a training record is a JSON object, got list"),
    ({"best_epoch": -4, "train_wall_s": 1.0}, "field 'best_epoch' is -4; must be a whole number of at least 0 or null"),
    ({"epochs": True, "train_wall_s": 1.0}, "field 'epochs' is True; must be a whole number"),
    ({"epochs": 3}, "field 'train_wall_s' is None; must be a finite number of seconds"),
    ({"epochs": 3, "train_wall_s": float("inf")}, "field 'train_wall_s' is inf; must be a finite number"),
])
def test_a_training_record_with_impossible_fields_is_refused(tmp_path, record, message):
    from benchmark.errors import BenchmarkError
    from benchmark.train.runner import _check_record

    with pytest.raises(BenchmarkError, match=re.escape(f"{tmp_path / 'train.json'}: {message}")):
        _check_record(record, tmp_path / "train.json")
