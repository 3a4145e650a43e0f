"""Forest and paired-difference pictures: written from result files, byte-stable, skipped when empty."""
from __future__ import annotations

import html
from pathlib import Path

from benchmark.results.forest import FOREST_METRICS, PlotRow, stem, write_comparisons
from benchmark.results.schema import validate_result
from benchmark.results.table_specs import REFERENCE_ROW
from benchmark.results.tables import build_tables
from tests.results.result_factory import result_dict
from tests.results.test_replicates import _kl, _predictions, _record

SPLIT = "unseen_motions"


def _row(key: str, record, *, prior: bool = False, paper=None) -> PlotRow:
    return PlotRow(label=key, key=key, results={SPLIT: record}, paper=paper or {}, prior=prior)


def test_forest_per_metric_without_replicates_no_paired_picture(tmp_path: Path) -> None:
    rows = [_row(REFERENCE_ROW, validate_result(result_dict())),
            _row("prior-all-rgb-map", validate_result(result_dict(model="prior", value=0.3)), prior=True,
                 paper={(SPLIT, "col_acc"): 80.0})]
    written = write_comparisons(rows, REFERENCE_ROW, tmp_path)
    assert [p.name for p in written] == [f"forest_{stem(m)}.png" for m in FOREST_METRICS]
    assert all(p.read_bytes().startswith(b"\x89PNG") for p in written)
    again = write_comparisons(rows, REFERENCE_ROW, tmp_path / "again")
    assert [p.read_bytes() for p in again] == [p.read_bytes() for p in written]  # byte-stable


def test_a_metric_no_row_holds_gets_no_forest(tmp_path: Path) -> None:
    d = result_dict()
    del d["metrics"]["kl"]  # a model without maps stores no kl
    written = write_comparisons([_row(REFERENCE_ROW, validate_result(d))], REFERENCE_ROW, tmp_path)
    assert "forest_kl.png" not in {p.name for p in written} and len(written) == len(FOREST_METRICS) - 1


def _runs_with_replicates(folder: Path) -> list[Path]:
    """The paper's model, two other rows scored with replicates, and one older row without."""
    specs = [("copilot_4d_stv_full", "all", True, 0.3, 0), ("time2col", "root", True, 0.5, 1),
             ("copilot_3d_st", "root", True, 0.25, 2)]
    paths = []
    for model, views, map_on, skill, seed in specs:
        record = _record(_predictions(seed, skill), kl=_kl(seed), model=model, views=views, map_on=map_on)
        path = folder / model / "result.json"
        path.parent.mkdir(parents=True)
        path.write_text(record.to_json())
        paths.append(path)
    old = folder / "old" / "result.json"
    old.parent.mkdir()
    old.write_text(validate_result(result_dict(model="copilot_3d_st", views="all")).to_json())
    return [*paths, old]


def test_tables_draw_paired_differences_from_stored_replicates(tmp_path: Path) -> None:
    written = build_tables(_runs_with_replicates(tmp_path / "runs"), tmp_path / "out")
    folder = tmp_path / "out" / "synth-tiny" / "cpu"
    assert folder / "paired_unseen_motions.png" in written
    assert not (folder / "paired_unseen_scenes.png").exists()  # no result on that split
    assert {f"forest_{stem(m)}.png" for m in FOREST_METRICS} <= {p.name for p in written}
    page = (tmp_path / "out" / "index.html").read_text()
    assert 'src="synth-tiny/cpu/paired_unseen_motions.png"' in page and "No paired-difference picture" not in page
    again = build_tables(_runs_with_replicates(tmp_path / "runs2"), tmp_path / "out2")
    assert ([p.read_bytes() for p in again if p.suffix == ".png"]
            == [p.read_bytes() for p in written if p.suffix == ".png"])


def test_no_paired_picture_without_the_reference_or_replicates(tmp_path: Path) -> None:
    other = validate_result(result_dict(model="time2col", views="root"))
    reference = validate_result(result_dict())
    alone = write_comparisons([_row("time2col-root-rgb-map", other)], REFERENCE_ROW, tmp_path)
    assert not any(p.name.startswith("paired_") for p in alone)
    only = write_comparisons([_row(REFERENCE_ROW, reference)], REFERENCE_ROW, tmp_path)
    assert not any(p.name.startswith("paired_") for p in only)
    build_tables([_write(tmp_path / "a", result_dict(model="time2col", views="root"))], tmp_path / "out")
    page = html.unescape((tmp_path / "out" / "index.html").read_text())
    assert "the paper's model (copilot_4d_stv_full-all-rgb-map) has no result here" in page
    build_tables([_write(tmp_path / "b", result_dict())], tmp_path / "out2")
    assert "it needs bootstrap replicates stored in the result files" in (tmp_path / "out2" / "index.html").read_text()


def _write(folder: Path, d: dict) -> Path:
    folder.mkdir(parents=True)
    (folder / "result.json").write_text(validate_result(d).to_json())
    return folder / "result.json"


def test_an_interval_a_rounding_error_off_its_point_draws():
    """Issue 27: a zero-width interval in float32 beside its float64 point gave matplotlib a negative
    arm ('xerr' must not contain negative values) and crashed tables."""
    import numpy as np

    from benchmark.results.forest import _arms

    point = 0.7
    stored = float(np.float32(point))          # 0.699999988..., below its float64 point
    (low,), (high,) = _arms(100.0, point, stored, stored)
    assert high == 0.0 and 0.0 <= low < 1e-4
