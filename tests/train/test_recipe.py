"""The training-recipe levers: input standardisation, initialisation, decay groups, loss weights,
per-epoch val metrics, curves, convergence summary, loggers and the `curves` command."""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pandas as pd
import pytest
import torch
import torch.nn.functional as F

from baselines.common import INPUT_STATS, standardize
from benchmark.cli import main
from benchmark.contract import AdapterOutput
from benchmark.errors import BenchmarkError
from benchmark.registry import build_adapter
from benchmark.train.curves import convergence, draw_curves, make_logger, read_epochs
from benchmark.train.losses import LossWeights, collision_loss
from benchmark.train.module import parameter_groups
from tests.cli_helpers import cli_fails


def test_standardize_uses_the_modality_statistics():
    x = torch.full((1, 1, 1, 3, 2, 2), INPUT_STATS["rgb"][0] + INPUT_STATS["rgb"][1])
    assert torch.allclose(standardize(x, "rgb"), torch.ones_like(x))
    d = torch.full((1, 1, 1, 1, 2, 2), INPUT_STATS["depth"][0])
    assert torch.allclose(standardize(d, "depth"), torch.zeros_like(d))


@pytest.mark.parametrize("name", ["copilot_3d_st", "time2col"])
def test_input_norm_changes_the_output_and_can_be_switched_off(name):
    torch.manual_seed(0)
    on = build_adapter(name, views="root", map=False, image_size=16, size="tiny")
    off = build_adapter(name, views="root", map=False, image_size=16, size="tiny", input_norm=False)
    off.load_state_dict(on.state_dict())
    on.eval(), off.eval()
    x = torch.rand(2, 1, 5, 3, 16, 16)
    with torch.no_grad():
        assert not torch.allclose(on(x).col_logit, off(x).col_logit)
        # The same weights on pre-standardised input reproduce the normalising adapter exactly.
        assert torch.allclose(on(x).col_logit, off(standardize(x, "rgb")).col_logit, atol=1e-6)


def test_transformer_init_is_truncated_normal_with_zero_biases():
    torch.manual_seed(0)
    model = build_adapter("copilot_3d_st", views="root", map=False, image_size=64, size="cpu", init_std=0.02)
    weight = model.blocks[0].mlp[0].weight
    assert weight.abs().max() <= 0.04 + 1e-6 and abs(weight.std().item() - 0.0176) < 0.003
    assert torch.all(model.blocks[0].mlp[0].bias == 0)
    default = build_adapter("copilot_3d_st", views="root", map=False, image_size=64, size="cpu")
    assert default.blocks[0].mlp[0].weight.abs().max() > 0.04  # PyTorch's kaiming-uniform range is wider


def test_no_decay_on_biases_norms_and_embeddings():
    model = build_adapter("copilot_3d_st", views="root", map=False, image_size=16, size="tiny")
    decayed, plain = parameter_groups(model, weight_decay=0.05)
    names = {id(p): n for n, p in model.named_parameters()}
    plain_names = {names[id(p)] for p in plain["params"]}
    assert {"pos_space", "pos_time", "pos_view", "norm.weight", "norm.bias"} <= plain_names
    assert (all(p.dim() > 1 for p in decayed["params"]) and decayed["weight_decay"] == 0.05
            and plain["weight_decay"] == 0)
    assert len(decayed["params"]) + len(plain["params"]) == len(list(model.parameters()))
    (everything,) = parameter_groups(model, weight_decay=0.05, decay_all=True)
    assert len(everything["params"]) == len(list(model.parameters()))


def test_init_lr_scale_slows_only_the_tensors_the_init_file_gave():
    from benchmark.train.module import CollisionModule

    model = build_adapter("copilot_3d_st", views="root", map=True, image_size=16, size="tiny")
    names = [n for n, _ in model.named_parameters()]
    loaded = {n for n in names if not n.startswith(("head.", "map_head."))}
    assert loaded and len(loaded) < len(names)

    def groups(scale: float, given: set[str]) -> list[dict]:
        module = CollisionModule(adapter=model, adapter_name="copilot_3d_st", image_size=16, loaded=given,
                                 optimizer={"name": "adamw", "lr": 1e-3, "weight_decay": 0.05, "init_lr_scale": scale},
                                 scheduler={"name": "constant"})
        return module.configure_optimizers().param_groups

    by_name = {id(p): n for n, p in model.named_parameters()}
    scaled = groups(0.3, loaded)
    lrs = {by_name[id(p)]: g["lr"] for g in scaled for p in g["params"]}
    assert sorted(lrs) == sorted(names)                           # every parameter once
    assert all(lrs[n] == pytest.approx(3e-4) for n in loaded) and all(lrs[n] == 1e-3 for n in set(names) - loaded)
    assert all(g["weight_decay"] == 0.05 for g in scaled)
    assert [g["lr"] for g in groups(1.0, loaded)] == [1e-3]       # the default: one group, one lr
    assert [g["lr"] for g in groups(0.3, set())] == [1e-3]        # random start: nothing to scale


