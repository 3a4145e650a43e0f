"""Settings checked up front (issue 11.8, 11.9, 11.11): one line naming the bad key or value and the valid ones."""
from __future__ import annotations

import pytest

from benchmark.errors import BenchmarkError
from benchmark.validation import check_overrides
from tests.cli_helpers import cli_fails as _fails


@pytest.mark.parametrize("override, message", [
    ("seed=abc", "seed='abc': must be an integer in [0, 4294967295]"),
    ("seed=-1", "seed=-1: must be an integer in [0, 4294967295]"),
    ("trainer.devices=0", "trainer.devices=0: must be an integer >= 1, 'auto'"),
    ("trainer.devices=-1", "trainer.devices=-1: must be an integer >= 1, 'auto'"),
    ("protocol.batch_size=0", "protocol.batch_size=0: must be an integer >= 1"),
    ("protocol.eval_batch_size=true", "protocol.eval_batch_size=True: must be an integer >= 1"),
    ("protocol.image_size=0", "protocol.image_size=0: must be an integer >= 1"),
    ("protocol.image_size=-1", "protocol.image_size=-1: must be an integer >= 1"),
    ("protocol.max_epochs=0", "protocol.max_epochs=0: must be an integer >= 1"),
    ("protocol.limit_train_batches=1.5", "protocol.limit_train_batches=1.5: must be an integer >= 1 (batches) or a "
                                         "fraction in (0, 1]"),
    ("protocol.optimizer.lr=0", "protocol.optimizer.lr=0: must be a number > 0"),
    ("protocol.loss_weights.joint_pos=0", "protocol.loss_weights.joint_pos=0: must be a number > 0"),
    ("protocol.optimizer.init_lr_scale=0", "protocol.optimizer.init_lr_scale=0: must be a number > 0"),
    ("protocol.augment.color=1.5", "protocol.augment.color=1.5: must be a number in [0, 1]"),
    ("protocol.augment.shuffle=-1", "protocol.augment.shuffle=-1: must be a number in [0, 1]"),
    ("protocol.optimizer.decay_all=maybe", "protocol.optimizer.decay_all='maybe': must be true or false"),
    ("protocol.optimizer.name=adam",
     "protocol.optimizer.name='adam': must be one of adamw, sgd (did you mean 'adamw'?)"),
    ("protocol.scheduler.milestones=[3,2]", "protocol.scheduler.milestones=[3, 2]: must be an increasing list"),
    ("protocol.monitor.mode=low", "protocol.monitor.mode='low': must be one of min, max"),
    ("model.views=haed", "model.views='haed': unknown view 'haed'. Did you mean 'head'?"),
    ("model.modality=rbg", "model.modality='rbg': must be one of rgb, depth (did you mean 'rgb'?)"),
    ("trainer.accelerator=gpux", "trainer.accelerator='gpux': must be one of auto, cpu, cuda, gpu"),
    ("trainer.precision=31", "trainer.precision=31: must be one of"),
    ("trainer.strategy=dpp", "trainer.strategy='dpp': must be one of auto, ddp"),
    ("bootstrap.replicates=-5", "bootstrap.replicates=-5: must be an integer >= 0"),
    ("workers=0", "workers=0: must be an integer >= 1"),
])
def test_bad_values_fail_validate_in_one_line(capsys, tmp_path, override, message):
    """Issue 11.8: these passed `validate` and then died in a traceback inside `run` (or ran as seed 'abc')."""
    _fails(capsys, ["validate", "model=time2col", "data=synth_tiny", override, f"paths.runs={tmp_path}"], message)
    assert not any(tmp_path.iterdir())


def test_every_command_checks_values_up_front(capsys, tmp_path):
    _fails(capsys, ["run", "model=prior", "data=synth_tiny", "seed=abc", f"paths.runs={tmp_path}",
                    f"paths.data={tmp_path / 'data'}"], "seed='abc'")
    _fails(capsys, ["ls", "adapters", "protocol.batch_size=0"], "protocol.batch_size=0")
    assert not any(tmp_path.iterdir())  # nothing generated, no run folder


