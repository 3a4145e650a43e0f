"""The research drivers under research/ (recipe, distill probe, budget curve): they refuse bad arguments
before any training starts and compute what their tables show; marked ``research``."""
import json
from pathlib import Path

import pytest

from tests.cli_helpers import load_script, script_refuses

pytestmark = pytest.mark.research

ROOT = Path(__file__).parents[2]


def _refused(script: str, *args: str) -> str:
    return script_refuses(ROOT / "research" / script, *args)


def _script(name: str):
    return load_script(ROOT / "research" / f"{name}.py")


def test_recipe_names_an_unknown_variant():
    assert "unknown variant 'final_nope'; valid: before, norm," in _refused("recipe.py", "final_nope")


def test_distill_probe_refuses_no_pretraining():
    assert "--pretrain-steps must be at least 1, got 0" in _refused("distill_probe.py", "--pretrain-steps", "0")


def test_recipe_refuses_a_model_key_without_a_value_and_names_its_runs_by_them():
    assert "--model-key 'map' is not KEY=VALUE (e.g. map=false, modality=depth)" in _refused(
        "recipe.py", "--model-key", "map", "cpu12")
    recipe = _script("recipe")
    overrides = recipe.overrides_for("cpu12", "copilot_4d_stv_full", None, ("map=false",))
    assert overrides[:3] == ["model=copilot_4d_stv_full", "model.map=false", "protocol=cpu"]


def test_budget_curve_names_an_unknown_model():
    assert "invalid choice: 'vit'" in _refused("budget_curve.py", "--model", "vit")


def test_budget_curve_scales_the_cpu_protocols_own_epochs(monkeypatch, tmp_path):
    """The 1x point is the shipped protocol's budget (it was a hard-coded 6 after the protocol moved on),
    and each point trains in a folder named by its epochs, so a changed budget never reuses another's."""
    from benchmark.conf import compose_option

    script = _script("budget_curve")
    cpu = compose_option("protocol", "cpu")
    assert script.protocol_epochs() == int(cpu["max_epochs"])
    assert script.windows_per_epoch(script.cpu_protocol()) == int(cpu["limit_train_batches"]) * int(cpu["batch_size"])
    calls = []
    monkeypatch.setattr(script, "cli", calls.append)
    script.run_point("time2col", 2, runs=tmp_path, base_runs=None, epochs=12, data="synth_scenes")
    assert "protocol.max_epochs=24" in calls[0] and f"paths.runs={tmp_path / '24ep'}" in calls[0]
    assert "data=synth_scenes" in calls[0]


def test_budget_curve_reads_a_published_1x_point_and_keeps_to_its_tier(tmp_path):
    """The board's published result is the 1x point (its protocol from the result's own settings); a
    2x run of the same tier joins its line, and a point of another tier is left out."""
    import json

    script = _script("budget_curve")
    protocol = {"loss_weights": {"col": 5.0}, "optimizer": {"lr": 1e-3}, "limit_train_batches": 100, "batch_size": 8}

    def record(tier: str, epochs: int, col: float) -> dict:
        metric = {"value": col, "ci_low": col - 0.01, "ci_high": col + 0.01}
        return {"data": {"name": tier}, "model": {"name": "time2col", "views": "root", "map": True, "modality": "rgb"},
                "metrics": {"col_acc": metric, "col_auroc": metric}, "training": {"epochs": epochs, "init": None},
                "timing": {"train_wall_s": 10.0 * epochs}, "settings": {"protocol": protocol}}

    published = tmp_path / "results"
    published.mkdir()
    (published / "time2col-root-rgb-map__unseen_scenes.json").write_text(json.dumps(record("synth_scenes", 12, 0.8)))
    (published / "time2col-root-rgb-map__unseen_motions.json").write_text(json.dumps(record("synth_scenes", 12, 0.1)))
    for tier, col in (("synth_scenes", 0.85), ("synth_small", 0.5)):
        run = tmp_path / "budget" / "24ep" / tier / "cpu" / "time2col-root-rgb-map-cpu-seed0" / "unseen_scenes"
        run.mkdir(parents=True)
        (run / "result.json").write_text(json.dumps(record(tier, 24, col)))
    found = script.points("synth_scenes", tmp_path / "budget", [], [published])
    assert [(p["windows"], p["col"]["value"]) for p in found] == [(9600, 0.8), (19200, 0.85)]
    assert {p["recipe"] for p in found} == {"col 5"} and {p["start"] for p in found} == {"random weights"}


