"""Issue 27.2: a plug-in's distribution, version and source hash travel with every result and are part of
the reuse identity, so an edited plug-in is never reused silently."""
from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import pytest

from benchmark.cli import main
from tests.cli_helpers import cli_fails

PLUGIN = textwrap.dedent("""
    import torch
    from torch import nn
    from benchmark.contract import AdapterOutput


    class MeanColor(nn.Module):
        def __init__(self, *, views, modality, map, image_size, size, **options):
            super().__init__()
            self.views, self.modality, self.predicts_map = views, modality, map
            self.linear = nn.Linear(len(views) * (3 if modality == "rgb" else 1), 11)

        def forward(self, frames):
            b, v, t, _, h, w = frames.shape
            logits = self.linear(frames.mean(dim=(2, 4, 5)).flatten(1)){scale}
            maps = frames.new_zeros(b, v, t, h, w) if self.predicts_map else None
            return AdapterOutput(col_logit=logits[:, 10], joint_logits=logits[:, :10], map_logits=maps)
""")


@pytest.fixture()
def plugin(tmp_path, monkeypatch):
    """An installed-looking plug-in distribution ``cb-meancolor`` 1.2 with entry point ``meancolor``."""
    from benchmark import registry

    package = tmp_path / "site" / "cb_meancolor"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text(PLUGIN.format(scale=""))
    dist = tmp_path / "site" / "cb_meancolor-1.2.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: cb-meancolor\nVersion: 1.2\n")
    (dist / "top_level.txt").write_text("cb_meancolor\n")
    (dist / "RECORD").write_text("cb_meancolor/__init__.py,,\n")
    (dist / "entry_points.txt").write_text("[copilot_bench.adapters]\nmeancolor = cb_meancolor:MeanColor\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    registry._distributions.cache_clear()
    yield package / "__init__.py"
    registry._distributions.cache_clear()
    sys.modules.pop("cb_meancolor", None)


def _run(capsys, data: Path, runs: Path) -> Path:
    main(["run", "model=meancolor", "model.views=root", "split=unseen_motions", "data=synth_tiny", "protocol=smoke",
          f"paths.data={data}", f"paths.runs={runs}", "bootstrap.replicates=10"])
    return Path(capsys.readouterr().out.strip().splitlines()[-1])


def test_an_edited_plugin_is_not_reused(plugin, capsys, tmp_path, tiny_data_root):
    folder = _run(capsys, tiny_data_root, tmp_path / "runs")
    code = json.loads((folder / "result.json").read_text())["settings"]["adapter_code"]
    assert code["adapter"] == "meancolor" and code["module"] == "cb_meancolor"
    assert (code["distribution"], code["version"]) == ("cb-meancolor", "1.2") and len(code["source_sha256"]) == 64
    identity = json.loads((folder.parent / "train.json").read_text())["identity"]
    assert identity["adapter_code"] == code
    plugin.write_text(PLUGIN.format(scale=" * 2"))              # the user edits the plug-in
    sys.modules.pop("cb_meancolor", None)
    cli_fails(capsys, ["run", "model=meancolor", "model.views=root", "split=unseen_motions", "data=synth_tiny",
                       "protocol=smoke", f"paths.data={tiny_data_root}", f"paths.runs={tmp_path / 'runs'}",
                       "bootstrap.replicates=10"],
              "was made with other settings", "adapter_code.source_sha256")


def test_validate_runs_the_adapter_once(plugin, capsys, tmp_path):
    from benchmark import registry

    """Issue 27.4: ``validate`` never called the adapter, so a wrong ``joint_logits`` shape passed it."""
    main(["validate", "model=meancolor", "model.views=root", "data=synth_tiny", f"paths.runs={tmp_path}"])
    assert capsys.readouterr().out.startswith("ok: model meancolor")
    plugin.write_text(PLUGIN.format(scale="").replace("logits[:, :10]", "logits[:, :8]"))   # [B, 8], not [B, 10]
    sys.modules.pop("cb_meancolor", None)
    registry._REGISTRY.pop("meancolor", None)
    cli_fails(capsys, ["validate", "model=meancolor", "model.views=root", "data=synth_tiny", f"paths.runs={tmp_path}"],
              "joint_logits has shape [2, 8], expected [2, 10]")


def test_an_outside_config_folder_and_a_command_line_target_reach_the_cli(capsys, tmp_path, tiny_data_root):
    """Issue 27.4: the ``_target_`` route needed a YAML inside the project."""
    conf = tmp_path / "my_conf" / "model"
    conf.mkdir(parents=True)
    (conf / "my_prior.yaml").write_text("_target_: baselines.prior.Prior\nviews: root\nmodality: rgb\nmap: true\n"
                                        "size: null\noptions: {}\ninit: null\n")
    main(["run", f"hydra.searchpath=[file://{tmp_path / 'my_conf'}]", "model=my_prior", "data=synth_tiny",
          "protocol=smoke", f"paths.data={tiny_data_root}", f"paths.runs={tmp_path / 'runs'}",
          "bootstrap.replicates=10"])
    folder = Path(capsys.readouterr().out.strip().splitlines()[-1])
    assert json.loads((folder / "result.json").read_text())["model"]["name"] == "baselines.prior.Prior"
    main(["validate", "model.name=null", "model._target_=baselines.prior.Prior", "data=synth_tiny",
          f"paths.runs={tmp_path / 'runs'}"])
    assert capsys.readouterr().out.startswith("ok: model baselines.prior.Prior (0 parameters")


def test_an_evaluation_records_the_plugin_code_and_is_not_reused_after_an_edit(plugin, capsys, tmp_path,
                                                                                tiny_data_root):
    """``evaluate`` rebuilds the model from its checkpoint through the code installed now, so that code
    is part of what a finished evaluation is reused under."""
    folder = _run(capsys, tiny_data_root, tmp_path / "runs")
    code = json.loads((folder / "result.json").read_text())["settings"]["adapter_code"]
    evaluate = ["evaluate", str(folder.parent), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                f"paths.runs={tmp_path / 'runs'}", "bootstrap.replicates=10"]
    main(evaluate)
    out = Path(capsys.readouterr().out.strip().splitlines()[-1])
    assert json.loads((out / "evaluation.json").read_text())["adapter_code"] == code
    main(evaluate)
    assert "finished evaluation found, reusing it" in capsys.readouterr().out
    plugin.write_text(PLUGIN.format(scale=" * 2"))              # the user edits the plug-in
    sys.modules.pop("cb_meancolor", None)
    cli_fails(capsys, evaluate, "holds another evaluation (it differs in adapter_code)")
