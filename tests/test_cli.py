import pytest

from benchmark._cli import COMMANDS, command_module
from benchmark._cli.generate import _parse_shard
from benchmark.cli import main, usage
from benchmark.errors import BenchmarkError
from tests.cli_helpers import cli_fails as _fails


def test_help_lists_commands(capsys):
    main(["--help"])
    out = capsys.readouterr().out
    for command in ("run", "generate", "score", "tables", "profile", "avoid"):
        assert f"  {command}" in out


def test_unknown_command_suggests(capsys):
    _fails(capsys, ["rnu"], "unknown command 'rnu'", "Did you mean 'run'?", "Valid:", "tables")


def test_unknown_model_suggests_and_lists(capsys):
    _fails(capsys, ["run", "model=copilot_4d_stv_ful"], "unknown model 'copilot_4d_stv_ful'",
           "Did you mean 'copilot_4d_stv_full'?", "time2col", "prior")


def test_unknown_split_protocol_dataset(capsys):
    _fails(capsys, ["run", "split=unseen_scene"], "unknown split 'unseen_scene'", "unseen_scenes", "unseen_motions")
    _fails(capsys, ["run", "protocol=gpu"], "unknown protocol 'gpu'", "cpu", "paper", "smoke")
    _fails(capsys, ["run", "data=synth_medium"], "unknown dataset 'synth_medium'", "synth_small", "synth_tiny")
    _fails(capsys, ["run", "experiment=paper_table3"], "unknown experiment 'paper_table3'", "paper_table1")


def test_sweep_values_are_checked_each(capsys):
    _fails(capsys, ["run", "-m", "model=time2col,copilot_3d"], "unknown model 'copilot_3d'")


@pytest.mark.parametrize("text, expected", [(None, None), ("0/4", (0, 4)), ("3/4", (3, 4))])
def test_parse_shard(text, expected):
    assert _parse_shard(text) == expected


@pytest.mark.parametrize("text, fragment", [("4/4", "0 <= k < n"), ("a/b", "not of the form k/n"), ("2", "k/n")])
def test_parse_shard_errors(text, fragment):
    with pytest.raises(BenchmarkError, match=fragment):
        _parse_shard(text)


def test_ls_adapters_and_protocols(capsys):
    main(["ls", "adapters"])
    out = capsys.readouterr().out
    for name in ("copilot_4d_stv_full", "copilot_4d_stv_div", "copilot_3d_st", "time2col", "prior"):
        assert name in out
    main(["ls", "protocols"])
    lines = capsys.readouterr().out.splitlines()       # one line each, with what it is (issue 27.5)
    assert [line.split()[0] for line in lines] == ["cpu", "paper", "paper_scratch", "smoke"]
    assert lines[0].endswith("(the default)") and "Seconds on a laptop" in lines[3]


def test_ls_unknown_listing(capsys):
    _fails(capsys, ["ls", "adaptors"], "unknown listing 'adaptors'", "Did you mean 'adapters'?")


def test_validate_config_without_running(capsys, tmp_path):
    main(["validate", "model=time2col", "split=unseen_motions", f"paths.runs={tmp_path}"])
    out = capsys.readouterr().out
    assert out.startswith("ok: model time2col") and "data synth_scenes, split file synth_scenes.sim2.v2.json" in out
    assert not any(tmp_path.iterdir())  # validating runs nothing and writes nothing


def test_bad_shard_from_the_command_line(capsys, tmp_path):
    _fails(capsys, ["generate", "data=synth_tiny", "shard=5/2", f"paths.data={tmp_path}"], "shard='5/2'")


def test_profile_prints_a_row(capsys):
    main(["profile", "model=copilot_3d_st", "model.views=root", "size=tiny", "profile.steps=1",
          "profile.batch_size=2", "profile.device=cpu"])
    out = capsys.readouterr().out
    assert "| copilot_3d_st | tiny | 1 | 64 |" in out