def test_budget_curve_names_the_file_a_line_started_from():
    """The divided and the joint backbone share a recipe; their lines must not share a legend entry."""
    script = _script("budget_curve")
    assert script.line_label("4D full", "a.pyth (0123abcd)", None) == "4D full, from a.pyth (0123abcd)"
    assert (script.line_label("4D full", "a.pyth (0123abcd)", None)
            != script.line_label("4D full", "b.pyth (4567ef01)", None))
    assert script.line_label("Time2Col", "random weights", "col 5") == "Time2Col (col 5)"


def test_budget_curve_names_a_fine_tunes_lr_scale_so_its_points_are_another_line():
    """Two trainings that differ only in init_lr_scale are two lines (they collided as one point)."""
    script = _script("budget_curve")
    protocol = {"loss_weights": {"col": 5.0, "joint": 0.5}, "optimizer": {"lr": 1e-3, "init_lr_scale": 0.3}}
    assert script.recipe_of(protocol, pretrained=True) == "col 5, joint 0.5; backbone lr x 0.3"
    assert script.recipe_of(protocol, pretrained=False) == "col 5, joint 0.5"       # nothing loaded, nothing scaled
    assert script.recipe_of({**protocol, "optimizer": {"lr": 1e-3}}, pretrained=True) == "col 5, joint 0.5"


def test_budget_curve_names_a_recolouring_so_its_points_are_another_line():
    script = _script("budget_curve")
    protocol = {"loss_weights": {"col": 5.0}, "optimizer": {"lr": 1e-3}}
    assert script.recipe_of({**protocol, "augment": {"shuffle": 0.5, "color": 0.0}},
                            pretrained=False) == "col 5; augment shuffle 0.5"
    # off is no recolouring
    assert script.recipe_of({**protocol, "augment": {"color": 0.0}}, pretrained=False) == "col 5"


def test_recipe_refuses_a_variant_measured_with_another_shipped_backbone(tmp_path):
    import pytest

    from baselines.common import TransformerAdapter
    from benchmark.atomic import sha256_file

    recipe = _script("recipe")
    shipped = TransformerAdapter.SHIPPED_INIT
    have = sha256_file(shipped)[:8]
    assert have in (recipe.BACKBONE_3K, recipe.BACKBONE_12K)
    current, other = ("shipped12k", "shipped") if have == recipe.BACKBONE_12K else ("shipped", "shipped12k")
    recipe.check_backbone(current, shipped)
    recipe.check_backbone("final", tmp_path / "gone.pyth")  # from scratch: no backbone to check
    recipe.check_backbone(other, None)  # an adapter that ships no backbone (Time2Col) starts at random
    with pytest.raises(SystemExit, match=rf"variant '{other}' was measured with the shipped backbone "
                                         rf"{recipe.VARIANTS[other]['backbone']}, but .* is {have}"):
        recipe.check_backbone(other, shipped)
    with pytest.raises(SystemExit, match="is missing; check out a revision"):
        recipe.check_backbone(current, tmp_path / "gone.pyth")


