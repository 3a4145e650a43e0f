"""Tables from synthetic result files: golden snippets, determinism, hash/duplicate errors, collection."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmark.errors import BenchmarkError
from benchmark.results.publish import collect_results, publish_result
from benchmark.results.table_specs import TABLES, paper_reference
from benchmark.results.tables import build_tables
from tests.results.paper_tex import parse_paper_tables
from tests.results.result_factory import result_dict


def test_paper_reference_matches_the_paper_tables() -> None:
    parsed = parse_paper_tables()
    assert paper_reference() == parsed
    assert len(parsed) == 220  # 5x10 + 5x4 + 5 supplement tables x 5 rows x 6
    # spot checks against the paper text
    assert parsed[("table1", "copilot_4d_stv_full-all-rgb-map", "unseen_motions", "f1@10")] == 55.6
    assert parsed[("table1", "time2col-root-rgb-map", "unseen_scenes", "kl")] == 0.94
    assert parsed[("supp_ablation_rec", "copilot_4d_stv_full-all-depth-map", "unseen_scenes", "rec@10")] == 76.2


def _write(folder: Path, name: str, **kwargs: object) -> Path:
    path = folder / name / "result.json"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(result_dict(**kwargs)))
    return path


@pytest.fixture
def runs(tmp_path: Path) -> list[Path]:
    root = tmp_path / "runs"
    return [
        _write(root, "full_m", value=0.5, split="unseen_motions"),
        _write(root, "full_s", value=0.25, split="unseen_scenes", kl=None),
        _write(root, "prior_m", model="prior", views="root", map_on=False, value=0.1, kl=1.5),
        _write(root, "nomap_m", model="copilot_4d_stv_full", map_on=False, value=0.4),
    ]


def test_golden_markdown_latex_csv(runs: list[Path], tmp_path: Path) -> None:
    written = build_tables(runs, tmp_path / "out")
    folder = tmp_path / "out" / "synth-tiny" / "cpu"
    names = {p.name for p in written}
    assert {f"{t.name}.{s}" for t in TABLES for s in ("md", "tex", "csv")} <= names
    assert {"pr_unseen_motions.png", "reliability_unseen_scenes.png"} <= names
    md = (folder / "table1.md").read_text()
    assert md.startswith("## Table 1: comparison with baselines\n")
    assert (
        "| COPILOT | All | 4D STV Full | measured | 50.0 [45.0, 55.0] | 50.0 [45.0, 55.0] | 50.0 [45.0, 55.0] "
        "| 50.0 [45.0, 55.0] | 0.80 [0.70, 0.90] | 12 | 25.0 [20.0, 30.0] | 25.0 [20.0, 30.0] | 25.0 [20.0, 30.0] "
        "| 25.0 [20.0, 30.0] | n/a | 12 |"
    ) in md
    assert (
        "|  |  |  | *paper* | *86.0* | *71.2* | *62.2* | *55.6* | *0.64* |  "
        "| *84.8* | *63.7* | *52.9* | *45.6* | *1.09* |  |"
    ) in md
    assert "| Time2Col | Root | - | measured | — | — | — | — | — | — | — | — | — | — | — | — |" in md
    assert (
        "| Prior (floor) |  |  | measured | 10.0 [5.0, 15.0] | 10.0 [5.0, 15.0] | 10.0 [5.0, 15.0] "
        "| 10.0 [5.0, 15.0] | 1.50 [1.40, 1.60] | 12 | — |"
    ) in md
    table2 = (folder / "table2.md").read_text()
    assert "| All | RGB | no | measured | 40.0 [35.0, 45.0] | 40.0 [35.0, 45.0] | 12 | — | — | — |" in table2
    assert "|  |  |  | *paper* | *70.7* | *43.0* |  | *74.7* | *33.0* |  |" in table2
    tex = (folder / "table1.tex").read_text()
    assert (
        "\\multicolumn{4}{c}{} & \\multicolumn{6}{c}{Unseen Motions} & "
        "\\multicolumn{6}{c}{Unseen Motions \\& Scenes} \\\\"
    ) in tex
    assert "\\textit{paper} & \\textit{86.0}" in tex and "Time2Col & Root & - & measured & -- &" in tex
    rows = (folder / "supp_base_prec.csv").read_text().splitlines()
    assert rows[0] == "table,row,split,metric,value,ci_low,ci_high,paper,wall_s,run_id"
    assert (
        "supp_base_prec,copilot_4d_stv_full-all-rgb-map,unseen_motions,prec@10,50,45,55,51.5,12,"
        "copilot_4d_stv_full-all-rgb-True-unseen_motions"
    ) in rows
    assert "supp_base_prec,time2col-root-rgb-map,unseen_scenes,prec@4,,,,47.7,," in rows


def test_the_prior_note_comes_with_a_prior_row(runs: list[Path], tmp_path: Path) -> None:
    """The prior's F1 beats every model on synth_small: a table showing it says it is input-blind."""
    from benchmark.results.table_specs import PRIOR_NOTE

    build_tables(runs, tmp_path / "with")
    build_tables([p for p in runs if "prior" not in p.parent.name], tmp_path / "without")
    assert PRIOR_NOTE in (tmp_path / "with" / "synth-tiny" / "cpu" / "table1.md").read_text()
    assert PRIOR_NOTE not in (tmp_path / "without" / "synth-tiny" / "cpu" / "table1.md").read_text()