@pytest.mark.parametrize("override, message", [
    ("modle=copilot_3d_st", "unknown setting 'modle'. Did you mean 'model'?"),
    ("+modle=copilot_3d_st", "unknown setting 'modle'. Did you mean 'model'?"),
    ("++modle=copilot_3d_st", "unknown setting 'modle'. Did you mean 'model'?"),
    ("protocol.max_epoch=3", "unknown setting 'protocol.max_epoch'. Did you mean 'protocol.max_epochs'?"),
    ("+protocol.max_epoch=3", "unknown setting 'protocol.max_epoch'. Did you mean 'protocol.max_epochs'?"),
    ("trainer.device=2", "unknown setting 'trainer.device'. Did you mean 'trainer.devices'?"),
    ("protocol.optimizer.decay_al=false", "unknown setting 'protocol.optimizer.decay_al'. Did you mean "
                                          "'protocol.optimizer.decay_all'?"),
    ("~protocol.nope", "unknown setting 'protocol.nope'"),
    ("+seed=3", "'+seed=3': seed is already set; set it without '+': seed=3"),
    ("model/x=y", "unknown config group 'model/x'"),
])
def test_unknown_keys_fail_in_one_line_with_the_closest(capsys, tmp_path, override, message):
    """Issue 11.9: Hydra's multi-line answer suggested `+modle=…`, which then ran the default model silently."""
    _fails(capsys, ["validate", "model=time2col", override, f"paths.runs={tmp_path}"], message)


def test_valid_keys_pass_and_new_adapter_options_get_their_plus():
    """``+`` sets a null setting as Hydra allows (``+stride_frames=3``); new adapter options get it added."""
    assert check_overrides(["seed=3", "protocol.max_epochs=2", "hydra.job.chdir=false", "-m", "model=time2col,prior",
                            "model.options.width=8", "+model.options.hidden=4", "+stride_frames=3"]) == [
        "seed=3", "protocol.max_epochs=2", "hydra.job.chdir=false", "-m", "model=time2col,prior",
        "+model.options.width=8", "+model.options.hidden=4", "+stride_frames=3"]


def test_optional_protocol_keys_are_added_where_the_protocol_leaves_them_out():
    """docs/protocol.md documents ``decay_all`` and ``joint_pos`` as optional: the CLI called them unknown
    where a protocol file does not spell them out (``cpu`` has no ``decay_all``, ``smoke`` no ``joint_pos``,
    ``init_lr_scale`` or ``pretrained``)."""
    assert check_overrides(["protocol=cpu", "protocol.optimizer.decay_all=false"]) == [
        "protocol=cpu", "+protocol.optimizer.decay_all=false"]
    assert check_overrides(["protocol=smoke", "protocol.optimizer.init_lr_scale=0.3",
                            "protocol.pretrained=shipped"]) == [
        "protocol=smoke", "+protocol.optimizer.init_lr_scale=0.3", "+protocol.pretrained=shipped"]
    assert check_overrides(["protocol=cpu", "protocol.augment.color=0.3", "protocol.augment.shuffle=1"]) == [
        "protocol=cpu", "+protocol.augment.color=0.3", "+protocol.augment.shuffle=1"]
    assert check_overrides(["protocol=smoke", "protocol.loss_weights.joint_pos=2"]) == [
        "protocol=smoke", "+protocol.loss_weights.joint_pos=2"]
    # present in cpu: set as they are
    assert check_overrides(["protocol=cpu", "protocol.loss_weights.joint_pos=3",
                            "protocol.optimizer.init_lr_scale=0.5"]) == [
        "protocol=cpu", "protocol.loss_weights.joint_pos=3", "protocol.optimizer.init_lr_scale=0.5"]


def test_keys_of_the_chosen_group_option_count():
    """The tree checked is the one the command line's group choices compose."""
    check_overrides(["experiment=paper_table1", "experiment.name=x"])
    with pytest.raises(BenchmarkError, match="unknown setting 'experiment.name'"):
        check_overrides(["experiment.name=x"])


def test_non_ascii_value_says_how_to_quote(capsys):
    """Issue 11.11: an unquoted non-ASCII value failed in Hydra's lexer with a traceback."""
    _fails(capsys, ["validate", "model=time2col", "out=Zürich"],
           "override 'out=Zürich': Hydra reads non-ASCII characters only inside quotes; "
           "quote the value: \"out='Zürich'\"")
    check_overrides(["out='Zürich'"])  # quoted, it parses


def test_unparsable_override_is_one_line(capsys):
    _fails(capsys, ["validate", "protocol.scheduler.milestones=[1,2"],
           "override 'protocol.scheduler.milestones=[1,2' does not parse")
