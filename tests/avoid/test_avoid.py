"""The closed-loop avoid experiment: replay fidelity, side choice, references, outputs, error paths."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from omegaconf import OmegaConf

from benchmark.atomic import sha256_file
from benchmark.avoid.controller import (
    ModelController,
    NoController,
    OracleController,
    check_model_for_avoid,
    heatmap_turn_sign,
    turn_sign,
)
from benchmark.avoid.experiment import SequenceOutcome, _sequence_seed, drive, run_avoidance, summarize
from benchmark.avoid.replay import SceneReplay, ViewRenderer, check_replay, parse_sequence_id, synth_config
from benchmark.constants import HORIZON, WINDOW
from benchmark.contract import AdapterOutput
from benchmark.data.format import open_dataset
from benchmark.errors import BenchmarkError
from benchmark.metrics.bootstrap import replicate_weights

IMAGE = 64
MODEL_CFG = {"name": "copilot_3d_st", "views": "root", "modality": "rgb", "size": "tiny", "options": {}}


@pytest.fixture(scope="module")
def tiny(tiny_data_root: Path):
    return open_dataset(tiny_data_root / "synth_tiny")


def _stored_collision(ds, sid: str) -> int | None:
    value = ds.sequences.set_index("sequence_id").at[sid, "collision_step"]
    return None if pd.isna(value) else int(value)


def _replay_sample(ds) -> list[str]:
    """The first colliding and the first non-colliding (steered) sequence, and one of another scene."""
    seqs = ds.sequences.sort_values("sequence_id")
    hit = seqs["collision_step"].notna()
    picks = [*seqs.loc[hit, "sequence_id"].head(1), *seqs.loc[~hit, "sequence_id"].head(1)]
    other = seqs.loc[~seqs["scene_id"].isin([p.rsplit("_seq_", 1)[0] for p in picks]), "sequence_id"]
    return [*picks, *other.head(1)]


# ----------------------------------------------------------------------------- replay fidelity

def test_replay_without_controller_reproduces_stored_path_and_collision(tiny):
    config = synth_config(tiny.meta)
    for sid in _replay_sample(tiny):
        key = parse_sequence_id(sid)
        stored = tiny.sequence_arrays(sid)
        with SceneReplay(config, key.scene_index) as scene:
            start = scene.start(key.sequence_index)
            rollout = start.rollout
            step, turns, _ = drive(start, NoController(), limit=len(stored["trans"]))
        assert step == _stored_collision(tiny, sid) and turns == 0
        np.testing.assert_allclose(np.asarray(rollout.pelvis), stored["trans"], atol=1e-4)
        check_replay(sid, rollout, replay_collision=step, stored_collision=_stored_collision(tiny, sid),
                     stored_trans=stored["trans"])
        with pytest.raises(BenchmarkError, match=f"replay of {sid} does not reproduce the dataset"):
            check_replay(sid, rollout, replay_collision=step, stored_collision=_stored_collision(tiny, sid),
                         stored_trans=stored["trans"] + 0.01)
        wrong = None if step is not None else 40
        with pytest.raises(BenchmarkError, match=f"collision step {wrong} vs stored {step}"):
            check_replay(sid, rollout, replay_collision=wrong, stored_collision=step, stored_trans=stored["trans"])


def test_positive_heading_change_turns_left_and_image_left_is_body_left(tiny):
    """The sign convention the controller relies on, checked in the simulator itself."""
    from benchmark.sim.cameras import project_points

    config = synth_config(tiny.meta)
    key = parse_sequence_id(tiny.sequences["sequence_id"].iloc[0])
    with SceneReplay(config, key.scene_index) as scene:
        straight, turned = scene.start(key.sequence_index).rollout, scene.start(key.sequence_index).rollout
        for r, delta in ((straight, 0.0), (turned, 0.3)):
            r.step()
            r.step(heading_delta_rad=delta)
    yaw = straight.yaw[-1]
    left = np.array([-np.sin(yaw), np.cos(yaw)])
    assert turned.yaw[-1] > straight.yaw[-1]
    assert float((turned.pelvis[-1] - straight.pelvis[-1])[:2] @ left) > 0
    pos, xmat = straight.cam_pos[-1][0], straight.cam_xmat[-1][0]       # root (pelvis) camera
    ahead = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    point = pos + 2.0 * ahead + 0.5 * np.append(left, 0.0)
    px, depth = project_points(point[None], pos, xmat, fov_deg=config.fov_deg, size=IMAGE)
    assert depth[0] > 0 and px[0, 1] < IMAGE // 2


def test_view_renderer_matches_the_scene_renderer(tiny):
    config = synth_config(tiny.meta)
    key = parse_sequence_id(tiny.sequences["sequence_id"].iloc[0])
    with SceneReplay(config, key.scene_index) as scene:
        rollout = scene.start(key.sequence_index).rollout
        for _ in range(3):
            rollout.step()
        rgb, depth = rollout.render(2)
        cases = ((["pelvis", "left_knee"], "rgb", rgb[[0, 4]]), (["head"], "depth", depth[[1]]))
        for views, modality, expected in cases:
            renderer = ViewRenderer(scene.sim, views, modality)
            np.testing.assert_array_equal(renderer(rollout, 2), expected)
            renderer.close()


def test_replay_errors(tiny):
    with pytest.raises(BenchmarkError, match="'kitchen_01' is not a generated copilot-synth id"):
        parse_sequence_id("kitchen_01")
    with pytest.raises(BenchmarkError, match="has no copilot-synth generator config"):
        synth_config({"name": "official"})
    config = synth_config(tiny.meta)
    with SceneReplay(config, 0) as scene, pytest.raises(BenchmarkError, match="unknown sequence 'scene_0000_seq_099'"):
        scene.start(99)
    with pytest.raises(BenchmarkError, match="scene 0 of 'synth_tiny' has no sequences to replay"):
        SceneReplay(dataclasses.replace(config, sequences_per_scene=0), 0)


# ----------------------------------------------------------------------------- controllers

def test_turn_sign_turns_away_from_heavier_side():
    heat = np.zeros((8, 8))
    heat[2:5, 0:3] = 1.0                      # mass on the left half -> turn right (negative)
    assert heatmap_turn_sign(heat) == -1.0
    assert heatmap_turn_sign(heat[:, ::-1]) == 1.0          # mirrored: mass on the right -> turn left
    assert turn_sign(0.5, 0.5) == 1.0                       # tie turns left (documented)


class _FakeRollout:
    """What ModelController reads: the step count (frames come from ``_black``)."""

    def __init__(self, steps: int) -> None:
        self.num_steps = steps
        self.rendered: list[int] = []


def _black(rollout: _FakeRollout, step: int) -> np.ndarray:
    rollout.rendered.append(step)
    return np.zeros((1, IMAGE, IMAGE, 3), np.uint8)


class _FixedAdapter(torch.nn.Module):
    """Predicts a fixed collision probability and a map with all mass in one column range."""

    views, modality, predicts_map = ("pelvis",), "rgb", True

    def __init__(self, col_logit: float, columns: slice) -> None:
        super().__init__()
        self.col_logit, self.columns = col_logit, columns
        self.inputs: list[torch.Tensor] = []

    def forward(self, frames: torch.Tensor) -> AdapterOutput:
        self.inputs.append(frames)
        maps = torch.full((1, 1, 5, IMAGE, IMAGE), -20.0)
        maps[..., -1, :, self.columns] = 5.0
        return AdapterOutput(col_logit=torch.tensor([self.col_logit]), joint_logits=torch.zeros(1, 10),
                             map_logits=maps)


def test_model_controller_gates_and_turns_away_from_predicted_side():
    delta = np.deg2rad(5)
    left = _FixedAdapter(3.0, slice(0, 10))
    rollout = _FakeRollout(WINDOW)
    controller = ModelController(left, frames=_black, delta_rad=delta, threshold=0.5)
    assert controller.turn(rollout) == pytest.approx(-delta)
    assert rollout.rendered == [6, 11, 17, 23, 29]            # CONTROL_FRAMES of the window ending now
    assert tuple(left.inputs[0].shape) == (1, 1, 5, 3, IMAGE, IMAGE)
    right = _FixedAdapter(3.0, slice(IMAGE - 10, IMAGE))
    controller = ModelController(right, frames=_black, delta_rad=delta, threshold=0.5)
    assert controller.turn(_FakeRollout(40)) == pytest.approx(delta)
    quiet = _FixedAdapter(-3.0, slice(0, 10))                 # p = 0.047 < threshold: no turn
    assert ModelController(quiet, frames=_black, delta_rad=delta, threshold=0.5).turn(_FakeRollout(40)) == 0.0
    early = ModelController(left, frames=_black, delta_rad=delta, threshold=0.5)
    assert early.turn(_FakeRollout(WINDOW - 1)) == 0.0          # before the first full window


@pytest.mark.parametrize(("side", "second"), [("each_step", 1.0), ("hold", -1.0)])
def test_model_controller_side_rule(side, second):
    """``each_step`` follows the map at every step; ``hold`` keeps the side the gate opened with until it
    closes, and picks anew when it opens again."""
    adapter = _FixedAdapter(3.0, slice(0, 10))                 # mass on the left: turn right
    controller = ModelController(adapter, frames=_black, delta_rad=1.0, threshold=0.5, side=side)
    rollout = _FakeRollout(WINDOW)
    assert controller.turn(rollout) == -1.0
    adapter.columns = slice(IMAGE - 10, IMAGE)                 # the map now points the other way
    rollout.num_steps += 1
    assert controller.turn(rollout) == second
    adapter.col_logit = -3.0                                   # the gate closes ...
    rollout.num_steps += 1
    assert controller.turn(rollout) == 0.0
    adapter.col_logit = 3.0                                    # ... and opens on the new side
    rollout.num_steps += 1
    assert controller.turn(rollout) == 1.0


def test_coin_side_rule_ignores_the_map_and_holds_a_seeded_side():
    """``coin`` is ``hold`` with the map's side replaced by a seeded coin: the same seed gives the same sides,
    the side is kept while the gate stays open, and both sides come up over the gate's openings."""

    def openings(seed: int, columns: slice) -> list[float]:
        adapter = _FixedAdapter(3.0, columns)
        controller = ModelController(adapter, frames=_black, delta_rad=1.0, threshold=0.5, side="coin",
                                     coin_seed=seed)
        rollout, sides = _FakeRollout(WINDOW), []
        for _ in range(40):
            adapter.col_logit = 3.0
            first = controller.turn(rollout)
            rollout.num_steps += 1
            assert controller.turn(rollout) == first               # held while the gate stays open
            adapter.col_logit = -3.0
            rollout.num_steps += 1
            assert controller.turn(rollout) == 0.0
            rollout.num_steps += 1
            sides.append(first)
        return sides

    left_map = openings(7, slice(0, 10))
    assert left_map == openings(7, slice(IMAGE - 10, IMAGE))        # the map does not matter
    assert left_map != openings(8, slice(0, 10))
    assert set(left_map) == {-1.0, 1.0}


