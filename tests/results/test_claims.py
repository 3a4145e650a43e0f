"""The claims table: the paper's five claims judged from the replicates that result files store."""
from __future__ import annotations

import html
from pathlib import Path

from benchmark.results import claims
from benchmark.results.replicates import PairedDifference
from benchmark.results.tables import build_tables
from tests.results.test_replicates import _predictions, _record


def _d(low: float, high: float) -> PairedDifference:
    return PairedDifference(diff=(low + high) / 2, ci_low=low, ci_high=high, p_value=0.5)


def test_a_pairing_is_judged_on_col_or_auroc_and_never_on_f1() -> None:
    up, down, zero = _d(0.01, 0.05), _d(-0.05, -0.01), _d(-0.01, 0.01)
    verdict = claims.pairing_verdict
    assert verdict({"col_acc": up, "col_auroc": zero, "f1@4": down}) == claims.REPRODUCED
    assert verdict({"col_acc": zero, "col_auroc": down, "f1@4": up}) == claims.REVERSED
    assert verdict({"col_acc": up, "col_auroc": down}) == claims.MIXED
    assert verdict({"col_acc": zero, "col_auroc": zero}) == claims.NOT_SHOWN
    assert verdict({"col_acc": None, "col_auroc": up}) == claims.ABSENT
    assert claims.claim_verdict([claims.REPRODUCED, claims.REPRODUCED]) == claims.REPRODUCED
    assert claims.claim_verdict([claims.REPRODUCED, claims.NOT_SHOWN]) == claims.MIXED
    assert claims.claim_verdict([claims.REVERSED, claims.ABSENT]) == claims.ABSENT


def _results(folder: Path, rows: list[tuple[str, str, str, bool, float]]) -> list[Path]:
    paths = []
    for seed, (model, views, modality, map_on, skill) in enumerate(rows):
        record = _record(_predictions(seed, skill), model=model, views=views, modality=modality, map_on=map_on)
        path = folder / f"{model}-{views}-{modality}-{map_on}" / "result.json"
        path.parent.mkdir(parents=True)
        path.write_text(record.to_json())
        paths.append(path)
    return paths


def test_tables_write_the_claims_from_result_files(tmp_path: Path) -> None:
    """Depth far better than RGB reproduces that claim; a missing row leaves its claims missing."""
    files = _results(tmp_path / "runs", [("copilot_4d_stv_full", "all", "depth", True, 0.9),
                                         ("copilot_4d_stv_full", "all", "rgb", True, 0.1),
                                         ("time2col", "root", "rgb", True, 0.9)])
    build_tables(files, tmp_path / "out")
    folder = tmp_path / "out" / "synth-tiny" / "cpu"
    text = (folder / "claims.md").read_text()
    assert "- Unseen Motions: 1 of 5 reproduced (Depth > RGB)" in text
    depth = next(line for line in text.splitlines() if line.startswith("| Depth > RGB"))
    assert depth.endswith("| reproduced | reproduced |")
    transformer = next(line for line in text.splitlines() if line.startswith("| Transformer > Time2Col"))
    assert "| reversed | missing |" in transformer        # root 3D ST, its second pairing, has no result
    rows = (folder / "claims.csv").read_text().splitlines()
    assert rows[0].startswith("split,claim,better,worse,metric,diff,ci_low,ci_high,p_value")
    assert any(r.startswith("unseen_motions,Depth > RGB,copilot_4d_stv_full-all-depth-map,") for r in rows)
    assert "\\begin{tabular}" in (folder / "claims.tex").read_text()
    page = html.unescape((tmp_path / "out" / "index.html").read_text())
    assert "The paper's claims: paired differences" in page and "1 of 5 reproduced (Depth > RGB)" in page
    readme = (folder / "README.md").read_text()
    assert readme.startswith("# Board: synth-tiny / protocol cpu") and "do not edit" in readme
    assert (folder / "headline.md").read_text() in readme and (folder / "claims.md").read_text() in readme
    for name in ("table1.md", "claims.csv", "forest_col_acc.png"):
        assert f"- [{name}]({name})" in readme and (folder / name).is_file()



def test_the_preamble_names_what_each_split_resampled(tmp_path: Path) -> None:
    """A v2 board resamples scenes on unseen scenes: its tables must not say "sequence-bootstrap"."""
    import json

    paths = []
    for split, unit in (("unseen_motions", "sequence"), ("unseen_scenes", "scene")):
        d = json.loads(_record(_predictions(0, 0.5), model="time2col", views="root", split=split).to_json())
        if unit != "sequence":
            d["curves"]["bootstrap"]["unit"] = unit
        path = tmp_path / "runs" / split / "result.json"
        path.parent.mkdir(parents=True)
        path.write_text(json.dumps(d))
        paths.append(path)
    build_tables(paths, tmp_path / "out")
    text = (tmp_path / "out" / "synth-tiny" / "cpu" / "table1.md").read_text()
    assert "[95 % bootstrap interval; resampled: M sequences, M&S scenes, then sequences within them]" in text
