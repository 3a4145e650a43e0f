"""Every error path of the runner, module, checkpoint and command glue names the bad value."""
from __future__ import annotations

import pytest
import torch

from benchmark.cli import main
from benchmark.contract import AdapterOutput
from benchmark.errors import BenchmarkError
from benchmark.eval.checkpoint import load_model, save_model
from benchmark.registry import build_adapter
from benchmark.train.module import CollisionModule, check_optim_names
from tests.cli_helpers import cli_fails as _fails


def test_unknown_optimizer_and_scheduler():
    with pytest.raises(BenchmarkError, match="unknown optimizer 'adam'.*Did you mean 'adamw'.*sgd"):
        check_optim_names({"name": "adam"}, {"name": "constant"})
    with pytest.raises(BenchmarkError, match="unknown scheduler 'cosin'.*Did you mean 'cosine'"):
        check_optim_names({"name": "sgd"}, {"name": "cosin"})


class _Flaky(torch.nn.Module):
    """Valid on the first batch, then broken in the way ``breaks`` names."""

    views, modality, predicts_map = ("pelvis",), "rgb", False

    def __init__(self, breaks: str) -> None:
        super().__init__()
        self.bias = torch.nn.Parameter(torch.zeros(11))
        self.breaks = breaks
        self.calls = 0

    def forward(self, frames: torch.Tensor) -> AdapterOutput:
        self.calls += 1
        logits = self.bias.expand(frames.shape[0], 11)
        if self.calls > 1 and self.breaks == "nan":
            logits = logits * float("nan")
        if self.calls > 1 and self.breaks == "huge":  # finite logits, a loss that overflows float32
            logits = logits + torch.tensor([0.0] * 10 + [3e38])
        col = logits[:, 10:] if self.calls > 1 and self.breaks == "shape" else logits[:, 10]
        return AdapterOutput(col_logit=col, joint_logits=logits[:, :10])


@pytest.mark.parametrize(("breaks", "message"), [
    ("nan", "adapter 'flaky': col_logit contains non-finite values"),
    ("shape", r"adapter 'flaky': col_logit has shape \[2, 1\], expected \[2\]"),
    ("huge", "adapter 'flaky': train loss became inf"),
])
def test_every_training_batch_is_checked(breaks, message):
    module = CollisionModule(adapter=_Flaky(breaks), adapter_name="flaky", optimizer={"name": "adamw", "lr": 1e-3},
                             scheduler={"name": "constant"}, image_size=8, loss_weights={"col": 5.0})
    batch = {"frames": torch.rand(2, 1, 5, 3, 8, 8), "col": torch.tensor([1.0, 0.0]), "joint": torch.zeros(2, 10)}
    module._step(batch, "train")
    with pytest.raises(BenchmarkError, match=message):
        module._step(batch, "train")


def test_an_untrained_adapter_is_checked_in_evaluation(tmp_path, capsys, tiny_data_root, monkeypatch):
    """The prior never trains, so evaluation is the first call of its forward: a NaN there is one line."""
    from baselines.prior import Prior

    forward = Prior.forward

    def nan_forward(self: Prior, frames: torch.Tensor) -> AdapterOutput:
        out = forward(self, frames)
        return AdapterOutput(col_logit=out.col_logit * float("nan"), joint_logits=out.joint_logits,
                             map_logits=out.map_logits)

    monkeypatch.setattr(Prior, "forward", nan_forward)
    monkeypatch.setattr("benchmark.eval.evaluate.tqdm", lambda batches, **_: batches)  # stderr: the error line only
    _fails(capsys, ["run", "model=prior", "data=synth_tiny", "protocol=smoke", f"paths.data={tiny_data_root}",
                    f"paths.runs={tmp_path}", "bootstrap.replicates=20"],
           "adapter 'prior': col_logit contains non-finite values (NaN or inf)")