def test_output_is_deterministic(runs: list[Path], tmp_path: Path) -> None:
    first = {p.name: p.read_bytes() for p in build_tables(runs, tmp_path / "a")}
    second = {p.name: p.read_bytes() for p in build_tables(list(reversed(runs)), tmp_path / "b")}
    assert first == second


def test_mixed_split_hash_is_an_error(runs: list[Path], tmp_path: Path) -> None:
    other = _write(tmp_path / "other", "x", model="time2col", views="root", split_hash="9" * 64)
    with pytest.raises(BenchmarkError, match=r"split 'unseen_motions' come from different split files: "
                                             r"sha256 9{64} \(.*other/x/result.json\) "
                                             r"vs s{64} \(.*runs/full_m/result.json\)"):
        build_tables([*runs, other], tmp_path / "out")


def test_mixed_labels_hash_is_an_error(runs: list[Path], tmp_path: Path) -> None:
    other = _write(tmp_path / "other", "x", model="time2col", views="root", labels_hash="7" * 64)
    with pytest.raises(BenchmarkError, match=r"disagree on labels_hash: 7{64} \(.*other/x/result.json\) "
                                             r"vs l{64} \(.*runs/"):
        build_tables([*runs, other], tmp_path / "out")


def test_duplicates(runs: list[Path], tmp_path: Path) -> None:
    rerun = _write(tmp_path / "again", "x", value=0.9, run_id="rerun-2")
    with pytest.raises(BenchmarkError, match="two results for row copilot_4d_stv_full-all-rgb-map "
                                             "on unseen_motions: run rerun-2 \\(.*again/x/result.json\\) "
                                             "and run copilot_4d_stv_full-all-rgb-True-unseen_motions"):
        build_tables([*runs, rerun], tmp_path / "out")
    copy = _write(tmp_path / "copy", "x", value=0.5, split="unseen_motions")  # same run_id: the same run twice
    assert build_tables([*runs, copy], tmp_path / "out")


def test_groups_by_dataset_and_protocol(runs: list[Path], tmp_path: Path) -> None:
    paper = _write(tmp_path / "p", "x", protocol="paper", split_hash="9" * 64)
    written = build_tables([*runs, paper], tmp_path / "out")
    assert written[-1] == tmp_path / "out" / "index.html"  # one page over every group
    assert ({p.parent.relative_to(tmp_path / "out").as_posix() for p in written[:-1]}
            == {"synth-tiny/cpu", "synth-tiny/paper"})
    page = written[-1].read_text()
    assert '<section id="synth-tiny-cpu">' in page and '<section id="synth-tiny-paper">' in page


def test_collect_publish_and_rebuild(runs: list[Path], tmp_path: Path) -> None:
    found = collect_results([tmp_path / "runs"])
    assert found == sorted(p.resolve() for p in runs)
    board = tmp_path / "leaderboards"
    published = [publish_result(p, board) for p in runs]
    assert published[0] == (board / "synth-tiny" / "cpu" / "results"
                            / "copilot_4d_stv_full-all-rgb-map__unseen_motions.json")
    assert publish_result(published[0], board) == published[0]  # publishing in place is a no-op
    assert collect_results([board]) == sorted(p.resolve() for p in published)
    assert collect_results([published[1]]) == [published[1].resolve()]
    from_runs = {p.name: p.read_bytes() for p in build_tables(runs, tmp_path / "a")}
    from_board = {p.name: p.read_bytes() for p in build_tables(collect_results([board]), tmp_path / "b")}
    assert from_runs == from_board


def test_collection_errors(tmp_path: Path) -> None:
    with pytest.raises(BenchmarkError, match="result source .*nowhere does not exist"):
        collect_results([tmp_path / "nowhere"])
    with pytest.raises(BenchmarkError, match="no result files to build tables from"):
        build_tables([], tmp_path)


def test_gated_supplement_has_no_paper_rows_and_dashes_for_missing_metrics(tmp_path: Path) -> None:
    """A result without gated_kl (no maps) or written before the gated metrics shows — there, not n/a."""
    old = result_dict(model="time2col", views="root")
    old["metrics"] = {k: v for k, v in old["metrics"].items() if not k.startswith("gated_")}
    path = tmp_path / "old" / "result.json"
    path.parent.mkdir()
    path.write_text(json.dumps(old))
    runs = [_write(tmp_path / "runs", "full", value=0.5), path]
    build_tables(runs, tmp_path / "out")
    md = (tmp_path / "out" / "synth-tiny" / "cpu" / "supp_gated.md").read_text()
    assert md.startswith("## Supplement: gated by the predicted collision (secondary metrics)\n")
    assert "g = gated, as deployed: a window whose predicted col is below 0.5 predicts no joint and no map" in md
    assert "*paper*" not in md and "'paper' rows" not in md
    assert "| Method | Views | Attention | Modality | Map | Source | gPrec@4 (M) | gRec@4 (M) | gF1@4 (M) |" in md
    cells = " | ".join(["50.0 [45.0, 55.0]"] * 9)
    assert f"| COPILOT | All | 4D STV Full | RGB | yes | measured | {cells} | — | 12 |" in md  # no gated_kl stored
    assert f"| Time2Col | Root | - | RGB | yes | measured | {' | '.join(['—'] * 10)} | 12 |" in md
    rows = (tmp_path / "out" / "synth-tiny" / "cpu" / "supp_gated.csv").read_text().splitlines()
    assert (
        "supp_gated,time2col-root-rgb-map,unseen_motions,gated_f1@4,,,,,12,"
        "time2col-root-rgb-True-unseen_motions"
    ) in rows
