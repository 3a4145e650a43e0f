"""Benchmark scripts refuse bad arguments before any measuring starts."""
import subprocess
import sys
from pathlib import Path

from tests.cli_helpers import load_script, script_refuses

ROOT = Path(__file__).parents[1]


def test_bench_adapters_names_an_unknown_configuration():
    out = subprocess.run([sys.executable, "scripts/bench_adapters.py", "--only", "4d_full nope"], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 2
    assert "unknown configuration(s) '4d_full nope'; valid: '4d_full cpu default'" in out.stderr


def _refused(script: str, *args: str) -> str:
    return script_refuses(ROOT / "scripts" / script, *args)


def _script(name: str):
    return load_script(ROOT / "scripts" / f"{name}.py")


def test_bench_runtime_refuses_a_missing_gpu_and_no_warmup(capsys):
    import pytest
    import torch

    bench = _script("bench_runtime")
    if not torch.cuda.is_available():
        with pytest.raises(SystemExit) as exc:
            bench.main(["--devices", "cuda"])
        assert exc.value.code == 2 and "sees no CUDA GPU" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        bench.main(["--warmup", "0"])
    assert exc.value.code == 2 and "--warmup must be at least 1, got 0" in capsys.readouterr().err


def test_bench_runtime_modes_and_kept_notes(tmp_path):
    """bf16 autocast runs (on the CPU here) and the hand-written notes below the marker survive."""
    import torch

    bench = _script("bench_runtime")
    out_file = tmp_path / "runtime.md"
    out_file.write_text(f"old table\n{bench.KEEP_MARKER}\n## GPU\nhand-written\n")
    bench.main(["--threads", str(torch.get_num_threads()), "--devices", "cpu", "--sizes", "tiny", "--modes", "fp32",
                "bf16", "--warmup", "1", "--repeats", "1", "--out", str(out_file)])
    text = out_file.read_text()
    assert "old table" not in text and text.endswith(f"{bench.KEEP_MARKER}\n## GPU\nhand-written\n")
    rows = [line for line in text.splitlines() if line.startswith(("| root only", "| six views"))]
    assert [row.split(" | ")[7] for row in rows] == ["fp32", "fp32", "bf16", "bf16"]


def test_bench_sim_needs_a_run():
    out = subprocess.run([sys.executable, "scripts/bench_sim.py", "--repeat", "0"], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 2 and "--repeat must be at least 1, got 0" in out.stderr


def test_joint_reference_scores_a_constant_joint_set_with_the_tables_f1():
    import numpy as np
    import pytest

    from benchmark.constants import JOINTS

    reference = _script("joint_reference")
    joint = np.zeros((2, 10), dtype=np.int64)
    hand = JOINTS.index("left_hand")
    joint[0, hand] = joint[1, [hand, JOINTS.index("right_hand")]] = 1
    labels = reference.WindowLabels(col=np.ones(2, dtype=np.int64), joint=joint, sequence=np.array(["a", "b"]))
    f1 = reference.f1_of(labels, (hand,))
    assert f1[10] == pytest.approx((1.0 + 2 / 3) / 2)  # window b: P 1, R 1/2
    assert f1[4] == pytest.approx(1.0)                  # both hands are one group at N = 4
    assert reference.f1_of(labels, ())[4] == 0.0        # predicting nothing scores 0 (zero_division=0)


def test_joint_reference_writes_its_record_and_needs_positive_training_windows(tiny_data_root, tmp_path,
                                                                               monkeypatch, capsys):
    import json

    import pytest

    out = tmp_path / "ref.json"
    monkeypatch.setattr(sys, "argv", ["joint_reference", "--data", str(tiny_data_root / "synth_tiny"),
                                      "--out", str(out)])
    _script("joint_reference").main()
    record = json.loads(out.read_text())
    assert record["chosen_on"] == "train" and set(record["reference"]) == {"f1@4", "f1@6", "f1@10"}
    assert all(r[s] is None or 0.0 <= r[s] <= 1.0 for r in record["reference"].values() for s in ("val", "train"))
    reference = _script("joint_reference")
    monkeypatch.setattr(reference, "positive_rows", lambda windows, sequences: windows.iloc[:0])
    with pytest.raises(SystemExit):
        reference.main()
    assert "has no positive training window, so F1@N has no reference" in capsys.readouterr().err


def test_joint_reference_run_needs_a_training_folder(tmp_path):
    assert f"no model.pt in {tmp_path}; --run takes a training folder" in _refused(
        "joint_reference.py", "--run", str(tmp_path))


def test_avoid_side_counts_the_turns_a_map_would_choose_against_the_targets(tiny_data_root, tmp_path):
    import dataclasses

    import pytest
    import torch

    from benchmark.contract import AdapterOutput
    from benchmark.data.format import open_dataset
    from benchmark.data.loader import WindowDataset
    from benchmark.data.splits import read_split, write_split
    from benchmark.errors import BenchmarkError

    class OneSide(torch.nn.Module):
        """All map mass in one half of every frame, a fixed collision logit."""
        views, modality, predicts_map = ("pelvis",), "rgb", True

        def __init__(self, left: bool, col_logit: float) -> None:
            super().__init__()
            self.left, self.col_logit = left, col_logit

        def forward(self, frames):
            b, v, t, _, h, w = frames.shape
            maps = torch.full((b, v, t, h, w), -20.0)
            (maps[..., : w // 2] if self.left else maps[..., w // 2:]).fill_(5.0)
            return AdapterOutput(col_logit=torch.full((b,), self.col_logit), joint_logits=torch.zeros(b, 10),
                                 map_logits=maps)

    side = _script("avoid_side")
    dataset = open_dataset(tiny_data_root / "synth_tiny")
    split = read_split(write_split(dataset, folder=tmp_path))
    windows = WindowDataset(dataset, split, "train", views=["pelvis"])
    left = side.side_agreement(OneSide(True, 3.0), windows, progress=False)
    assert 0 < left.windows <= int(windows.targets()["col"].sum())
    assert left.agree == left.target_left and left.fired == left.windows and left.fired_agree == left.agree
    right = side.side_agreement(OneSide(False, -3.0), windows, progress=False)   # p = 0.047: never fires
    assert right.windows == left.windows and right.agree == right.blind == left.windows - left.target_left
    assert right.fired == right.fired_agree == 0
    w = dataset.windows
    free = set(w["sequence_id"]) - set(w.loc[w["col"] > 0, "sequence_id"])
    seen = [s for name in ("train", "val", "test_unseen_motions") for s in split.subsets[name]]
    negatives = dataclasses.replace(split, subsets={**split.subsets, "val": [s for s in seen if s in free],
                                                    "test_unseen_motions": [],
                                                    "train": [s for s in seen if s not in free]})
    assert negatives.subsets["val"]
    with pytest.raises(BenchmarkError, match="subset 'val' has no positive window with a target in the root view's"):
        side.side_agreement(OneSide(True, 3.0), WindowDataset(dataset, negatives, "val", views=["pelvis"]),
                            progress=False)


def test_avoid_side_refuses_bad_arguments(tmp_path):
    assert "unknown subset 'vall'; valid: train, val, test_unseen_motions" in _refused(
        "avoid_side.py", "--checkpoint", "x", "--subset", "vall")
    assert "--threshold must be in (0, 1], got 0.0" in _refused(
        "avoid_side.py", "--checkpoint", "x", "--threshold", "0")
    assert f"error: no checkpoint at {tmp_path}: expected a run folder containing model.pt" in _refused(
        "avoid_side.py", "--checkpoint", str(tmp_path))


def test_board_kl_terms_publishes_only_terms_that_give_the_recorded_kl_back(tmp_path):
    """A row whose re-made predictions or KL differ from the committed ones keeps no terms file."""
    import json

    import numpy as np
    import pandas as pd

    from benchmark.metrics.kl import KLTerms
    from benchmark.results.scoring import write_kl_terms

    script = _script("board_kl_terms")
    results, remade = tmp_path / "results", tmp_path / "remade"
    results.mkdir()
    remade.mkdir()
    ids = ["a_w00", "a_w01"]
    committed = pd.DataFrame({"sample_id": ids, "col_prob": [0.2, 0.9], "joint_prob": [[0.1] * 10, [0.6] * 10]})
    committed.to_parquet(results / "m-all-rgb-map__unseen_scenes.predictions.parquet", index=False)
    record = {"metrics": {"kl": {"value": 1.5}}, "data": {"name": "synth_small"}}
    (results / "m-all-rgb-map__unseen_scenes.json").write_text(json.dumps(record))
    (results / "n-all-rgb-nomap__unseen_scenes.json").write_text(json.dumps({"metrics": {"kl": None}}))
    assert [(r, s) for r, s, _ in script.rows_without_terms(results)] == [("m-all-rgb-map", "unseen_scenes")]
    committed.iloc[::-1].to_parquet(remade / "predictions.parquet", index=False)     # another order is fine
    write_kl_terms(remade, ids, KLTerms(sum=np.array([0.0, 3.0]), count=np.array([0, 2]),
                                        uniform=np.array([0.0, 4.0])))
    good = script.check("m-all-rgb-map", "unseen_scenes", record, remade, results=results, tol=1e-4, kl_tol=1e-4)
    assert good["ok"] and good["kl"] == 1.5 and good["max_abs_col_prob"] == 0.0
    other = script.check("m-all-rgb-map", "unseen_scenes", {"metrics": {"kl": {"value": 1.6}}}, remade,
                         results=results, tol=1e-4, kl_tol=1e-4)
    assert not other["ok"]
    committed.assign(col_prob=[0.2, 0.8]).to_parquet(remade / "predictions.parquet", index=False)
    assert not script.check("m-all-rgb-map", "unseen_scenes", record, remade, results=results, tol=1e-4,
                            kl_tol=1e-4)["ok"]
