"""More devices are a trainer setting: two CPU processes (gloo) train the same model."""
from __future__ import annotations

import json
from pathlib import Path

from benchmark.cli import main


def test_two_process_ddp_training_on_cpu(tmp_path, capsys, tiny_data_root):
    main(["run", "model=copilot_3d_st", "model.views=root", "split=unseen_motions", "data=synth_tiny",
          "protocol=smoke", f"paths.data={tiny_data_root}", f"paths.runs={tmp_path}", "bootstrap.replicates=20",
          "trainer.devices=2", "trainer.strategy=ddp_spawn"])
    folder = capsys.readouterr().out.strip().splitlines()[-1]
    result = json.loads((Path(folder) / "result.json").read_text())
    assert result["status"] == "complete"
    config = (Path(folder) / "config.yaml").read_text()
    assert "devices: 2" in config and "strategy: ddp_spawn" in config
