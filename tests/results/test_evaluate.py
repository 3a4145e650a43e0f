"""`copilot-bench evaluate MODEL data=OTHER`: a shipped or trained model scored on another dataset,
through the CLI as a user types it."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from benchmark.cli import main
from benchmark.data.format import open_dataset
from benchmark.results.evaluation import load_evaluation
from tests.cli_helpers import cli_fails

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "leaderboards" / "synth_small" / "cpu" / "results"
ROOT_3D_ST = SHIPPED / "copilot_3d_st-root-rgb-map.model.pt"


def _evaluate(capsys, *args: str) -> list[str]:
    main(["evaluate", *args, "bootstrap.replicates=20"])
    return capsys.readouterr().out.strip().splitlines()


def test_a_shipped_model_on_another_dataset(capsys, tiny_data_root: Path, tmp_path: Path) -> None:
    out = _evaluate(capsys, str(ROOT_3D_ST), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                    f"paths.runs={tmp_path}")
    folder = Path(out[-1])
    assert folder.parent.parent.parent == tmp_path / "evaluations"
    assert folder.name == "all" and folder.parent.name.startswith("copilot_3d_st-root-rgb-map-cpu-ckpt")
    record = load_evaluation(folder / "evaluation.json")
    dataset = open_dataset(tiny_data_root / "synth_tiny")
    assert record.trained_on.dataset == "synth_small" and record.data.name == "synth_tiny"
    assert record.data.labels_hash == dataset.labels_sha256 and record.data.frames_hash == dataset.frames_sha256
    assert record.trained_on.labels_hash != record.data.labels_hash and len(record.checkpoint.sha256) == 64
    assert record.subset.split_file is None and record.counts["windows"] == len(dataset.windows)
    predictions = pd.read_parquet(folder / "predictions.parquet")
    assert len(predictions) == len(dataset.windows) and (folder / "maps.npy").is_file()
    assert out[0].startswith("evaluated: copilot_3d_st trained on synth_small, scored on synth_tiny/all")
    assert [line.split()[0] for line in out[1:5]] == ["Col", "col", "F1@4", "KL"]
    assert "[" in out[1] and "%" in out[1] and record.metrics["kl"] is not None     # maps scored: KL
    again = _evaluate(capsys, str(ROOT_3D_ST), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                      f"paths.runs={tmp_path}")
    assert again[0].startswith("finished evaluation found, reusing it") and again[-1] == str(folder)
    original = (folder / "predictions.parquet").read_bytes()
    predictions.assign(col_prob=1 - predictions["col_prob"]).to_parquet(folder / "predictions.parquet")
    cli_fails(capsys, ["evaluate", str(ROOT_3D_ST), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                       f"paths.runs={tmp_path}", "bootstrap.replicates=20"],
              f"{folder / 'predictions.parquet'} has sha256", "it was changed after evaluation")
    (folder / "predictions.parquet").write_bytes(original)
    cli_fails(capsys, ["evaluate", str(ROOT_3D_ST), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                       f"paths.runs={tmp_path}", "bootstrap.replicates=7"],
              "holds another evaluation (it differs in bootstrap); pass out=DIR")


def test_a_split_subset_and_a_run_folder(capsys, tiny_data_root: Path, tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    main(["run", "model=prior", "split=unseen_motions", "data=synth_tiny", "protocol=smoke",
          f"paths.data={tiny_data_root}", f"paths.runs={runs}", "bootstrap.replicates=20"])
    run_folder = Path(capsys.readouterr().out.strip().splitlines()[-1])
    result = json.loads((run_folder / "result.json").read_text())
    out = _evaluate(capsys, str(run_folder.parent), "data=synth_tiny", f"paths.data={tiny_data_root}",
                    f"paths.runs={runs}", "subset=test_unseen_motions")
    record = load_evaluation(Path(out[-1]) / "evaluation.json")
    assert record.subset.name == "test_unseen_motions" and record.subset.split_sha256 == result["split"]["sha256"]
    assert record.counts == result["counts"]           # the same windows the run scored
    assert record.metrics["col_acc"].value == pytest.approx(result["metrics"]["col_acc"]["value"])
    default = _evaluate(capsys, str(run_folder.parent), "data=synth_tiny", f"paths.data={tiny_data_root}",
                        f"paths.runs={runs}")                       # the split group's test subset: unseen scenes
    assert Path(default[-1]).name == "test_unseen_scenes"
    before = {p.name: p.read_bytes() for p in run_folder.iterdir() if p.is_file()}
    cli_fails(capsys, ["evaluate", str(ROOT_3D_ST), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                       f"out={run_folder}"],
              f"{run_folder} holds files no evaluation writes (config.yaml, result.json)", "never overwritten")
    assert {p.name: p.read_bytes() for p in run_folder.iterdir() if p.is_file()} == before   # the run's files kept


def test_an_imported_official_export(capsys, tiny_data_root: Path, tmp_path: Path) -> None:
    """What a user with the real release runs first: a shipped model on an imported dataset."""
    export = tmp_path / "release"
    main(["export-official", "data=synth_tiny", f"paths.data={tiny_data_root}", f"out={export}"])
    data = tmp_path / "data"
    main(["import-official", str(export), "name=imported", f"paths.data={data}"])
    capsys.readouterr()
    out = _evaluate(capsys, str(ROOT_3D_ST), "data=imported", "subset=all", f"paths.data={data}",
                    f"paths.runs={tmp_path / 'runs'}")
    record = load_evaluation(Path(out[-1]) / "evaluation.json")
    assert record.data.name == "imported" and record.trained_on.dataset == "synth_small"
    assert record.counts["windows"] == len(open_dataset(data / "imported").windows)
    for split_file in (data / "imported").glob("imported.v*.json"):   # its split file lost: no split's scores
        split_file.unlink()
    commands = (["score", out[-1]], ["compare", out[-1], f"other={out[-1]}"], ["validate", f"predictions={out[-1]}"])
    for command in commands:
        cli_fails(capsys, [*command, "split=unseen_scenes", f"paths.data={data}", "bootstrap.replicates=20"],
                  "dataset 'imported' has no split", "or score every window with subset=all")


def test_refusals_name_the_bad_value(capsys, tiny_data_root: Path, tmp_path: Path) -> None:
    base = ["data=synth_tiny", f"paths.data={tiny_data_root}", f"paths.runs={tmp_path}"]
    cli_fails(capsys, ["evaluate", *base], "evaluate needs a model: evaluate MODEL data=NAME")
    cli_fails(capsys, ["evaluate", str(ROOT_3D_ST), *base, "subset=tset"],
              "unknown subset 'tset'", "Valid: all, test_unseen_motions, test_unseen_scenes, train, val")
    cli_fails(capsys, ["evaluate", str(tmp_path / "nothing"), *base], f"no checkpoint at {tmp_path / 'nothing'}")
    cli_fails(capsys, ["evaluate", str(ROOT_3D_ST), "data=synth_small", f"paths.data={tmp_path / 'empty'}"],
              "dataset folder not found", "copilot-bench generate data=synth_small")
    assert not (tmp_path / "empty").exists()           # nothing generated


def test_another_image_size_is_refused(capsys, tmp_path: Path) -> None:
    """An imported dataset made at 16 px cannot feed a model trained at 64 px."""
    from tests.data.release_fixture import build_release

    release = build_release(tmp_path / "release")
    data = tmp_path / "data"
    main(["import-official", str(release), "name=small16", f"paths.data={data}", "protocol.image_size=16"])
    capsys.readouterr()
    cli_fails(capsys, ["evaluate", str(ROOT_3D_ST), "data=small16", "subset=all", f"paths.data={data}",
                       f"paths.runs={tmp_path}"],
              "was trained at 64x64 px, but dataset 'small16' has 16x16 px images")


def test_score_and_compare_follow_the_predictions_dataset(capsys, tiny_data_root: Path, tmp_path: Path) -> None:
    """Issue 27.3: without data= they started generating synth_small (the default) for synth_tiny's
    predictions; a data= naming another dataset said "miss 3 of 10 labelled windows"."""
    out = _evaluate(capsys, str(ROOT_3D_ST), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                    f"paths.runs={tmp_path}")
    folder = out[-1]
    main(["score", folder, f"paths.data={tiny_data_root}", "bootstrap.replicates=20"])
    scored = capsys.readouterr().out
    assert "on synth_tiny/all" in scored
    main(["compare", folder, f"other={folder}", f"paths.data={tiny_data_root}", "bootstrap.replicates=20"])
    assert "paired bootstrap" in capsys.readouterr().out
    main(["validate", f"predictions={folder}", f"paths.data={tiny_data_root}"])
    assert capsys.readouterr().out.startswith("ok: ")
    cli_fails(capsys, ["score", folder, "data=synth_small", f"paths.data={tiny_data_root}"],
              f"{folder} holds predictions for dataset 'synth_tiny', not data='synth_small'")
    assert not (tiny_data_root / "synth_small").exists()


def test_score_never_generates_a_dataset(capsys, tmp_path: Path) -> None:
    shipped = SHIPPED / "copilot_3d_st-root-rgb-map__unseen_scenes.predictions.parquet"
    cli_fails(capsys, ["score", str(shipped), "data=synth_small", "split=unseen_scenes",
                       f"paths.data={tmp_path / 'data'}"],
              f"dataset folder not found: {tmp_path / 'data' / 'synth_small'}",
              "copilot-bench generate data=synth_small")
    assert not (tmp_path / "data").exists()


def test_a_boards_published_predictions_name_their_dataset_and_split(capsys, tmp_path: Path) -> None:
    """A board's ``<row>__<split>.predictions.parquet`` follows its ``<row>__<split>.json``: without data=,
    score read the default tier's windows and said "predictions miss 1709 of 1750 labelled windows"."""
    from benchmark.eval.rescore import follow_predictions

    shipped = SHIPPED / "copilot_3d_st-root-rgb-map__unseen_motions.predictions.parquet"
    assert follow_predictions([f"predictions={shipped}"]) == [f"predictions={shipped}", "data=synth_small",
                                                              "split=unseen_motions"]
    cli_fails(capsys, ["score", str(shipped), "data=synth_scenes", f"paths.data={tmp_path}"],
              f"{shipped} holds predictions for dataset 'synth_small', not data='synth_scenes'")
    renamed = tmp_path / "copilot_3d_st-root-rgb-map__unseen_motions.predictions.parquet"
    renamed.write_bytes(shipped.read_bytes())          # no result beside it: nothing to follow
    assert follow_predictions([f"predictions={renamed}"]) == [f"predictions={renamed}"]