def test_ls_experiments_and_datasets(capsys, tmp_path):
    main(["ls", "experiments"])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["paper_table1", "paper_table2"] and "Table 1" in lines[0]
    main(["ls", "datasets", f"paths.data={tmp_path}"])
    out = capsys.readouterr().out
    assert "synth_small" in out and "not generated" in out
    assert "160 scenes x 16 walks, seed 19, split v2; 5.1 GB, 4 min 24 s to 8 min 26 s" in out
    assert "(the default)" in out
    main(["ls", "splits"])
    out = capsys.readouterr().out
    assert "unknown split tier" not in out and "synth_probe    no split (corpus: true" in out


def test_experiment_entry_with_unknown_key_is_rejected():
    from benchmark.train.experiments import entry_overrides

    assert entry_overrides({"model": "copilot_3d_st", "views": "root", "map": False}) == [
        "model=copilot_3d_st", "model.views=root", "model.map=false"]
    with pytest.raises(BenchmarkError, match="unknown keys \\['view'\\].*valid keys: model, views, modality, map"):
        entry_overrides({"model": "copilot_3d_st", "view": "root"})



def test_multirun_sweep_with_the_joblib_launcher(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "benchmark.cli", "validate", "-m", "model=time2col,prior",
                           "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"paths.runs={tmp_path}"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    oks = [line for line in proc.stdout.splitlines() if line.startswith("ok: model ")]
    assert sorted(line.split()[2] for line in oks) == ["prior", "time2col"]


def test_registered_adapter_without_config_becomes_model_name(monkeypatch):
    from benchmark import registry
    from benchmark.cli import rewrite_overrides

    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    registry.register_adapter("plugin_net")(lambda **kwargs: None)
    assert rewrite_overrides(["model=plugin_net", "seed=1"]) == ["model.name=plugin_net", "seed=1"]
    with pytest.raises(BenchmarkError, match="model=plugin_net,time2col: a sweep must list models "
                                             "that all have configs"):
        rewrite_overrides(["model=plugin_net,time2col"])


def test_experiment_keeps_the_users_other_overrides():
    from benchmark.train.experiments import carried_overrides

    given = ["experiment=paper_table1", "model=time2col", "model.views=all", "model.options.dim=64",
             "split=unseen_scenes", "data=synth_tiny", "protocol.max_epochs=2"]
    assert carried_overrides(given) == ["model.options.dim=64", "data=synth_tiny", "protocol.max_epochs=2"]


def test_run_that_yields_no_folder_is_one_line_error(capsys, monkeypatch):
    import benchmark.train.experiments as experiments

    monkeypatch.setattr(experiments, "run_command", lambda cfg: iter(()))
    _fails(capsys, ["run", "experiment=paper_table1"], "experiment 'paper_table1' ran nothing: it lists",
           "splits ['unseen_motions', 'unseen_scenes']; it needs at least one of each")


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_has_its_own_help(command, capsys):
    """Issue 27.5: every ``<command> --help`` printed the same 145-line config dump."""
    main([command, "--help"])
    out = capsys.readouterr().out
    assert out.startswith(f"usage: copilot-bench {command} ") and "settings it reads" in out
    module = command_module(command)
    assert module.KEYS and all(f"  {k}\n" in out for k in module.KEYS)
    assert module.SUMMARY in out and f"  {command} " in usage()    # one module says it, help and usage read it
    assert len(out.splitlines()) < 20


def test_every_command_module_is_whole() -> None:
    """A command is one module under benchmark/_cli: its summary, keys and main, and nothing registered twice."""
    from pathlib import Path

    import benchmark._cli as package

    files = {p.stem for p in Path(package.__file__).parent.glob("*.py")} - {"__init__"}
    assert files == set(COMMANDS.values())
    for name in COMMANDS:
        module = command_module(name)
        assert callable(module.main) and isinstance(module.SUMMARY, str) and isinstance(module.EXAMPLE, str)


def test_a_reader_that_stops_early_ends_the_command_quietly():
    """``copilot-bench ls adapters | head -c 1``: no traceback, the SIGPIPE status Unix tools give."""
    import os
    import subprocess
    import sys

    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the first line is written
    try:
        proc = subprocess.run([sys.executable, "-m", "benchmark.cli", "ls", "adapters"], stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=300)
    finally:
        os.close(write_end)
    assert proc.returncode == 141, proc.stderr[-2000:]
    assert proc.stderr == ""