def test_coin_sides_depend_on_the_sequence_not_on_the_others_replayed():
    assert _sequence_seed(3, "s0001_q0002") == _sequence_seed(3, "s0001_q0002")
    assert len({_sequence_seed(s, q) for s in (0, 1) for q in ("s0001_q0002", "s0001_q0003")}) == 4


def test_model_controller_names_an_unknown_side_rule():
    with pytest.raises(BenchmarkError, match="^unknown avoid.side 'sticky'.*coin, each_step, hold"):
        ModelController(_FixedAdapter(3.0, slice(0, 10)), frames=_black, delta_rad=1.0, threshold=0.5,
                        side="sticky")


class _Unfit(_FixedAdapter):
    """A col logit of NaN, or maps of the wrong size: what ``call_adapter`` must stop at every step."""

    def __init__(self, *, col_logit: float = 3.0, map_size: int = IMAGE) -> None:
        super().__init__(col_logit, slice(0, 10))
        self.map_size = map_size

    def forward(self, frames: torch.Tensor) -> AdapterOutput:
        out = super().forward(frames)
        return AdapterOutput(col_logit=out.col_logit, joint_logits=out.joint_logits,
                             map_logits=out.map_logits[..., : self.map_size, : self.map_size])


@pytest.mark.parametrize(("adapter", "message"), [
    (_Unfit(col_logit=float("nan")), r"col_logit contains non-finite values \(NaN or inf\)"),
    (_Unfit(map_size=IMAGE // 2), rf"map_logits has shape \[1, 1, 5, {IMAGE // 2}, {IMAGE // 2}\], "
                                  rf"expected \[1, 1, 5, {IMAGE}, {IMAGE}\]"),
])
def test_model_controller_checks_every_output(adapter, message):
    controller = ModelController(adapter, frames=_black, delta_rad=0.1, threshold=0.5)
    with pytest.raises(BenchmarkError, match=f"^adapter '_Unfit': {message}$"):
        controller.turn(_FakeRollout(WINDOW))


def test_model_controller_keeps_the_peak_probability():
    controller = ModelController(_FixedAdapter(3.0, slice(0, 10)), frames=_black, delta_rad=0.1, threshold=0.5)
    controller.turn(_FakeRollout(WINDOW - 1))                 # no full window yet: nothing predicted
    assert controller.peak_probability is None
    controller.turn(_FakeRollout(WINDOW))
    controller.adapter.col_logit = -3.0                        # a lower prediction does not lower the peak
    controller.turn(_FakeRollout(WINDOW + 1))
    assert controller.peak_probability == pytest.approx(float(torch.sigmoid(torch.tensor(3.0))))


@pytest.mark.parametrize("modality", ["rgb", "depth"])
def test_model_controller_input_equals_the_training_loader(tiny, matching_split, modality):
    """A rendered step reaches the model exactly as the loader hands the stored frame to training."""
    from benchmark.constants import CONTROL_FRAMES, VIEWS
    from benchmark.data.format import DEPTH_SCALE
    from benchmark.data.loader import WindowDataset

    data = WindowDataset(tiny, matching_split, "train", views=["pelvis"], modality=modality)
    row = data._rows[0]
    stored = tiny.rgb if modality == "rgb" else tiny.depth
    frames = np.asarray(stored[row, [VIEWS.index("pelvis")]])           # [1, T, H, W(, 3)] as the loader reads
    if modality == "depth":
        # the renderer gives float metres, off the stored millimetres by under half a millimetre
        frames = frames.astype(np.float32) / np.float32(DEPTH_SCALE) + np.float32(0.0003)
    adapter = _FixedAdapter(3.0, slice(0, 10))
    adapter.modality = modality
    controller = ModelController(adapter, frames=lambda rollout, step: frames[:, CONTROL_FRAMES.index(step)],
                                 delta_rad=0.1, threshold=0.5)
    controller.turn(_FakeRollout(WINDOW))                      # the first window: steps CONTROL_FRAMES
    assert torch.equal(adapter.inputs[0][0], data.frames(0))


def test_model_controller_renders_each_step_once():
    controller = ModelController(_FixedAdapter(3.0, slice(0, 10)), frames=_black, delta_rad=0.1, threshold=0.5)
    rollout = _FakeRollout(WINDOW)
    for _ in range(3):
        controller.turn(rollout)
        rollout.num_steps += 1
    assert sorted(rollout.rendered) == sorted(set(rollout.rendered))


def test_oracle_turns_away_from_stored_contact_only_before_the_true_collision():
    class Pose:
        num_steps = 50
        yaw = [0.0]                          # heading +x
        pelvis = [np.array([0.0, 0.0, 1.0])]

    on_left = np.array([[1.0, 0.4, 1.0], [1.0, 0.6, 1.0]])
    oracle = OracleController(delta_rad=0.1, collision_step=60, contact_points=on_left)
    assert oracle.turn(Pose()) == pytest.approx(-0.1)                    # contact on the left: turn right
    assert OracleController(delta_rad=0.1, collision_step=60, contact_points=on_left * [1, -1, 1]).turn(Pose()) \
        == pytest.approx(0.1)
    assert OracleController(delta_rad=0.1, collision_step=49 + HORIZON + 1, contact_points=on_left).turn(Pose()) == 0
    assert OracleController(delta_rad=0.1, collision_step=None, contact_points=on_left).turn(Pose()) == 0


def test_model_checks():
    nomap = _FixedAdapter(0.0, slice(0, 1))
    nomap.predicts_map = False
    with pytest.raises(BenchmarkError, match="model 'x' predicts no collision maps \\(map=false\\); avoid needs map"):
        check_model_for_avoid(nomap, "x")
    other = _FixedAdapter(0.0, slice(0, 1))
    other.views = ("head",)
    with pytest.raises(BenchmarkError, match="reads views head; avoid needs the root view 'pelvis'"):
        check_model_for_avoid(other, "x")


# ----------------------------------------------------------------------------- experiment

def _outcome(sid: str, original: int | None, collided: int | None, turns: int) -> SequenceOutcome:
    return SequenceOutcome(sequence_id=sid, policy="model", original_collision_step=original, collision_step=collided,
                           steps=10, interventions=turns, path=np.zeros((10, 2)), collision_xy=np.zeros((0, 2)))


def test_summary_counts_and_intervals():
    outcomes = [_outcome("a", 40, None, 5), _outcome("b", 40, 41, 1), _outcome("c", 50, None, 3),
                _outcome("d", None, None, 2), _outcome("e", None, None, 0), _outcome("f", None, 70, 4)]
    weights = list(replicate_weights(len(outcomes), n_boot=200, seed=0))
    s = summarize("model", outcomes, weights)
    assert (s.avoided.count, s.avoided.total, s.avoided.value) == (2, 3, pytest.approx(2 / 3))
    assert (s.false_intervention.count, s.false_intervention.total) == (2, 3)
    assert s.induced_collisions == 1
    assert s.mean_interventions_colliding == pytest.approx(3.0)
    assert s.mean_interventions_non_colliding == pytest.approx(2.0)
    assert 0.0 <= s.avoided.ci_low <= s.avoided.value <= s.avoided.ci_high <= 1.0
    empty = summarize("model", outcomes[:3], weights=list(replicate_weights(3, n_boot=10, seed=0)))
    assert empty.false_intervention.value is None and empty.mean_interventions_non_colliding is None


def test_oracle_avoids_some_collisions_and_none_avoids_none(tiny):
    ids = sorted(tiny.sequences["sequence_id"])
    result = run_avoidance(None, tiny, ids, policies=("none", "oracle"), n_boot=100, progress=False)
    none, oracle = result.summaries["none"], result.summaries["oracle"]
    colliding = int(tiny.sequences["collision_step"].notna().sum())
    assert none.avoided.total == colliding > 0 and none.avoided.count == 0
    assert oracle.avoided.count >= 1
    assert oracle.false_intervention.count == 0
    for o in result.outcomes["oracle"]:
        if o.originally_colliding:            # turns only with the newest step t in [WINDOW - 1, c - 1]
            assert o.interventions <= o.original_collision_step - (WINDOW - 1)
        if o.avoided:
            assert o.steps == o.original_collision_step + 1 + HORIZON


def test_model_policy_in_the_simulator_counts_false_interventions(tiny):
    """A model that always predicts a collision on the left turns right at every step of a free walk."""
    free = tiny.sequences.loc[tiny.sequences["collision_step"].isna()].sort_values("num_steps")
    if free.empty:
        pytest.skip("this synth_tiny has no collision-free sequence")
    sid = free["sequence_id"].iloc[0]
    result = run_avoidance(_FixedAdapter(3.0, slice(0, 10)), tiny, [sid], policies=("none", "model"), n_boot=20,
                           progress=False)
    model = result.outcomes["model"][0]
    assert model.interventions == model.steps - WINDOW and model.peak_probability == pytest.approx(0.9526, abs=1e-4)
    assert result.summaries["model"].false_intervention.count == 1
    assert result.summaries["none"].false_intervention.count == 0
    original = result.outcomes["none"][0].path
    np.testing.assert_allclose(model.path[:WINDOW], original[:WINDOW])      # the first turn moves step 30
    assert np.abs(model.path[WINDOW + 5] - original[WINDOW + 5]).max() > 1e-3


def test_run_avoidance_errors(tiny):
    ids = [tiny.sequences["sequence_id"].iloc[0]]
    with pytest.raises(BenchmarkError, match="unknown avoid policy 'orcale'.*oracle"):
        run_avoidance(None, tiny, ids, policies=("orcale",))
    with pytest.raises(BenchmarkError, match="avoid.delta_deg must be > 0, got 0"):
        run_avoidance(None, tiny, ids, delta_deg=0)
    with pytest.raises(BenchmarkError, match="avoid.threshold must be in \\(0, 1\\], got 1.5"):
        run_avoidance(None, tiny, ids, threshold=1.5)
    with pytest.raises(BenchmarkError, match="no sequences to replay"):
        run_avoidance(None, tiny, [])
    with pytest.raises(BenchmarkError, match="the model policy needs an adapter"):
        run_avoidance(None, tiny, ids)
    with pytest.raises(BenchmarkError, match="unknown sequence 'scene_0000_seq_077'"):
        run_avoidance(None, tiny, ["scene_0000_seq_077"], policies=("none",))
    with pytest.raises(BenchmarkError, match="unknown avoid.side 'keep'.*coin, each_step, hold"):
        run_avoidance(None, tiny, ids, side="keep")
    with pytest.raises(BenchmarkError, match="unknown bootstrap unit 'room'. Valid: scene, sequence"):
        run_avoidance(None, tiny, ids, unit="room")


def test_run_avoidance_resamples_scenes_when_asked(tiny, monkeypatch):
    """``unit="scene"`` hands the bootstrap each sequence's scene, in the order the outcomes are kept."""
    from benchmark.avoid import experiment

    seen = []
    real = experiment.replicate_weights

    def spy(n, *, n_boot, seed, clusters=None):
        seen.append(clusters)
        return real(n, n_boot=n_boot, seed=seed, clusters=clusters)

    monkeypatch.setattr(experiment, "replicate_weights", spy)
    ids = sorted(tiny.sequences["sequence_id"], reverse=True)[:3]
    result = run_avoidance(None, tiny, ids, policies=("none",), n_boot=10, unit="scene", progress=False)
    assert result.bootstrap_unit == "scene"
    assert seen[0].tolist() == [parse_sequence_id(s).scene_index for s in ids]
    run_avoidance(None, tiny, ids, policies=("none",), n_boot=10, progress=False)
    assert seen[1] is None                          # sequences, by default


# ----------------------------------------------------------------------------- command and outputs

def _checkpoint(folder: Path, *, map: bool = True) -> Path:
    from benchmark.eval.checkpoint import save_model
    from benchmark.registry import build_adapter

    torch.manual_seed(0)
    adapter = build_adapter("copilot_3d_st", views="root", map=map, image_size=IMAGE, size="tiny")
    save_model(folder / "model.pt", adapter=adapter, model_cfg={**MODEL_CFG, "map": map}, image_size=IMAGE, meta={})
    return folder


def _cfg(root: Path, checkpoint: Path, out: Path, *, split: str = "unseen_scenes", model: str = "copilot_3d_st",
         **avoid) -> object:
    return OmegaConf.create({
        "checkpoint": str(checkpoint), "split": {"name": split}, "data": {"name": "synth_tiny"},
        "paths": {"data": str(root)}, "seed": 0, "out": str(out), "model": {"name": model}, "workers": 1,
        "bootstrap": {"replicates": 50, "seed": 0}, "avoid": avoid})


@pytest.fixture()
def matching_split(tiny, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A split of the session's freshly generated synth_tiny (the committed one may predate the simulator)."""
    from benchmark.data import splits

    folder = tmp_path / "splits"
    folder.mkdir()
    splits.write_split(tiny, folder=folder)
    monkeypatch.setattr(splits, "_splits_dir", lambda: folder)
    return splits.load_split("synth_tiny")


def test_avoid_command_writes_result_figures_and_table(tiny, tiny_data_root, matching_split, tmp_path, capsys):
    from benchmark.avoid.command import avoid_command
    from benchmark.avoid.report import avoidance_table

    out = tmp_path / "out"
    path = avoid_command(_cfg(tiny_data_root, _checkpoint(tmp_path / "run"), out, max_sequences=1, figures=1))
    r = json.loads(path.read_text())
    assert r["split"] == {"name": "unseen_scenes", "subset": "test_unseen_scenes", "file": "synth_tiny.sim2.v1.json",
                          "sha256": matching_split.sha256}
    assert r["model"]["name"] == "copilot_3d_st" and r["settings"] == {"delta_deg": 5.0, "threshold": 0.5,
                                                                         "side": "each_step"}
    assert r["counts"]["sequences"] == 1 and set(r["policies"]) == {"none", "oracle", "model"}
    assert r["policies"]["none"]["avoided"]["count"] == 0
    assert r["data"]["labels_hash"] == tiny.labels_sha256
    assert r["checkpoint_sha256"] == sha256_file(Path(r["checkpoint"]))   # which weights, not only where
    assert r["seeds"]["bootstrap_unit"] == "sequence"
    assert [(out / f).is_file() for f in r["figures"]] == [True]
    assert "avoid copilot_3d_st on unseen_scenes: 1 sequences" in capsys.readouterr().out
    table = avoidance_table([path])
    assert "| copilot_3d_st (root, rgb) | unseen_scenes | 5 | 0.5 | each_step | 1 |" in table
    assert table.rstrip().endswith("| 29 |")
    with pytest.raises(BenchmarkError, match="refusing to overwrite finished file .*avoidance.json"):
        avoid_command(_cfg(tiny_data_root, tmp_path / "run", out, max_sequences=1))


def test_avoid_on_val_goes_beside_the_run_and_is_labelled_val(tiny, tiny_data_root, matching_split, tmp_path):
    """``avoid.subset=val`` replays val sequences (where δ and the threshold may be chosen), writes to
    ``<run>/val/`` by default and shows as ``val`` in the avoidance table, never as a test split."""
    from benchmark.avoid.command import avoid_command
    from benchmark.avoid.report import avoidance_table

    run = _checkpoint(tmp_path / "run")
    path = avoid_command(_cfg(tiny_data_root, run, "", subset="val", max_sequences=1, figures=0))
    assert path == run / "val" / "avoidance.json"
    r = json.loads(path.read_text())
    assert r["split"]["subset"] == "val" and r["split"]["name"] == "unseen_scenes"
    assert r["counts"]["sequences"] == 1
    assert "| copilot_3d_st (root, rgb) | val | 5 | 0.5 | each_step | 1 |" in avoidance_table([path])
    assert avoidance_table([path]).rstrip().endswith("| — |")      # the paper reports no val number
    held = avoid_command(OmegaConf.merge(_cfg(tiny_data_root, run, "", subset="val", side="hold", max_sequences=1,
                                              figures=0), {"bootstrap": {"unit": "scene"}}))
    assert held == run / "val.side-hold" / "avoidance.json"          # beside the paper's controls, not over them
    assert json.loads(held.read_text())["seeds"]["bootstrap_unit"] == "scene"
    assert "| copilot_3d_st (root, rgb) | val | 5 | 0.5 | hold | 1 |" in avoidance_table([held])


def test_result_folder_names_the_controls_that_differ_from_the_papers():
    from benchmark.avoid.command import AvoidSettings, result_folder

    assert result_folder("unseen_scenes", AvoidSettings(max_sequences=3, figures=0)) == "unseen_scenes"
    assert result_folder("val", AvoidSettings(side="hold", threshold=0.3)) == "val.threshold-0.3.side-hold"
    assert result_folder("unseen_motions", AvoidSettings(delta_deg=10.0)) == "unseen_motions.delta-10"


def test_avoid_command_errors(tmp_path):
    from benchmark.avoid.command import avoid_command

    run = _checkpoint(tmp_path / "run")
    root, out = tmp_path / "data", tmp_path / "out"
    with pytest.raises(BenchmarkError, match="unknown split 'unseen_motion'.*unseen_motions"):
        avoid_command(_cfg(root, run, out, split="unseen_motion"))
    with pytest.raises(BenchmarkError, match="holds adapter 'copilot_3d_st' but model='time2col' was given"):
        avoid_command(_cfg(root, run, out, model="time2col"))
    with pytest.raises(BenchmarkError, match="predicts no collision maps \\(map=false\\); avoid needs map=true"):
        avoid_command(_cfg(root, _checkpoint(tmp_path / "nomap", map=False), out))
    with pytest.raises(BenchmarkError, match="no checkpoint at"):
        avoid_command(_cfg(root, tmp_path / "missing", out))
    with pytest.raises(BenchmarkError, match="avoid needs checkpoint="):
        avoid_command(OmegaConf.merge(_cfg(root, run, out), {"checkpoint": None}))
    with pytest.raises(BenchmarkError, match="unknown avoid setting 'delta'.*delta_deg"):
        avoid_command(_cfg(root, run, out, delta=3))
    with pytest.raises(BenchmarkError, match="avoid.max_sequences must be >= 1 or null, got 0"):
        avoid_command(_cfg(root, run, out, max_sequences=0))
    with pytest.raises(BenchmarkError, match="avoid.figures must be >= 0, got -1"):
        avoid_command(_cfg(root, run, out, figures=-1))
    with pytest.raises(BenchmarkError, match="avoid.threshold must be in \\(0, 1\\], got 0"):
        avoid_command(_cfg(root, run, out, threshold=0))
    with pytest.raises(BenchmarkError, match="unknown avoid.subset 'train'.*test, val"):
        avoid_command(_cfg(root, run, out, subset="train"))
    with pytest.raises(BenchmarkError, match="unknown avoid.side 'keep'.*coin, each_step, hold"):
        avoid_command(_cfg(root, run, out, side="keep"))


def test_checkpoint_must_match_dataset_and_split(tiny, matching_split):
    from benchmark.avoid.command import check_checkpoint_data

    ckpt = {"image_size": IMAGE, "meta": {"identity": {"dataset": "synth_tiny", "labels_sha256": tiny.labels_sha256,
                                                         "split_sha256": matching_split.sha256}}}
    check_checkpoint_data(ckpt, dataset=tiny, split=matching_split, path=Path("m.pt"))
    with pytest.raises(BenchmarkError, match="trained at image size 32, dataset 'synth_tiny' has 64"):
        check_checkpoint_data({**ckpt, "image_size": 32}, dataset=tiny, split=matching_split, path=Path("m.pt"))
    other = {**ckpt, "meta": {"identity": {**ckpt["meta"]["identity"], "split_sha256": "f" * 64}}}
    with pytest.raises(BenchmarkError, match="trained on dataset 'synth_tiny' .*split sha256 ffffffffffff"):
        check_checkpoint_data(other, dataset=tiny, split=matching_split, path=Path("m.pt"))


def test_select_sequences_is_seeded_and_sorted():
    from benchmark.avoid.command import select_sequences

    ids = [f"scene_{i:04d}_seq_000" for i in range(10)]
    picked = select_sequences(ids, 4, seed=1)
    assert picked == sorted(picked) and len(set(picked)) == 4 and picked == select_sequences(ids[::-1], 4, seed=1)
    assert select_sequences(ids[::-1], None, seed=1) == ids


def test_avoidance_table_rejects_other_files(tmp_path):
    from benchmark.avoid.report import avoidance_table

    (tmp_path / "result.json").write_text(json.dumps({"schema_version": 3}))
    with pytest.raises(BenchmarkError, match=r"result.json is not an avoidance result \(schema version 3; "
                                             r"readable: \[1, 2\]\)"):
        avoidance_table([tmp_path / "result.json"])


def test_avoidance_table_reads_a_version_1_record_as_the_each_step_rule(tmp_path):
    """Records written before ``avoid.side`` and ``bootstrap.unit`` reached avoid (the committed synth_small
    ones) read their side at every step and resampled sequences, the only rule and unit there were."""
    from benchmark.avoid.report import avoidance_table

    rate = {"value": 0.5, "ci_low": 0.0, "ci_high": 1.0, "count": 1, "total": 2}
    old = {"schema_version": 1, "model": {"name": "time2col", "views": "root", "modality": "rgb"},
           "checkpoint": "x/model.pt", "split": {"name": "unseen_scenes", "subset": "test_unseen_scenes"},
           "settings": {"delta_deg": 5.0, "threshold": 0.5}, "counts": {"sequences": 2},
           "policies": {p: {"avoided": rate, "false_intervention": rate} for p in ("none", "oracle", "model")}}
    held = {**old, "schema_version": 2, "settings": {**old["settings"], "side": "hold"},
            "seeds": {"bootstrap_unit": "scene"}}
    for name, record in (("old.json", old), ("held.json", held)):
        (tmp_path / name).write_text(json.dumps(record))
    rows = avoidance_table([tmp_path / "held.json", tmp_path / "old.json"]).splitlines()[2:]
    assert [r.split(" | ")[4] for r in rows] == ["each_step", "hold"]
    assert [r.split(" | ")[6] for r in rows] == ["sequences", "scenes"]


def _replays(folder: Path, name: str, avoided: dict[str, bool | None], *, unit: str = "scene") -> Path:
    """An avoidance record whose model policy avoided (True), hit (False) or met no collision (None)."""
    rate = {"value": 0.5, "ci_low": 0.0, "ci_high": 1.0, "count": 1, "total": 2}
    sequences = [{"sequence_id": sid, "original_collision_step": None if hit is None else 40,
                  "model": {"collision_step": None if hit is None or hit else 41}} for sid, hit in avoided.items()]
    record = {"schema_version": 2, "model": {"name": "time2col", "views": "root", "modality": "rgb"},
              "checkpoint": "x/model.pt", "split": {"name": "unseen_scenes", "subset": "test_unseen_scenes"},
              "settings": {"delta_deg": 5.0, "threshold": 0.5, "side": "each_step"}, "counts": {"sequences": 2},
              "seeds": {"bootstrap_unit": unit}, "sequences": sequences,
              "policies": {p: {"avoided": rate, "false_intervention": rate} for p in ("none", "oracle", "model")}}
    path = folder / f"{name}.json"
    path.write_text(json.dumps(record))
    return path


def test_paired_avoided_counts_the_discordant_sequences_and_bounds_the_difference(tmp_path):
    from benchmark.avoid.report import paired_avoided

    ids = [f"scene_{s:04d}_seq_{q:03d}" for s in range(4) for q in range(3)]
    first = {sid: i % 4 == 0 for i, sid in enumerate(ids)}
    second = {sid: i % 2 == 0 for i, sid in enumerate(ids)}
    first[ids[-1]] = second[ids[-1]] = None                      # a walk that never collided
    paired = paired_avoided(_replays(tmp_path, "a", first), _replays(tmp_path, "b", second), n_boot=200)
    assert (paired.colliding, paired.both, paired.first_only, paired.second_only) == (11, 3, 0, 3)
    assert paired.difference == pytest.approx(3 / 11) and paired.unit == "scene"
    assert 0 <= paired.ci_low <= paired.difference <= paired.ci_high
    assert str(paired).startswith("second - first: +27.3 points [")


def test_paired_avoided_refuses_what_cannot_be_paired(tmp_path):
    from benchmark.avoid.report import paired_avoided

    a = _replays(tmp_path, "a", {"scene_0000_seq_000": True, "scene_0001_seq_000": False})
    with pytest.raises(BenchmarkError, match="replay different sequences \\(2 and 1\\)"):
        paired_avoided(a, _replays(tmp_path, "b", {"scene_0000_seq_000": True}))
    with pytest.raises(BenchmarkError, match="resample different units \\(scene, sequence\\)"):
        paired_avoided(a, _replays(tmp_path, "c", {"scene_0000_seq_000": True, "scene_0001_seq_000": False},
                                   unit="sequence"))
    free = _replays(tmp_path, "d", {"scene_0000_seq_000": None})
    with pytest.raises(BenchmarkError, match="d.json holds no originally colliding sequence"):
        paired_avoided(free, free)


def test_coin_policy_in_the_simulator_is_reproducible(tiny):
    """``side=coin`` reaches the simulator with a side drawn per sequence: the same ``coin_seed`` replays the
    same path, and with the gate always open one draw steers the whole walk."""
    free = tiny.sequences.loc[tiny.sequences["collision_step"].isna()].sort_values("num_steps")
    if free.empty:
        pytest.skip("this synth_tiny has no collision-free sequence")
    sid = free["sequence_id"].iloc[0]

    def replay(coin_seed: int):
        return run_avoidance(_FixedAdapter(3.0, slice(0, 10)), tiny, [sid], policies=("none", "model"), n_boot=0,
                             side="coin", coin_seed=coin_seed, progress=False)

    first = replay(5)
    walk = first.outcomes["model"][0]
    assert first.side == "coin" and walk.interventions == walk.steps - WINDOW
    np.testing.assert_array_equal(walk.path, replay(5).outcomes["model"][0].path)
