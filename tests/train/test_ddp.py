"""More devices are a trainer setting: two CPU processes (gloo) train the same model."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path


def test_two_process_ddp_training_on_cpu(tmp_path, tiny_data_root):
    # A real CLI process, as a user runs it: Lightning re-launches it once per extra rank.
    proc = subprocess.run(
        [sys.executable, "-m", "benchmark.cli", "run", "model=copilot_3d_st", "model.views=root",
         "split=unseen_motions", "data=synth_tiny", "protocol=smoke", f"paths.data={tiny_data_root}",
         f"paths.runs={tmp_path}", "bootstrap.replicates=20", "trainer.devices=2", "trainer.strategy=ddp"],
        capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    folder = Path(proc.stdout.strip().splitlines()[-1])
    result = json.loads((folder / "result.json").read_text())
    assert result["status"] == "complete"
    config = (folder / "config.yaml").read_text()
    assert "devices: 2" in config and "strategy: ddp\n" in config
    assert json.loads((folder.parent / "train.json").read_text())["epochs"] == 1
