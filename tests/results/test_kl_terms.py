"""Per-window KL terms travel with predictions, so `score` reproduces KL where the maps are not shipped."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd

from benchmark.atomic import sha256_file
from benchmark.cli import main
from tests.cli_helpers import cli_fails


def _score(capsys, predictions: Path, tiny_data_root: Path) -> list[str]:
    main(["score", str(predictions), "data=synth_tiny", f"paths.data={tiny_data_root}", "bootstrap.replicates=20"])
    return capsys.readouterr().out.strip().splitlines()


def _kl_line(lines: list[str]) -> str:
    return next(line for line in lines if line.startswith("kl "))


def test_kl_is_scored_from_the_terms_without_the_maps(capsys, tiny_data_root: Path, tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    main(["run", "model=copilot_3d_st", "model.views=root", "data=synth_tiny", "protocol=smoke",
          f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=20"])
    folder = Path(capsys.readouterr().out.strip().splitlines()[-1])
    result = json.loads((folder / "result.json").read_text())
    assert result["artifacts"]["kl_terms"] == {"file": "kl_terms.parquet",
                                               "sha256": sha256_file(folder / "kl_terms.parquet")}
    with_maps = _score(capsys, folder / "predictions.parquet", tiny_data_root)
    assert not any(line.startswith("note: kl from") for line in with_maps)

    # The board ships predictions and KL terms, not maps: score reads the terms and says so.
    main(["tables", f"paths.runs={runs}", f"out={tmp_path / 'board'}"])
    capsys.readouterr()
    published = tmp_path / "board" / "synth_tiny" / "smoke" / "results"
    shipped = published / "copilot_3d_st-root-rgb-map__unseen_scenes.predictions.parquet"
    assert (published / "copilot_3d_st-root-rgb-map__unseen_scenes.predictions.kl_terms.parquet").is_file()
    assert not list(published.glob("*.npy"))
    without = _score(capsys, shipped, tiny_data_root)
    assert without[1].startswith("note: kl from the per-window terms recorded in") and "(no maps beside" in without[1]
    assert _kl_line(without) == _kl_line(with_maps)

    # A terms file that lacks a window of the predictions is refused, naming the counts.
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(folder / "predictions.parquet", alone / "predictions.parquet")
    pd.read_parquet(folder / "kl_terms.parquet").iloc[1:].to_parquet(alone / "kl_terms.parquet", index=False)
    cli_fails(capsys, ["score", str(alone / "predictions.parquet"), "data=synth_tiny", f"paths.data={tiny_data_root}"],
              "does not hold the predictions' windows (1 missing, 0 foreign, 0 repeated)")
    pd.read_parquet(folder / "kl_terms.parquet").rename(columns={"kl_sum": "x"}).to_parquet(alone / "kl_terms.parquet")
    cli_fails(capsys, ["score", str(alone / "predictions.parquet"), "data=synth_tiny", f"paths.data={tiny_data_root}"],
              "has columns", "expected ['sample_id', 'kl_sum', 'kl_count', 'kl_uniform']")
    terms = pd.read_parquet(folder / "kl_terms.parquet")
    terms.assign(kl_sum=float("nan")).to_parquet(alone / "kl_terms.parquet", index=False)
    cli_fails(capsys, ["score", str(alone / "predictions.parquet"), "data=synth_tiny", f"paths.data={tiny_data_root}"],
              "holds non-finite sums or negative counts")
    (alone / "kl_terms.parquet").write_bytes(b"not parquet")
    cli_fails(capsys, ["score", str(alone / "predictions.parquet"), "data=synth_tiny", f"paths.data={tiny_data_root}"],
              "cannot read KL terms file")


def _committed_rows_with_terms() -> list[tuple[Path, Path]]:
    from benchmark.results.scoring import kl_terms_file

    root = Path(__file__).resolve().parents[2] / "leaderboards"
    return [(result, kl_terms_file(result.with_name(f"{result.stem}.predictions.parquet")))
            for result in sorted(root.glob("*/*/results/*__*.json"))
            if kl_terms_file(result.with_name(f"{result.stem}.predictions.parquet")).is_file()]


def test_every_committed_kl_terms_file_gives_its_rows_recorded_kl_back() -> None:
    """What `score` re-scores KL from: each shipped terms file holds the committed predictions'
    windows and its sums give the KL (and gated KL) the row's result records."""
    import numpy as np

    from benchmark.metrics.table import THRESHOLD
    from benchmark.results.scoring import read_kl_terms

    pairs = _committed_rows_with_terms()
    assert pairs
    for result, terms_file in pairs:
        metrics = json.loads(result.read_text())["metrics"]
        predictions = pd.read_parquet(result.with_name(f"{result.stem}.predictions.parquet"))
        terms = read_kl_terms(terms_file, list(predictions["sample_id"]))
        kl = terms.sum.sum() / terms.count.sum()
        gated = np.where(predictions["col_prob"].to_numpy() >= THRESHOLD, terms.sum, terms.uniform).sum() / \
            terms.count.sum()
        assert abs(kl - metrics["kl"]["value"]) < 1e-4, result.name
        assert abs(gated - metrics["gated_kl"]["value"]) < 1e-4, result.name