def test_a_recipe_variant_keeps_its_backbone_after_its_adapter_ships_another():
    """3D ST and 4D full ship the joint backbone; a variant measured on them with the divided file
    starts from that file through model.init (the same tensors), and one whose file is gone is refused."""
    import pytest

    from baselines.common import SHIPPED_FILES

    recipe = _script("recipe")
    joint, divided = SHIPPED_FILES["joint"], SHIPPED_FILES["divided"]
    assert recipe.init_file("cpu12_lrs0.3", joint) == recipe.BACKBONE_FILES[recipe.BACKBONE_3K]
    assert Path(recipe.BACKBONE_FILES[recipe.BACKBONE_3K]).absolute() == divided
    assert recipe.init_file("cpu12_lrs0.3", divided) is None          # still its adapter's shipped file
    assert recipe.init_file("cpu12_lrs0.3", None) is None             # Time2Col ships none
    assert recipe.init_file("cpu12_lrs0.3_joint3k", divided) == recipe.JOINT_3K
    assert f"model.init={recipe.BACKBONE_FILES[recipe.BACKBONE_3K]}" in recipe.overrides_for(
        "cpu12_lrs0.3", "copilot_4d_stv_full", None)
    assert not any(o.startswith("model.init=")
                   for o in recipe.overrides_for("cpu12_lrs0.3", "copilot_4d_stv_div", None))
    recipe.check_backbone("cpu12_lrs0.3", joint)
    with pytest.raises(SystemExit, match=rf"variant 'shipped12k' was measured with the shipped backbone "
                                         rf"{recipe.BACKBONE_12K}, but {joint} is {recipe.BACKBONE_JOINT_3K}"):
        recipe.check_backbone("shipped12k", joint)


def test_recipe_checks_a_variants_own_init_file_and_says_how_to_make_it(tmp_path, monkeypatch):
    """A variant with an ``init`` file is checked against that file, not the adapter's shipped one."""
    import pytest

    from baselines.common import TransformerAdapter
    from benchmark.atomic import sha256_file

    recipe = _script("recipe")
    init = tmp_path / "joint.pyth"
    monkeypatch.setitem(recipe.INIT_FILES, str(init), "model=copilot_3d_st pretrain.steps=30")
    monkeypatch.setitem(recipe.VARIANTS, "joint_probe", {"init": str(init), "backbone": "0123abcd"})
    with pytest.raises(SystemExit, match=rf"variant 'joint_probe' was measured with the backbone 0123abcd, but "
                                         rf"{init} is missing; make it with copilot-bench pretrain "
                                         rf"model=copilot_3d_st pretrain.steps=30 out={init}"):
        recipe.check_backbone("joint_probe", TransformerAdapter.SHIPPED_INIT)
    init.write_bytes(b"weights")
    monkeypatch.setitem(recipe.VARIANTS, "joint_probe", {"init": str(init), "backbone": sha256_file(init)[:8]})
    recipe.check_backbone("joint_probe", TransformerAdapter.SHIPPED_INIT)
    assert f"model.init={init}" in recipe.overrides_for("joint_probe", "copilot_3d_st", "root")
    recipe.check_backbone("cpu12_lrs0.3_joint3k", None)     # the committed joint file is the one measured


def test_recipe_variants_spell_out_every_lever_the_protocol_sets():
    """A variant names the same training whatever protocol=cpu's defaults become (joint_pos is 2 there now)."""
    from hydra import compose, initialize_config_module

    recipe = _script("recipe")
    with initialize_config_module("benchmark.conf", version_base="1.3"):
        final = compose("config", overrides=recipe.overrides_for("final", "copilot_3d_st", "root"))
        joint = compose("config", overrides=recipe.overrides_for("shipped_jointpos2_joint0.5", "time2col", "root"))
    assert dict(final.protocol.loss_weights) == {"col": 5.0, "joint": 1.0, "map": 1.0, "joint_pos": 1.0}
    assert final.protocol.pretrained is False
    assert dict(joint.protocol.loss_weights) == {"col": 5.0, "joint": 0.5, "map": 1.0, "joint_pos": 2.0}
    # A variant at scale 1 drops the key protocol=cpu sets, so its resolved protocol is the one measured
    # before the lever existed.
    assert "init_lr_scale" not in final.protocol.optimizer and "init_lr_scale" not in joint.protocol.optimizer
    with initialize_config_module("benchmark.conf", version_base="1.3"):
        scaled = compose("config", overrides=recipe.overrides_for("cpu12_lrs0.3", "copilot_3d_st", "root"))
    assert scaled.protocol.optimizer.init_lr_scale == 0.3 and scaled.protocol.max_epochs == 12
    # Augmentation is absent unless a variant sets it, so earlier variants resolve as they did.
    assert "augment" not in scaled.protocol and "augment" not in final.protocol
    with initialize_config_module("benchmark.conf", version_base="1.3"):
        color = compose("config",
                        overrides=recipe.overrides_for("cpu12_lrs0.3_joint3k_color0.4", "copilot_3d_st", "root"))
        shuffle = compose("config",
                          overrides=recipe.overrides_for("cpu12_lrs0.3_joint3k_shuffle0.5", "time2col", "root"))
    assert dict(color.protocol.augment) == {"color": 0.4} and dict(shuffle.protocol.augment) == {"shuffle": 0.5}