def test_auto_bootstrap_resamples_scenes_on_unseen_scenes_of_a_v2_split_only() -> None:
    """Issue 25.5: on unseen scenes the bootstrap resamples scenes where the split holds enough of them (v2)."""
    from types import SimpleNamespace

    from benchmark.eval.evaluate import resolve_unit

    v1, v2 = SimpleNamespace(version=1), SimpleNamespace(version=2)
    assert resolve_unit("auto", subset="test_unseen_scenes", split=v2) == "scene"
    assert resolve_unit("auto", subset="test_unseen_motions", split=v2) == "sequence"
    assert resolve_unit("auto", subset="test_unseen_scenes", split=v1) == "sequence"    # committed boards as made
    assert resolve_unit("scene", subset="all", split=v1) == "scene"


def test_figures_draw_from_a_shipped_model_through_its_evaluation(capsys, tiny_data_root: Path, tmp_path: Path) -> None:
    """Issue 27.5: ``figures checkpoint=<shipped model.pt>`` wanted an evaluated run; an ``evaluate`` folder is one."""
    out = _evaluate(capsys, str(ROOT_3D_ST), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                    f"paths.runs={tmp_path}")
    main(["figures", f"checkpoint={out[-1]}", f"paths.data={tiny_data_root}", f"out={tmp_path / 'fig'}", "samples=2"])
    pictures = [Path(p) for p in capsys.readouterr().out.split()]
    assert pictures and all(p.suffix == ".png" and p.is_file() for p in pictures)
    predictions = Path(out[-1]) / "predictions.parquet"
    frame = pd.read_parquet(predictions)
    frame.assign(col_prob=1 - frame["col_prob"]).to_parquet(predictions)     # never drawn as the evaluation's
    cli_fails(capsys, ["figures", f"checkpoint={out[-1]}", f"paths.data={tiny_data_root}", f"out={tmp_path / 'f2'}"],
              f"{predictions} has sha256", "it was changed after evaluation")