def test_a_bad_pretrained_value_is_refused_before_running():
    from omegaconf import OmegaConf

    from benchmark.validation import check_settings

    message = "protocol.pretrained='kinetics': must be one of False, True, shipped"
    with pytest.raises(BenchmarkError, match=re.escape(message)):
        check_settings(OmegaConf.create({"protocol": {"pretrained": "kinetics"}}), "run")
    for ok in (False, True, "shipped"):
        check_settings(OmegaConf.create({"protocol": {"pretrained": ok}}), "run")


def test_collision_loss_matches_hand_computed_terms_and_weights():
    out = AdapterOutput(col_logit=torch.tensor([0.0, 2.0]), joint_logits=torch.zeros(2, 10),
                        map_logits=torch.zeros(2, 1, 1, 2, 2))
    target = torch.zeros(2, 1, 1, 2, 2)
    target[1, 0, 0, 0, 0] = 1.0
    batch = {"col": torch.tensor([0.0, 1.0]), "joint": torch.zeros(2, 10), "map": target,
             "map_valid": torch.tensor([[[False]], [[True]]])}
    batch["joint"][1, 3] = 1.0
    terms = collision_loss(out, batch)
    col = (math.log(2.0) + math.log(1 + math.exp(-2.0))) / 2      # BCE of logit 0 on 0 and logit 2 on 1
    assert terms.col.item() == pytest.approx(col)
    assert terms.joint.item() == pytest.approx(10 * math.log(2.0))  # 10 BCEs of logit 0, positive window only
    assert terms.map.item() == pytest.approx(math.log(4.0))         # KL(one-hot || uniform over 4 pixels)
    assert terms.total.item() == pytest.approx(col + 10 * math.log(2.0) + math.log(4.0))
    weighted = collision_loss(out, batch, LossWeights(col=2.0, joint=0.1, map=0.5))
    assert weighted.total.item() == pytest.approx(2 * col + math.log(2.0) + 0.5 * math.log(4.0))
    assert F.binary_cross_entropy_with_logits(torch.tensor(0.0), torch.tensor(1.0)).item() == pytest.approx(math.log(2))
    # joint_pos weighs the one colliding joint's BCE: 9 free joints + 3 x the colliding one.
    pos = collision_loss(out, batch, LossWeights(joint_pos=3.0))
    assert pos.joint.item() == pytest.approx(12 * math.log(2.0))
    assert pos.col.item() == pytest.approx(col) and pos.map.item() == pytest.approx(math.log(4.0))


def _log(tmp_path, rows, version=0):
    folder = tmp_path / "logs" / f"version_{version}"
    folder.mkdir(parents=True)
    pd.DataFrame(rows).to_csv(folder / "metrics.csv", index=False)


def test_read_epochs_merges_step_and_epoch_rows_and_later_versions(tmp_path):
    _log(tmp_path, [{"epoch": 0, "step": 9, "train/loss_step": 3.0},
                    {"epoch": 0, "step": 9, "val/loss": 2.0, "val/col_auroc": 0.6},
                    {"epoch": 0, "step": 9, "train/loss_epoch": 2.5},
                    {"epoch": 1, "step": 19, "val/loss": 1.5, "val/col_auroc": 0.7}])
    _log(tmp_path, [{"epoch": 1, "step": 19, "val/loss": 1.4, "val/col_auroc": 0.75}], version=1)
    epochs = read_epochs(tmp_path / "logs")
    assert list(epochs.index) == [0, 1]
    assert epochs.at[0, "train/loss_epoch"] == 2.5 and epochs.at[0, "val/col_auroc"] == 0.6
    assert epochs.at[1, "val/col_auroc"] == 0.75  # the resumed run's row wins
    assert read_epochs(tmp_path / "missing").empty


@pytest.mark.parametrize(("text", "reason"), [
    ("", r"EmptyDataError: No columns to parse from file"),
    ("epoch,step,val/loss\n0,9,nan621861338615417x\n", r"column 'val/loss' holds 'nan621861338615417x', not a number"),
    ("garbage\n", r"no epoch column; columns: garbage"),
])
def test_a_damaged_log_is_named(tmp_path, text, reason):
    folder = tmp_path / "logs" / "version_0"
    folder.mkdir(parents=True)
    (folder / "metrics.csv").write_text(text)
    with pytest.raises(BenchmarkError, match=rf"metrics.csv is not a training log the CSV logger wrote \({reason}\)"):
        read_epochs(tmp_path / "logs")


