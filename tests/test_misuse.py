"""Issue 11 from the command line: each misuse gives a one-line error or a correct result, never a silent wrong one."""
from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

from benchmark.cli import main
from tests.cli_helpers import cli_fails as _fails


@pytest.fixture()
def data_copy(tmp_path: Path, tiny_data_root: Path) -> Path:
    """A data root with a private copy of synth_tiny, free to damage."""
    shutil.copytree(tiny_data_root / "synth_tiny", tmp_path / "data" / "synth_tiny")
    return tmp_path / "data"


def test_run_refuses_an_edited_label(capsys, tmp_path, data_copy):
    """11.1: one flipped `col` in windows.parquet; `run` used to train on it and record the old labels hash."""
    path = data_copy / "synth_tiny" / "windows.parquet"
    windows = pd.read_parquet(path)
    windows.loc[0, "col"] = 1 - windows.loc[0, "col"]
    windows.to_parquet(path, index=False)
    _fails(capsys, ["run", "model=copilot_3d_st", "model.views=root", "split=unseen_scenes", "data=synth_tiny",
                    "protocol=smoke", f"paths.data={data_copy}", f"paths.runs={tmp_path / 'runs'}"],
           "hash mismatch in", "windows.parquet: labels sha256")
    assert [p.name for p in (tmp_path / "runs").rglob("*") if p.is_file()] == [".lock"]  # nothing trained


def test_verify_command(capsys, data_copy):
    """`verify data=<tier>` re-hashes every byte, also where the stamps look unchanged."""
    import json

    import numpy as np

    main(["verify", "data=synth_tiny", f"paths.data={data_copy}"])
    assert capsys.readouterr().out.startswith(f"ok: {data_copy / 'synth_tiny'}: every file matches")
    folder = data_copy / "synth_tiny"
    rgb = np.load(folder / "rgb.npy", mmap_mode="r+")
    rgb[0, 0, 0, 0, 0, 0] ^= 1
    rgb.flush()
    del rgb
    record = json.loads((folder / "verified.json").read_text())
    st = (folder / "rgb.npy").stat()
    record["files"]["rgb"]["stamp"] = [st.st_size, st.st_mtime_ns, st.st_ctime_ns]  # as if the edit left no trace
    (folder / "verified.json").write_text(json.dumps(record))
    _fails(capsys, ["verify", "data=synth_tiny", f"paths.data={data_copy}"], "hash mismatch in", "rgb.npy")


def test_unwritable_folders_are_one_line(capsys, tmp_path, tiny_data_root):
    """11.11: a read-only folder gave a traceback. /sys refuses new folders even to root."""
    _fails(capsys, ["run", "model=prior", "data=synth_tiny", "protocol=smoke", f"paths.data={tiny_data_root}",
                    "paths.runs=/sys/copilot11"],
           "cannot lock run folder /sys/copilot11/synth_tiny/smoke/", "Operation not permitted: /sys/copilot11")
    _fails(capsys, ["generate", "data=synth_tiny", "paths.data=/sys/copilot11"],
           "cannot lock dataset folder /sys/copilot11/synth_tiny: Operation not permitted")
    _fails(capsys, ["export-official", "data=synth_tiny", f"paths.data={tiny_data_root}", "out=/sys/copilot11/x"],
           "Operation not permitted: /sys/copilot11")


def test_imported_datasets_are_listed_and_suggested(capsys, tmp_path):
    """11.11: `ls datasets` and the unknown-dataset error left imported datasets out."""
    (tmp_path / "copilot_real").mkdir()
    (tmp_path / "copilot_real" / "dataset.json").write_text("{}")
    main(["ls", "datasets", f"paths.data={tmp_path}"])
    assert "  copilot_real   imported" in capsys.readouterr().out.splitlines()
    _fails(capsys, ["run", "data=copilot_rael", f"paths.data={tmp_path}"],
           "unknown dataset 'copilot_rael'. Did you mean 'copilot_real'?", "synth_tiny")