def test_views_the_dataset_lacks_are_refused(tiny_data_root: Path) -> None:
    """A model reading a view a dataset does not hold (a release with fewer cameras) names both sides."""
    import dataclasses

    from benchmark.errors import BenchmarkError
    from benchmark.eval.checkpoint import load_model
    from benchmark.eval.transfer import check_fits

    adapter, ckpt = load_model(ROOT_3D_ST)
    dataset = open_dataset(tiny_data_root / "synth_tiny")
    fewer = dataclasses.replace(dataset, meta={**dataset.meta, "views": ["head"]})
    with pytest.raises(BenchmarkError, match=r"reads view\(s\) pelvis, which dataset 'synth_tiny' lacks "
                                             r"\(it has head\)"):
        check_fits(dict(ckpt["model"]), int(ckpt["image_size"]), adapter, fewer, ROOT_3D_ST)


def test_a_damaged_record_beside_the_predictions_is_named(capsys, tiny_data_root: Path, tmp_path: Path) -> None:
    """The dataset is read from the record beside the predictions through the validated reader."""
    out = _evaluate(capsys, str(ROOT_3D_ST), "data=synth_tiny", "subset=all", f"paths.data={tiny_data_root}",
                    f"paths.runs={tmp_path}")
    record = Path(out[-1]) / "evaluation.json"
    damaged = json.loads(record.read_text())
    del damaged["subset"]
    record.write_text(json.dumps(damaged))
    cli_fails(capsys, ["score", out[-1], f"paths.data={tiny_data_root}"], f"{record}: missing field(s) subset")
