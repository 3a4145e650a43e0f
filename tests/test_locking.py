"""One writer per run folder and per dataset folder (issue 11.4): the second process is refused in one line."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from benchmark.errors import BenchmarkError
from benchmark.locking import dataset_lock_file, folder_lock
from tests.cli_helpers import cli_fails as _fails

_HOLDER = """
import sys, time
from pathlib import Path
from benchmark.locking import folder_lock
folder, lock_file, shared = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3] == "shared"
with folder_lock(folder, what="folder", shared=shared, lock_file=lock_file):
    print("held", flush=True)
    time.sleep(120)
"""


@contextmanager
def held(folder: Path, lock_file: Path | None = None, *, shared: bool = False) -> Iterator[subprocess.Popen]:
    """Another process holding the lock until the block ends (then SIGKILLed, as a crash would end it)."""
    env = {k: v for k, v in os.environ.items() if k != "COPILOT_BENCH_COMMAND"}  # a plain script, not the CLI
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1])
    proc = subprocess.Popen([sys.executable, "-c", _HOLDER, str(folder), str(lock_file or folder / ".lock"),
                             "shared" if shared else "exclusive"], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout.readline().strip() == "held"
        yield proc
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)


def test_second_holder_is_refused_naming_the_first(tmp_path: Path) -> None:
    with held(tmp_path) as proc:
        with pytest.raises(BenchmarkError, match=rf"run folder {tmp_path} is in use by pid {proc.pid} on .*"
                                                 r"\(.*-c.*, since .*\); wait for it to finish"):
            with folder_lock(tmp_path, what="run folder"):
                pass


def test_a_killed_holder_leaves_no_stale_lock(tmp_path: Path) -> None:
    with held(tmp_path):
        pass  # SIGKILLed here
    with folder_lock(tmp_path, what="run folder"):
        assert (tmp_path / ".lock").exists()


def _other_process_can_lock(folder: Path) -> bool:
    code = ("import sys; from pathlib import Path; from benchmark.locking import folder_lock\n"
            "with folder_lock(Path(sys.argv[1]), what='folder'): pass")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    return subprocess.run([sys.executable, "-c", code, str(folder)], env=env, capture_output=True).returncode == 0


def test_locks_nest_within_one_process(tmp_path: Path) -> None:
    with folder_lock(tmp_path, what="dataset folder"):
        with folder_lock(tmp_path, what="dataset folder"):
            pass
        assert not _other_process_can_lock(tmp_path)  # the outer hold survives the inner one
    assert _other_process_can_lock(tmp_path)


def test_shared_holders_coexist_and_exclude_an_exclusive_one(tmp_path: Path) -> None:
    lock = dataset_lock_file(tmp_path / "ds")
    with held(tmp_path / "ds", lock, shared=True):
        with folder_lock(tmp_path / "ds", what="dataset folder", shared=True, lock_file=lock):
            pass
        with pytest.raises(BenchmarkError, match="dataset folder .*ds is in use by pid"):
            with folder_lock(tmp_path / "ds", what="dataset folder", lock_file=lock):
                pass
    assert not (tmp_path / "ds").exists()  # a dataset's lock lives beside it


def test_unwritable_lock_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    with pytest.raises(BenchmarkError, match="cannot lock run folder .*file/sub: Not a directory"):
        with folder_lock(tmp_path / "file" / "sub", what="run folder"):
            pass




def test_a_data_folder_linked_to_nothing_is_named(capsys, tmp_path: Path) -> None:
    """``data -> /missing`` made mkdir say "File exists: data"; the message names the link and its target."""
    (tmp_path / "data").symlink_to(tmp_path / "missing")
    _fails(capsys, ["generate", "data=synth_tiny", f"paths.data={tmp_path / 'data'}"],
           f"{tmp_path / 'data'} is a symbolic link to {tmp_path / 'missing'}, which does not exist")
    assert not (tmp_path / "missing").exists()


def test_second_run_of_one_training_is_refused(capsys, tmp_path: Path, tiny_data_root: Path) -> None:
    """Two identical `run`s: the second fails naming the first instead of training beside it."""
    train_dir = tmp_path / "synth_tiny" / "smoke" / "prior-all-rgb-map-tiny-seed0"
    with held(train_dir) as proc:
        _fails(capsys, ["run", "model=prior", "split=unseen_scenes", "data=synth_tiny", "protocol=smoke",
                        f"paths.data={tiny_data_root}", f"paths.runs={tmp_path}"],
               f"run folder {train_dir} is in use by pid {proc.pid}")
    assert sorted(p.name for p in train_dir.iterdir()) == [".lock"]


def test_second_generate_is_refused(capsys, tmp_path: Path) -> None:
    """Two concurrent `generate`s of one tier crashed with FileNotFoundError; the second is refused."""
    folder = tmp_path / "synth_tiny"
    with held(folder, dataset_lock_file(folder)) as proc:
        _fails(capsys, ["generate", "data=synth_tiny", f"paths.data={tmp_path}"],
               f"dataset folder {folder} is in use by pid {proc.pid}")
        _fails(capsys, ["generate", "data=synth_tiny", "shard=0/2", f"paths.data={tmp_path}"],
               f"dataset folder {folder} is in use by pid {proc.pid}")
    assert not folder.exists()


def test_one_process_per_shard(tmp_path: Path) -> None:
    from benchmark.data.generate import generate_dataset
    from tests.data.fake_sim import FakeConfig, fake_simulate

    folder = tmp_path / "fake"
    with held(folder, dataset_lock_file(folder), shared=True), \
            held(folder, dataset_lock_file(folder, ".shard-0-of-2")) as proc:
        with pytest.raises(BenchmarkError, match=rf"shard 0/2 of dataset folder .*fake is in use by pid {proc.pid}"):
            generate_dataset(FakeConfig(), folder, shard=(0, 2), progress=False, simulate=fake_simulate)
        generate_dataset(FakeConfig(), folder, shard=(1, 2), progress=False, simulate=fake_simulate)
        with pytest.raises(BenchmarkError, match="dataset folder .*fake is in use"):
            generate_dataset(FakeConfig(), folder, progress=False, simulate=fake_simulate)


def test_a_symlinked_lock_file_is_refused_and_its_target_untouched(tmp_path: Path) -> None:
    """Issue 26.5: a ``.lock`` planted as a symlink made the lock truncate and write the file it named."""
    victim = tmp_path / "precious.txt"
    victim.write_text("keep me")
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / ".lock").symlink_to(victim)
    with pytest.raises(BenchmarkError, match=rf"lock file {folder}/.lock is a symbolic link \(to {victim}\); "
                                             r"remove it"):
        with folder_lock(folder, what="run folder"):
            pass
    assert victim.read_text() == "keep me"
    dataset = tmp_path / "data" / "mine"
    dataset.parent.mkdir()
    (dataset.parent / ".mine.lock").symlink_to(victim)
    with pytest.raises(BenchmarkError, match="is a symbolic link"):
        with folder_lock(dataset, what="dataset folder", lock_file=dataset_lock_file(dataset)):
            pass
    assert victim.read_text() == "keep me"