def test_convergence_says_whether_the_monitor_still_improved():
    epochs = pd.DataFrame({"val/col": [0.6, 0.5, 0.45, 0.44], "val/col_auroc": [0.6, 0.7, 0.8, 0.82]})
    summary = convergence(epochs, monitor="val/col", mode="min")
    assert summary["best_epoch"] == 3 and summary["still_improving"] is True and summary["best_col_auroc"] == 0.82
    plateau = pd.DataFrame({"val/col_auroc": [0.6, 0.9, 0.8, 0.7, 0.7, 0.7, 0.7, 0.7]})
    summary = convergence(plateau, monitor="val/col_auroc", mode="max")
    assert summary["best_epoch"] == 1 and summary["still_improving"] is False and summary["epochs_run"] == 8
    assert convergence(pd.DataFrame(), monitor="val/col", mode="min")["best_epoch"] is None


def test_draw_curves_writes_a_png_and_nothing_for_an_empty_log(tmp_path):
    epochs = pd.DataFrame({"train/loss_epoch": [2.0, 1.0], "val/loss": [2.1, 1.2], "val/col_auroc": [0.6, 0.7]})
    path = draw_curves(epochs, tmp_path / "c.png", title="run", others={"other": epochs * 0.9})
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (draw_curves(pd.DataFrame(), tmp_path / "none.png", title="x") is None
            and not (tmp_path / "none.png").exists())


def test_logger_choices(tmp_path):
    assert make_logger("none", tmp_path) is False
    assert type(make_logger("csv", tmp_path)).__name__ == "CSVLogger"
    with pytest.raises(BenchmarkError, match="trainer.logger.*'jsonl'.*csv, none, tensorboard"):
        make_logger("jsonl", tmp_path)
    pytest.importorskip("tensorboard")
    assert [type(x).__name__ for x in make_logger("tensorboard", tmp_path)] == ["CSVLogger", "TensorBoardLogger"]


def test_run_refuses_an_unknown_logger_before_it_generates_anything(tmp_path, capsys):
    data = tmp_path / "data"
    cli_fails(capsys, ["run", "model=copilot_3d_st", "model.views=root", "data=synth_tiny", "protocol=smoke",
                       f"paths.data={data}", f"paths.runs={tmp_path / 'runs'}", "trainer.logger=jsonl"],
              "unknown trainer.logger 'jsonl'", "csv, none, tensorboard")
    assert not data.exists() and not (tmp_path / "runs").exists()


def test_training_records_val_metrics_curves_and_convergence(tmp_path, tiny_data_root, capsys):
    runs = tmp_path / "runs"
    main(["run", "model=copilot_3d_st", "model.views=root", "data=synth_tiny", "protocol=smoke",
          "protocol.max_epochs=2", f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=20",
          "protocol.monitor.metric=val/col_acc", "protocol.monitor.mode=max"])
    folder = capsys.readouterr().out.strip().splitlines()[-1]
    (train_json,) = runs.rglob("train.json")
    record = json.loads(train_json.read_text())
    conv = record["convergence"]
    assert conv["monitor"] == "val/col_acc" and conv["epochs_run"] == 2 and conv["best_epoch"] in (0, 1)
    epochs = read_epochs(train_json.parent / "logs")
    assert {"val/col_auroc", "val/col_acc", "val/f1@4", "train/loss_epoch"} <= set(epochs.columns)
    assert (train_json.parent / "curves.png").exists()
    result = json.loads((Path(folder) / "result.json").read_text())
    assert result["training"]["convergence"] == conv
    out = tmp_path / "both.png"
    main(["curves", str(train_json.parent), f"other={folder}", f"out={out}"])
    assert capsys.readouterr().out.strip() == str(out) and out.exists()


def test_curves_command_errors(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["curves"])
    assert "curves needs a training folder" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["curves", str(tmp_path)])
    assert f"{tmp_path} is not a training folder" in capsys.readouterr().err
    (tmp_path / "train.json").write_text("{}")
    with pytest.raises(SystemExit):
        main(["curves", str(tmp_path)])
    err = capsys.readouterr().err
    assert "no per-epoch log" in err and "trainer.logger=none" in err


def test_run_honours_a_generator_override(tmp_path, tiny_data_root, capsys):
    """`run data.generator.seed=5` reaches the dataset check instead of being replaced by the YAML."""
    with pytest.raises(SystemExit):
        main(["run", "model=prior", "data=synth_tiny", "protocol=smoke", f"paths.data={tiny_data_root}",
              f"paths.runs={tmp_path}", "data.generator.seed=5"])
    assert "differs in seed" in capsys.readouterr().err


def test_tensorboard_logger_without_the_package_names_the_extra(tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_tensorboard(name, *args, **kwargs):
        if name == "tensorboard":
            raise ImportError("no tensorboard")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_tensorboard)
    with pytest.raises(BenchmarkError, match=r"trainer.logger=tensorboard needs the tensorboard package: "
                                             r".*\[tensorboard\]"):
        make_logger("tensorboard", tmp_path)