def test_checkpoint_missing_and_corrupt(tmp_path):
    with pytest.raises(BenchmarkError, match="no checkpoint at .*nowhere.*model.pt"):
        load_model(tmp_path / "nowhere")
    adapter = build_adapter("copilot_3d_st", views="root", size="tiny", image_size=32)
    save_model(tmp_path / "model.pt", adapter=adapter, image_size=32, meta={},
               model_cfg={"name": "copilot_3d_st", "views": "root", "modality": "rgb", "map": True, "size": "tiny"})
    loaded, ckpt = load_model(tmp_path)
    assert ckpt["image_size"] == 32 and not loaded.training
    good = (tmp_path / "model.pt").read_bytes()
    for damaged in (good[:100], b"", b"just some text\n"):
        (tmp_path / "model.pt").write_bytes(damaged)
        with pytest.raises(BenchmarkError, match=r"cannot load checkpoint .*model.pt: it is truncated or not a torch "
                                                 r"checkpoint \(\w+: .+\)$"):
            load_model(tmp_path / "model.pt")
    other = build_adapter("copilot_3d_st", views="root", size="tiny", image_size=32, depth=2)
    save_model(tmp_path / "model.pt", adapter=other, image_size=32, meta={},
               model_cfg={"name": "copilot_3d_st", "views": "root", "modality": "rgb", "map": True, "size": "tiny"})
    with pytest.raises(BenchmarkError, match=r"cannot load checkpoint .*model.pt: RuntimeError: Error\(s\) in loading "
                                             r"state_dict for Copilot3DSpaceTime: Unexpected key\(s\) in state_dict: "
                                             r"\"blocks.1"):
        load_model(tmp_path / "model.pt")


def test_commands_name_their_missing_arguments(capsys, tmp_path):
    _fails(capsys, ["show", "data=synth_tiny"], "show needs sample=<sample_id>")
    _fails(capsys, ["export-official", "data=synth_tiny"], "export-official needs out=DIR")
    _fails(capsys, ["import-official", f"{tmp_path}"], "import-official needs a source folder and name=NAME")
    _fails(capsys, ["score", "split=unseen_scenes"], "score needs a predictions file")
    _fails(capsys, ["compare", f"{tmp_path}/a.parquet"], "compare needs two prediction files")


def test_training_made_under_another_protocol_is_not_reused(tmp_path, capsys, tiny_data_root):
    common = ["run", "model=copilot_3d_st", "model.views=root", "data=synth_tiny", "protocol=smoke",
              f"paths.data={tiny_data_root}", f"paths.runs={tmp_path}", "bootstrap.replicates=20"]
    main([*common, "split=unseen_motions"])
    capsys.readouterr()
    _fails(capsys, [*common, "split=unseen_scenes", "protocol.optimizer.lr=0.002"],
           "was made with other settings: protocol.optimizer.lr (0.001 there, 0.002 now)")


def test_dataset_image_size_must_match_the_protocol(tmp_path, capsys, tiny_data_root):
    """Refused before training (and before generating): the adapters are built at protocol.image_size."""
    common = ["run", "model=copilot_3d_st", "model.views=root", "data=synth_tiny", "protocol=smoke",
              f"paths.data={tiny_data_root}", f"paths.runs={tmp_path}", "split=unseen_motions"]
    _fails(capsys, [*common, "protocol.image_size=32"],
           "protocol 'smoke' trains at 32x32 px, but dataset 'synth_tiny' generates 64x64 px images; "
           "protocols at that size: cpu, smoke (or use a dataset made at 32 px)")
    _fails(capsys, [*common, "data.generator.image_size=48"],
           "dataset 'synth_tiny' generates 48x48 px images; protocols at that size: none")
    assert not list(tmp_path.rglob("model.pt")) and not list(tmp_path.rglob("*.ckpt"))


def test_a_numeric_sample_id_is_looked_up_not_taken_for_missing(capsys, tiny_data_root):
    """``sample=0`` reached show as the integer 0 and read as no sample at all."""
    _fails(capsys, ["show", "data=synth_tiny", "sample=0", f"paths.data={tiny_data_root}"],
           "unknown synth_tiny sample '0'")
