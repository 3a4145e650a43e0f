"""Issue 26, as the attacker typed it: no file runs code, no name leaves its folder, no change goes unnoticed."""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pandas as pd
import pytest
import torch

from benchmark.cli import main
from tests.cli_helpers import cli_fails

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "leaderboards" / "synth_small" / "cpu" / "results" / "copilot_3d_st-root-rgb-map.model.pt"


class _Payload:
    """Pickles as a call of ``os.system``: loading it with ``weights_only=False`` runs the command."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def _poisoned_copy(source: Path, target: Path, marker: Path, key: str = "meta") -> Path:
    ckpt = torch.load(source, weights_only=True)
    ckpt[key] = _Payload(marker)
    target.parent.mkdir(parents=True, exist_ok=True)
    torch.save(ckpt, target)
    return target


@pytest.fixture()
def data_copy(tmp_path: Path, tiny_data_root: Path) -> Path:
    shutil.copytree(tiny_data_root / "synth_tiny", tmp_path / "data" / "synth_tiny")
    return tmp_path / "data"


@pytest.mark.parametrize("command", ["evaluate", "figures", "avoid", "predict"])
def test_a_model_file_with_a_pickle_payload_is_refused_unrun(command, capsys, tmp_path, tiny_data_root):
    """26.1: ``model.pt`` with a payload ran it through predict, avoid and figures."""
    marker = tmp_path / "pwned"
    bad = _poisoned_copy(SHIPPED, tmp_path / "bad" / "model.pt", marker)
    evaluated = tmp_path / "bad" / "unseen_scenes"        # what figures reads: an evaluated run folder
    evaluated.mkdir()
    (evaluated / "config.yaml").write_text("data: {name: synth_tiny}\n")
    (evaluated / "predictions.parquet").write_bytes(b"")
    args = {"evaluate": [str(bad), "data=synth_tiny", "subset=all"],
            "figures": [f"checkpoint={bad.parent}", "data=synth_tiny", f"out={tmp_path / 'fig'}"],
            "avoid": [f"checkpoint={bad}", "data=synth_tiny", "avoid.max_sequences=1"],
            "predict": [f"checkpoint={bad}", f"video={tmp_path}"]}[command]
    cli_fails(capsys, [command, *args, f"paths.data={tiny_data_root}", f"paths.runs={tmp_path / 'runs'}"],
              f"refusing to load checkpoint {bad}: it holds objects other than tensors and plain types")
    assert not marker.exists()


def test_a_plain_run_never_unpickles_a_planted_checkpoint(capsys, tmp_path, tiny_data_root):
    """26.1: a plain ``run`` (no resume=true) ran a payload in checkpoints/last.ckpt, and one in a reused
    training's model.pt."""
    runs = tmp_path / "runs"
    base = ["run", "model=copilot_3d_st", "model.views=root", "split=unseen_motions", "data=synth_tiny",
            "protocol=smoke", f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=10"]
    main(base)
    eval_dir = Path(capsys.readouterr().out.strip().splitlines()[-1])
    train_dir = eval_dir.parent
    marker = tmp_path / "pwned"
    shutil.rmtree(eval_dir)                                   # the next run re-evaluates the reused training
    _poisoned_copy(train_dir / "model.pt", train_dir / "model.pt", marker)
    cli_fails(capsys, base, f"{train_dir / 'model.pt'} is not the file its training wrote")   # its hash, first
    record = json.loads((train_dir / "train.json").read_text())
    del record["checkpoint_sha256"]                           # a record from before the weights were hashed
    (train_dir / "train.json").write_text(json.dumps(record))
    cli_fails(capsys, base, f"refusing to load checkpoint {train_dir / 'model.pt'}")
    assert not marker.exists()
    (train_dir / "train.json").unlink()                       # now an interrupted training
    _poisoned_copy(train_dir / "checkpoints" / "last.ckpt", train_dir / "checkpoints" / "last.ckpt", marker,
                   key="loops")
    cli_fails(capsys, base, f"refusing to load checkpoint {train_dir / 'checkpoints' / 'last.ckpt'}")
    assert not marker.exists()


def test_a_checkpoint_cannot_choose_an_import(capsys, tmp_path, tiny_data_root):
    """26.2: ``ckpt["model"]["_target_"]`` was imported and called with the file's options."""
    ckpt = torch.load(SHIPPED, weights_only=True)
    ckpt["model"] = {"_target_": "torch.hub.load", "views": "root", "modality": "rgb", "map": True, "size": "cpu",
                     "options": {"repo_or_dir": str(tmp_path), "model": "x", "source": "local"}}
    bad = tmp_path / "target.model.pt"
    torch.save(ckpt, bad)
    cli_fails(capsys, ["evaluate", str(bad), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                       f"paths.runs={tmp_path / 'runs'}"],
              "names model _target_ 'torch.hub.load', an import path a file may not choose")


def test_fractional_labels_are_refused_on_open(capsys, tmp_path, data_copy):
    """26.3: every ``col`` 0 -> 0.9 kept the labels hash (truncated to int64); verify said ok."""
    path = data_copy / "synth_tiny" / "windows.parquet"
    windows = pd.read_parquet(path)
    windows["col"] = windows["col"].astype(float).where(windows["col"] == 1, 0.9)
    windows.to_parquet(path, index=False)
    cli_fails(capsys, ["verify", "data=synth_tiny", f"paths.data={data_copy}"],
              "windows.parquet", "column 'col' must be of an integer type, not float64")
    windows["col"] = windows["col"].round().astype("int32").where(windows["col"] == 1, 2)
    windows.to_parquet(path, index=False)
    cli_fails(capsys, ["verify", "data=synth_tiny", f"paths.data={data_copy}"], "column 'col' must hold 0 or 1; row")


def test_fractional_joint_labels_are_refused(capsys, data_copy):
    path = data_copy / "synth_tiny" / "windows.parquet"
    windows = pd.read_parquet(path)
    windows["joint"] = [list(map(float, j)) for j in windows["joint"]]
    windows.to_parquet(path, index=False)
    cli_fails(capsys, ["verify", "data=synth_tiny", f"paths.data={data_copy}"],
              "column 'joint' must hold lists of 0 or 1 integers; row 0")


@pytest.mark.parametrize("name", ["../x", "/tmp/abs", ".", "a/b", ".hidden", ""])
def test_import_names_that_are_paths_are_refused(name, capsys, tmp_path):
    """26.4: ``import-official name=`` was a path: ``../x`` and absolute paths wrote outside the data root."""
    from tests.data.release_fixture import build_release

    release = build_release(tmp_path / "release")
    data = tmp_path / "data" / "root"
    cli_fails(capsys, ["import-official", str(release), f"name={name}", f"paths.data={data}"],
              f"name={name!r}: must be one folder name")
    assert not (tmp_path / "data").exists() and not (tmp_path / "x").exists()


def test_an_import_never_writes_into_or_deletes_a_folder_it_did_not_make(capsys, tmp_path):
    """26.4: an existing folder at the import's path lost its ``parts/`` (user files deleted)."""
    from tests.data.release_fixture import build_release

    release = build_release(tmp_path / "release")
    mine = tmp_path / "data" / "mine"
    (mine / "parts").mkdir(parents=True)
    (mine / "parts" / "notes.txt").write_text("mine")
    cli_fails(capsys, ["import-official", str(release), "name=mine", f"paths.data={tmp_path / 'data'}"],
              f"import target {mine} is not empty (it holds 'parts' and is no unfinished import)")
    assert (mine / "parts" / "notes.txt").read_text() == "mine" and sorted(p.name for p in mine.iterdir()) == ["parts"]


@pytest.mark.parametrize("override", ["data.name=../x", "protocol.name=../../y", "data.name=/abs"])
def test_names_that_would_put_runs_outside_their_roots_are_refused(override, capsys, tmp_path, tiny_data_root):
    """26.7: ``data.name=../x`` and ``protocol.name=../../y`` put run folders and boards outside their roots."""
    cli_fails(capsys, ["run", "model=prior", "data=synth_tiny", "protocol=smoke", override,
                       f"paths.data={tiny_data_root}", f"paths.runs={tmp_path / 'runs'}"],
              f"{override.split('=')[0]}=", "must be one folder name")
    assert not (tmp_path / "runs").exists()


def _smoke_run(capsys, tiny_data_root: Path, runs: Path, *extra: str) -> Path:
    main(["run", "model=copilot_3d_st", "model.views=root", "split=unseen_motions", "data=synth_tiny",
          "protocol=smoke", f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=10", *extra])
    return Path(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory, tiny_data_root):
    """One finished smoke training (its result deleted, so each test reaches the training's reuse check)."""
    runs = tmp_path_factory.mktemp("runs")
    main(["run", "model=copilot_3d_st", "model.views=root", "split=unseen_motions", "data=synth_tiny",
          "protocol=smoke", f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=10"])
    return runs


@pytest.mark.parametrize("override, named", [
    ("trainer.precision=bf16-mixed", "trainer.precision ('32-true' there, 'bf16-mixed' now)"),
    ("trainer.deterministic=true", "trainer.deterministic (False there, True now)"),
    ("protocol.limit_val_batches=1.0", "protocol.limit_val_batches (1 there, 1.0 now)"),   # 1 batch vs all
])
def test_reuse_sees_every_setting_that_changes_a_number(override, named, capsys, smoke_runs, tiny_data_root):
    """26.6: ``trainer.*`` was not in the identity, and ``limit_*_batches`` 1 equalled 1.0 under ``==``."""
    err = cli_fails(capsys, ["run", "model=copilot_3d_st", "model.views=root", "split=unseen_motions",
                             "data=synth_tiny", "protocol=smoke", f"paths.data={tiny_data_root}",
                             f"paths.runs={smoke_runs}", "bootstrap.replicates=10", override],
                    "was made with other settings", named)
    assert "finished run" in err      # the finished result is refused first; its training would be too


def test_changed_frames_do_not_reuse_a_training(capsys, tmp_path, tiny_data_root):
    """26.6: the frames hash was not in the identity: a dataset re-rendered under the same labels (here
    another field of view; labels are physics only) reused the old training."""
    runs = tmp_path / "runs"
    first = _smoke_run(capsys, tiny_data_root, runs)
    other = tmp_path / "other"
    main(["generate", "data=synth_tiny", "data.generator.fov_deg=80.0", f"paths.data={other}", "workers=1"])
    capsys.readouterr()
    shutil.rmtree(first)                   # only the training is left to reuse
    cli_fails(capsys, ["run", "model=copilot_3d_st", "model.views=root", "split=unseen_motions", "data=synth_tiny",
                       "protocol=smoke", f"paths.data={other}", f"paths.runs={runs}", "bootstrap.replicates=10",
                       "data.generator.fov_deg=80.0"],
              "training in", "was made with other settings", "frames_sha256")


@pytest.mark.parametrize("args, message", [
    (["score", "a.parquet", "predictions=b.parquet"],
     "score got predictions twice: a.parquet (the first argument) and predictions=b.parquet; give one"),
    (["run", "experiment=paper_table1", "model=time2col", "split=unseen_scenes"],
     "experiment=paper_table1 runs the models and splits it lists; drop model=time2col, split=unseen_scenes"),
    (["validate", "model=copilot_3d_st", "data=synth_small", "data=synth_tiny"],
     "validate: data given twice (data=synth_small and data=synth_tiny); give it once"),
    (["tables", "foo"], "tables: unexpected argument 'foo'; it takes settings as key=value"),
    (["score", "a.parquet", "b.parquet"],
     "score: unexpected argument 'b.parquet'; it takes one PREDICTIONS first, then settings as key=value"),
    (["validate", "~protocol.loss_weights.col"],
     "'~protocol.loss_weights.col': a setting cannot be deleted (the code's default would run under the same "
     "name); set it instead"),
])
def test_arguments_that_would_be_dropped_silently_are_refused(args, message, capsys, tmp_path):
    """26.9: ``score A predictions=B`` ignored A, ``experiment=`` dropped ``model=`` and ``split=``, and a deleted
    ``loss_weights.col`` trained with the code's default 1.0 under the standard run name."""
    cli_fails(capsys, [*args, f"paths.runs={tmp_path}"], message)


def test_export_refuses_a_folder_that_holds_files(capsys, tmp_path, tiny_data_root):
    """26.9: ``export-official`` wrote into a non-empty folder and mixed with what was there."""
    out = tmp_path / "release"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    cli_fails(capsys, ["export-official", "data=synth_tiny", f"paths.data={tiny_data_root}", f"out={out}"],
              f"export-official out={out} is not an empty folder")
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_a_full_disk_is_one_line_not_a_sigbus(capsys, tmp_path, tiny_data_root, monkeypatch):
    """26.8: memmap writes of maps (evaluation) and frames (dataset assembly) on a full disk died with SIGBUS,
    printing nothing and leaving ``.tmp`` files. The file is now allocated up front (here the allocation is
    told the disk is full, as posix_fallocate says it)."""
    import errno

    def full(fd, offset, length):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "posix_fallocate", full)
    def last_line_fails(args: list[str], fragment: str) -> None:
        with pytest.raises(SystemExit) as exc:
            main(args)
        assert exc.value.code == 2
        last = capsys.readouterr().err.strip().splitlines()[-1]     # after the progress bar
        assert last.startswith("copilot-bench: error: out of space in ") and fragment in last, last

    out = tmp_path / "eval"
    last_line_fails(["evaluate", str(SHIPPED), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                     f"out={out}"], f"{out}: .maps.npy.tmp needs ")
    assert not any(p.name.endswith(".tmp") for p in out.rglob("*"))
    last_line_fails(["generate", "data=synth_tiny", f"paths.data={tmp_path / 'data'}", "workers=1"],
                    f"{tmp_path / 'data' / 'synth_tiny'}: ")


@pytest.mark.parametrize("override, message", [
    ("avoid.threshold=1.5", "threshold"), ("avoid.max_sequences=0", "avoid.max_sequences must be >= 1 or null"),
    ("avoid.subset=tset", "unknown avoid.subset 'tset'"), ("shard=3/2", "shard='3/2': must be k/n with 0 <= k < n"),
])
def test_validate_refuses_what_the_commands_would(override, message, capsys, tmp_path):
    """26.9: ``validate`` accepted ``avoid.*`` and ``shard`` values the commands later refused."""
    cli_fails(capsys, ["validate", "model=time2col", override, f"paths.runs={tmp_path}"], message)


def test_a_quoted_group_value_is_read_as_its_name(capsys, tmp_path):
    """26.9: ``data='my data ü'`` was refused with "did you mean 'my data ü'"."""
    err = cli_fails(capsys, ["validate", "data='synth_tny'", f"paths.runs={tmp_path}"], "unknown dataset 'synth_tny'")
    assert "'synth_tiny'" in err
    main(["validate", "model=time2col", "data='synth_tiny'", f"paths.runs={tmp_path}"])
    assert "data synth_tiny" in capsys.readouterr().out


def test_compare_names_the_bad_file(capsys, tmp_path, tiny_data_root):
    """26.9: ``compare`` did not say which of its two files was bad."""
    out = tmp_path / "eval"
    main(["evaluate", str(SHIPPED), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}", f"out={out}",
          "bootstrap.replicates=10"])
    capsys.readouterr()
    bad = tmp_path / "bad.parquet"
    pd.read_parquet(out / "predictions.parquet").iloc[1:].to_parquet(bad)       # one window dropped
    cli_fails(capsys, ["compare", str(out), f"other={bad}", "data=synth_tiny", "subset=all",
                       f"paths.data={tiny_data_root}", "bootstrap.replicates=10"], f"{bad}: ")


def test_a_file_size_limit_is_one_line(tmp_path):
    """26.8: ``ulimit -f`` killed a command with SIGXFSZ or a traceback; now the write fails in one line."""
    import resource
    import subprocess
    import sys

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))

    done = subprocess.run([sys.executable, "-m", "benchmark.cli", "generate", "data=synth_tiny", "workers=1",
                           f"paths.data={tmp_path}"], preexec_fn=limit, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert done.returncode == 2, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    assert "copilot-bench: error: could not write " in done.stderr and "ulimit -f" in done.stderr
