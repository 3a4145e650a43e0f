"""`hydra/launcher=slurm` without a cluster: the config composes, and a multirun reaches `sbatch`
as one job array with the configured parameters (stand-in `sbatch`/`srun` on PATH record what
SLURM would get; the jobs themselves are not run)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from benchmark import cli
from benchmark.cli import main

pytest.importorskip("hydra_plugins.hydra_submitit_launcher", reason="the slurm extra: pip install -e '.[slurm]'")

from hydra import compose, initialize_config_module  # noqa: E402
from hydra.core.utils import JobReturn, JobStatus  # noqa: E402
from submitit.core.utils import DelayedSubmission  # noqa: E402

SBATCH = """#!/bin/sh
# Stand-in sbatch: keep the submission file, answer like SLURM.
n=$(ls "$SBATCH_RECORD" | wc -l)
cp "$1" "$SBATCH_RECORD/$n.sh"
echo "Submitted batch job 4242"
"""


def test_slurm_config_composes_with_the_job_parameters() -> None:
    with initialize_config_module("benchmark.conf", version_base="1.3"):
        cfg = compose("config", overrides=["hydra/launcher=slurm", "hydra.launcher.partition=gpu"],
                      return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_ == "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
    assert (launcher.name, launcher.timeout_min, launcher.nodes, launcher.tasks_per_node, launcher.gpus_per_node,
            launcher.cpus_per_task, launcher.mem_gb,
            launcher.array_parallelism) == ("copilot-bench", 240, 1, 1, 1, 8, 64, 16)
    assert launcher.partition == "gpu" and launcher.account is None
    assert launcher.submitit_folder == "runs/multirun/.submitit/%j"  # inside the sweep folder


@pytest.fixture
def fake_slurm(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """sbatch/srun stand-ins on PATH; every submitted job reports success without running."""
    bin_dir, record = tmp_path / "bin", tmp_path / "submitted"
    bin_dir.mkdir()
    record.mkdir()
    (bin_dir / "sbatch").write_text(SBATCH)
    (bin_dir / "srun").write_text("#!/bin/sh\nexit 0\n")  # submitit only checks that srun exists
    for tool in bin_dir.iterdir():
        tool.chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("SBATCH_RECORD", str(record))
    monkeypatch.setenv("COPILOT_BENCH_COMMAND", "")  # restored after main() sets it
    monkeypatch.setattr("submitit.slurm.slurm.SlurmJob.results",
                        lambda self: [JobReturn(status=JobStatus.COMPLETED, _return_value=None)])
    return record


def _sbatch_lines(record: Path) -> dict[str, str]:
    (script,) = sorted(record.iterdir())  # one sbatch call: the whole sweep is one array
    flags = [line.removeprefix("#SBATCH --") for line in script.read_text().splitlines() if line.startswith("#SBATCH")]
    return dict(flag.split("=", 1) for flag in flags)


def _job_overrides(runs: Path) -> list[list[str]]:
    """The overrides each array task will run with, from the pickles submitit left for the jobs."""
    pickles = sorted((runs / "multirun" / ".submitit").glob("4242_*/4242_*_submitted.pkl"))
    return [DelayedSubmission.load(p).args[0] for p in pickles]


def test_generate_shards_become_one_array_job(tmp_path: Path, fake_slurm: Path) -> None:
    runs = tmp_path / "runs"
    main(["generate", "-m", "data=synth_full", "shard=0/4,1/4,2/4,3/4", "workers=4", f"paths.runs={runs}",
          "hydra/launcher=slurm", "hydra.launcher.gpus_per_node=null", "hydra.launcher.cpus_per_task=4",
          "hydra.launcher.timeout_min=120"])
    sbatch = _sbatch_lines(fake_slurm)
    assert sbatch["array"] == "0-3%4" and sbatch["cpus-per-task"] == "4" and sbatch["time"] == "120"
    assert sbatch["job-name"] == "copilot-bench" and "gpus-per-node" not in sbatch
    assert sbatch["output"].startswith(f"{runs}/multirun/.submitit/%A_%a/")
    shards = sorted(o for job in _job_overrides(runs) for o in job if o.startswith("shard="))
    assert shards == ["shard=0/4", "shard=1/4", "shard=2/4", "shard=3/4"]


def test_training_sweep_is_one_job_per_training(tmp_path: Path, fake_slurm: Path) -> None:
    runs = tmp_path / "runs"
    main(["run", "-m", "model=time2col,copilot_3d_st", "split=unseen_scenes", "trainer.accelerator=gpu",
          f"paths.runs={runs}", "hydra/launcher=slurm", "hydra.launcher.partition=gpu", "hydra.launcher.account=lab"])
    sbatch = _sbatch_lines(fake_slurm)
    assert sbatch["array"] == "0-1%2" and sbatch["gpus-per-node"] == "1" and sbatch["partition"] == "gpu"
    assert sbatch["account"] == "lab" and sbatch["mem"] == "64GB" and sbatch["ntasks-per-node"] == "1"
    models = sorted(o for job in _job_overrides(runs) for o in job if o.startswith("model="))
    assert models == ["model=copilot_3d_st", "model=time2col"]


def test_a_missing_launcher_plugin_names_the_extra(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    monkeypatch.setitem(cli.OPTIONAL_LAUNCHERS, "slurm", ("hydra_plugins.not_installed_here", "slurm"))
    with pytest.raises(SystemExit) as exc:
        main(["run", "-m", "model=time2col", "hydra/launcher=slurm"])
    assert exc.value.code == 2
    assert capsys.readouterr().err == (
        "copilot-bench: error: hydra/launcher=slurm needs the 'slurm' extra: pip install -e '.[slurm]'\n")
