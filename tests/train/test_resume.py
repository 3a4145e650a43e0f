"""Resume (issue 11.6, 11.10): a set-up crash leaves nothing to resume; a killed training resumes exactly,
and says so."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from benchmark.cli import main
from tests.cli_helpers import cli_fails as _fails

COMMON = ["model=copilot_3d_st", "model.views=root", "split=unseen_motions", "data=synth_tiny", "protocol=smoke",
          "protocol.max_epochs=3", "bootstrap.replicates=20"]


class Killed(Exception):
    """Stands in for SIGKILL at the start of an epoch (after the previous epoch's checkpoint)."""


def _without_epochs(args: list[str]) -> list[str]:
    return [a for a in args if not a.startswith("protocol.max_epochs=")]


def _run(tiny_data_root: Path, runs: Path, *extra: str) -> Path:
    """``run`` with ``COMMON``, whose max_epochs ``extra`` may replace (a key is given once)."""
    common = _without_epochs(COMMON) if any(a.startswith("protocol.max_epochs=") for a in extra) else COMMON
    main(["run", *common, f"paths.data={tiny_data_root}", f"paths.runs={runs}", *extra])
    (result,) = runs.rglob("result.json")
    return result.parent




@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, tiny_data_root) -> Path:
    return _run(tiny_data_root, tmp_path_factory.mktemp("straight"))


def test_killed_training_resumes_exactly_and_records_it(uninterrupted, tmp_path, tiny_data_root, monkeypatch, capsys):
    from benchmark.train.resume import ResumeState

    def kill_at_epoch_2(self, trainer, pl_module):
        if trainer.current_epoch == 2:
            raise Killed()

    runs = tmp_path / "runs"
    with monkeypatch.context() as m:
        m.setattr(ResumeState, "on_train_epoch_start", kill_at_epoch_2, raising=False)
        with pytest.raises((Killed, SystemExit)):
            main(["run", *COMMON, f"paths.data={tiny_data_root}", f"paths.runs={runs}"])
    train_dir = uninterrupted.parent
    killed_dir = runs / train_dir.relative_to(train_dir.parents[2])
    assert (killed_dir / "checkpoints" / "last.ckpt").exists() and not (killed_dir / "train.json").exists()
    capsys.readouterr()
    _fails(capsys, ["run", *COMMON, f"paths.data={tiny_data_root}", f"paths.runs={runs}"],
           "holds an interrupted training (last checkpoint after epoch 1); pass resume=true")
    _fails(capsys, ["run", *COMMON, f"paths.data={tiny_data_root}", f"paths.runs={runs}", "resume=true",
                    "protocol.optimizer.lr=0.01"],
           "interrupted training in", "protocol.optimizer.lr (0.001 there, 0.01 now)")
    folder = _run(tiny_data_root, runs, "resume=true")
    resumed, straight = (json.loads((f.parent / "train.json").read_text()) for f in (folder, uninterrupted))
    assert resumed["resumed_at_epochs"] == [2] and straight["resumed_at_epochs"] == []
    assert resumed["best_val_loss"] == straight["best_val_loss"] and resumed["best_epoch"] == straight["best_epoch"]
    a, b = (torch.load(f.parent / "model.pt", weights_only=False)["state_dict"] for f in (folder, uninterrupted))
    assert all(torch.equal(a[k], b[k]) for k in a), "resumed weights differ from the uninterrupted training's"
    result, reference = (json.loads((f / "result.json").read_text()) for f in (folder, uninterrupted))
    assert result["metrics"] == reference["metrics"]
    assert result["training"]["resumed_at_epochs"] == [2]


def test_setup_crash_leaves_nothing_to_resume(tmp_path, tiny_data_root, monkeypatch, capsys):
    """A crash before the first checkpoint (here: in Trainer.fit's set-up) must not block the corrected rerun."""
    import lightning

    def broken_fit(self, *args, **kwargs):
        raise RuntimeError("set-up failed")

    runs = tmp_path / "runs"
    with monkeypatch.context() as m:
        m.setattr(lightning.Trainer, "fit", broken_fit)
        with pytest.raises((RuntimeError, SystemExit)):
            main(["run", *_without_epochs(COMMON), "protocol.max_epochs=1", f"paths.data={tiny_data_root}",
                  f"paths.runs={runs}"])
    (config,) = runs.rglob("config.yaml")
    (config.parent / "logs").mkdir(exist_ok=True)  # as a kill inside the first epoch leaves it
    capsys.readouterr()
    folder = _run(tiny_data_root, runs, "protocol.max_epochs=1")
    assert (folder / "result.json").exists()
    assert sorted(p.name for p in (folder.parent / "checkpoints").iterdir()) == ["best.ckpt", "last.ckpt"]