def test_recipe_table_lists_every_committed_variant_and_skips_the_distill_probes_reports():
    folder = ROOT / "leaderboards/synth_small/cpu/recipe"
    lines = _script("recipe").table(folder).splitlines()
    variants = [f for f in folder.glob("*.json") if not f.name.startswith("distill_probe__")]
    assert len(lines) == 2 + len(variants) and any(f.name.startswith("distill_probe__") for f in folder.glob("*.json"))
    assert any("| copilot_3d_st | root | cpu12_lrs0.3_joint3k |" in line for line in lines)


def test_research_drivers_use_only_public_names_of_the_harness():
    """A driver under research/ is a user of the harness: it imports no underscored module or name."""
    import ast

    private = []
    for path in sorted((ROOT / "research").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in ("benchmark", "baselines"):
                parts = [*node.module.split("."), *(a.name for a in node.names)]
            elif isinstance(node, ast.Import):
                parts = [p for a in node.names if a.name.split(".")[0] in ("benchmark", "baselines")
                         for p in a.name.split(".")]
            else:
                continue
            private += [f"{path.name}:{node.lineno} {p}" for p in parts if p.startswith("_")]
    assert sorted((ROOT / "research").glob("*.py")) and not private, private


def test_recipe_variants_name_their_tier_and_a_seed_names_its_own_training():
    """A variant trains on the tier it names whatever the config's default tier is (synth_small for
    the variants measured before synth_scenes existed), and its summary goes beside that tier's board;
    another seed is another folder, seed 0 keeping the name the variant was measured with."""
    recipe = _script("recipe")
    assert "data=synth_small" in recipe.overrides_for("cpu12_lrs0.3_joint3k", "copilot_3d_st", "root")
    scenes = recipe.overrides_for("scenes", "copilot_3d_st", "root")
    assert "data=synth_scenes" in scenes and f"model.init={recipe.SCENES_JOINT}" in scenes
    assert recipe.summaries_folder("scenes") == Path("leaderboards/synth_scenes/cpu/recipe")
    assert recipe.summaries_folder("final") == Path("leaderboards/synth_small/cpu/recipe")
    assert recipe.run_tag("scenes", model="copilot_3d_st", views="root") == "copilot_3d_st-root__scenes"
    assert recipe.run_tag("scenes", model="copilot_3d_st", views="root", seed=2) == "copilot_3d_st-root__scenes__seed2"
    recipe.check_backbone("scenes", None)  # the committed synth_scenes backbone is the one it names


def test_recipe_table_shows_each_seed_and_the_selection_criterion(tmp_path):
    recipe = _script("recipe")
    convergence = {"monitor": "val/col", "best_epoch": 10, "best_value": 0.377, "best_col_auroc": 0.866,
                   "best_col_acc": 0.804, "best_f1@4": 0.5, "still_improving": True}
    (tmp_path / "a.json").write_text(json.dumps({"variant": "scenes", "model": "copilot_3d_st", "views": "root",
                                                 "seed": 2, "convergence": convergence, "train_wall_s": 103}))
    row = recipe.table(tmp_path).splitlines()[2]
    assert row == "| copilot_3d_st | root | scenes | 2 | 10 | 0.377 | 0.866 | 80.4 | 50.0 | True | 103 |"
