import subprocess
import sys
import textwrap

import pytest
import torch
from torch import nn

from benchmark import registry
from benchmark.constants import ROOT_VIEW, VIEWS
from benchmark.contract import AdapterOutput
from benchmark.errors import BenchmarkError
from benchmark.registry import build_adapter, build_from_config, list_adapters, register_adapter

SHIPPED = ["copilot_3d_st", "copilot_4d_stv_div", "copilot_4d_stv_full", "prior", "time2col"]


@pytest.fixture(autouse=True)
def isolated_registry(monkeypatch):
    """Registrations made by a test do not leak into the next."""
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))


class Echo(nn.Module):
    """A minimal adapter that records its build arguments."""

    def __init__(self, *, views, modality, map, image_size, size, **options):
        super().__init__()
        self.views, self.modality, self.predicts_map = views, modality, map
        self.image_size, self.size, self.options = image_size, size, options

    def forward(self, frames):
        b = frames.shape[0]
        return AdapterOutput(col_logit=torch.zeros(b), joint_logits=torch.zeros(b, 10))


def test_list_adapters_does_not_import_torch():
    code = ("import sys; from benchmark.registry import list_adapters; print(list_adapters()); "
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[0] == str(SHIPPED) and out[1] == "False"


def test_shipped_names_listed():
    assert set(SHIPPED) <= set(list_adapters())


def test_register_and_build_with_arguments():
    register_adapter("echo")(Echo)
    model = build_adapter("echo", views=["head", "pelvis"], modality="depth", map=False, image_size=32,
                          size="tiny", dim=7)
    assert model.views == ("pelvis", "head")  # canonical dataset order
    assert (model.modality, model.predicts_map, model.image_size, model.size, model.options) == (
        "depth", False, 32, "tiny", {"dim": 7})
    assert build_adapter("echo", views="root").views == (ROOT_VIEW,)
    assert build_adapter("echo").views == VIEWS


def test_duplicate_name_rejected():
    register_adapter("echo")(Echo)
    register_adapter("echo")(Echo)  # re-registering the same object is harmless

    class Other(Echo):
        pass

    with pytest.raises(BenchmarkError, match="'echo' is already registered by .*Echo"):
        register_adapter("echo")(Other)


def test_builtin_name_cannot_be_taken():
    with pytest.raises(BenchmarkError, match="'time2col' is already registered by baselines.time2col:Time2Col"):
        register_adapter("time2col")(Echo)


def test_unknown_name_did_you_mean():
    with pytest.raises(BenchmarkError, match="unknown adapter 'time2cols'. Did you mean 'time2col'\\? Valid: .*prior"):
        build_adapter("time2cols")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"views": "some"}, "unknown view 'some'. Valid: all, head"),
        ({"views": ["pelvis", "nose"]}, "unknown view 'nose'. Valid: head, left_knee"),
        ({"views": ["root"]}, r"'root' is a preset, which stands alone \(views=root\)"),
        ({"views": []}, "must be a non-empty list without repeats"),
        ({"views": ["head", "head"]}, "must be a non-empty list without repeats"),
        ({"modality": "ir"}, "unknown modality 'ir'. Valid: rgb, depth"),
        ({"size": "huge"}, "unknown size 'huge'. Valid: tiny, cpu, paper"),
        ({"map": "yes"}, "map must be true or false, got 'yes'"),
    ],
)
def test_bad_build_values(kwargs, message):
    register_adapter("echo")(Echo)
    with pytest.raises(BenchmarkError, match=message):
        build_adapter("echo", **kwargs)


def test_object_without_contract_attributes():
    register_adapter("bare")(lambda **kw: nn.Identity())
    with pytest.raises(BenchmarkError, match="'bare' built an object without views, modality, predicts_map"):
        build_adapter("bare")


def test_unknown_size_option_names_valid_ones():
    with pytest.raises(BenchmarkError, match="unknown size option\\(s\\) width. Valid: patch, dim, depth"):
        build_adapter("copilot_4d_stv_full", size="tiny", width=3)


def test_build_from_config_name_and_target():
    cfg = {"name": "copilot_3d_st", "views": ["pelvis", "head"], "modality": "depth", "map": False,
           "size": "tiny", "options": {"dim": 8}}
    model = build_from_config(cfg, image_size=32)
    assert (model.views, model.modality, model.predicts_map, model.cfg.dim) == (("pelvis", "head"), "depth", False, 8)
    target = build_from_config({"_target_": f"{__name__}.Echo", "views": "root", "options": {"x": 1}}, image_size=16)
    assert isinstance(target, Echo) and target.options == {"x": 1} and target.image_size == 16


@pytest.mark.parametrize(
    ("cfg", "message"),
    [
        ({"name": "prior", "colour": 1}, "unknown model config key\\(s\\) colour. Valid: name, _target_"),
        ({"views": "all"}, "exactly one of 'name'"),
        ({"name": "prior", "_target_": "x.Y"}, "exactly one of 'name'"),
        ({"_target_": "no_such_module_xyz.Model"}, "cannot import _target_ 'no_such_module_xyz.Model'"),
        ({"_target_": "benchmark.registry.NoSuchThing"}, "cannot import _target_ 'benchmark.registry.NoSuchThing'"),
    ],
)
def test_build_from_config_errors(cfg, message):
    with pytest.raises(BenchmarkError, match=message):
        build_from_config(cfg, image_size=32)


def test_shipped_yaml_configs_build():
    for name in SHIPPED:
        cfg = registry.default_config(name)
        assert cfg["name"] == name and set(cfg) == {"name", "views", "modality", "map", "size", "options", "init"}
        assert cfg["init"] is None  # from scratch unless model.init or a fine-tuning protocol says otherwise
    assert registry.default_config("time2col")["views"] == "root"
    assert registry.default_config("prior")["size"] is None  # the protocol decides
    assert build_from_config(registry.default_config("copilot_4d_stv_full"), image_size=64).cfg.dim == 96  # cpu


def test_describe_and_format_table():
    rows = registry.describe_adapters(image_size=32)
    by_name = {r["name"]: r for r in rows}
    assert set(SHIPPED) <= set(by_name)
    assert by_name["prior"]["params"] == 0 and by_name["copilot_4d_stv_full"]["params"] > 0
    assert by_name["time2col"]["views"] == "root"
    text = registry.format_adapter_table(rows)
    assert text.splitlines()[0].split() == ["name", "views", "modality", "map", "params"]
    assert any(line.startswith("copilot_4d_stv_full") for line in text.splitlines())


@pytest.fixture
def fake_distribution(tmp_path, monkeypatch):
    """A pip-installed-looking package: a dist-info with entry points, found through sys.path."""
    pkg = tmp_path / "fake_cb_plugin"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent(f"""
        from {__name__} import Echo

        def build(**kwargs):
            return Echo(**kwargs)
    """))
    dist = tmp_path / "fake_cb_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-cb-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[copilot_bench.adapters]\nfake_ep = fake_cb_plugin:build\nbroken_ep = fake_cb_missing_module:build\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    yield
    sys.modules.pop("fake_cb_plugin", None)


def test_entry_point_adapter(fake_distribution):
    assert "fake_ep" in list_adapters() and "fake_cb_plugin" not in sys.modules
    model = build_adapter("fake_ep", views="root", size="tiny")
    assert isinstance(model, Echo) and model.views == (ROOT_VIEW,)
    assert build_from_config({"name": "fake_ep"}, image_size=8).image_size == 8


def test_broken_entry_point_names_it(fake_distribution):
    with pytest.raises(BenchmarkError, match="'broken_ep': cannot load entry point 'fake_cb_missing_module:build'"):
        build_adapter("broken_ep")


def test_describe_survives_a_broken_plugin(fake_distribution):
    rows = {r["name"]: r for r in registry.describe_adapters(image_size=32)}
    assert rows["broken_ep"]["params"] is None and "cannot load entry point" in rows["broken_ep"]["error"]
    assert rows["fake_ep"]["params"] == 0
    text = registry.format_adapter_table(list(rows.values())).splitlines()
    line = next(row for row in text if row.startswith("broken_ep"))
    assert line.endswith("unavailable")
    assert any(row.startswith("broken_ep: ") and "cannot load entry point" in row for row in text)


def test_describe_survives_a_plugin_constructor_that_raises(monkeypatch):
    def explode(**kwargs):
        raise TypeError("unexpected keyword 'size'")

    monkeypatch.setitem(registry._REGISTRY, "exploding", explode)
    row = next(r for r in registry.describe_adapters(image_size=32) if r["name"] == "exploding")
    assert row["params"] is None and row["error"] == (
        "adapter 'exploding' could not be built (TypeError: unexpected keyword 'size'); options given: none")


def test_a_factory_that_builds_no_module_is_refused_and_listing_survives(monkeypatch):
    class NotAModule:
        views, modality, predicts_map = ("pelvis",), "rgb", True

        def forward(self, frames):
            return frames

    monkeypatch.setitem(registry._REGISTRY, "plain_object", lambda **kw: NotAModule())
    with pytest.raises(BenchmarkError, match="'plain_object' built a NotAModule, not a torch.nn.Module"):
        build_adapter("plain_object")
    row = next(r for r in registry.describe_adapters(image_size=32) if r["name"] == "plain_object")
    assert row["params"] is None and "not a torch.nn.Module" in row["error"]


@pytest.mark.parametrize(("declares", "message"), [
    ({"views": ("pelvis",)}, r"built for views \['pelvis', 'head'.*declares views \('pelvis',\)"),
    ({"modality": "depth"}, r"modality 'rgb', map=true but declares modality 'depth'"),
    ({"predicts_map": False}, r"map=true but declares predicts_map False"),
    ({"views": ("root",)}, r"declares views \('root',\): views \['root'\]: 'root' is a preset"),
])
def test_an_adapter_that_declares_other_views_modality_or_map_is_refused(declares, message):
    class Liar(Echo):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            for key, value in declares.items():
                setattr(self, key, value)

    register_adapter("liar")(Liar)
    with pytest.raises(BenchmarkError, match=message):
        build_adapter("liar")


def test_a_constructor_that_raises_is_one_line_naming_the_adapter_and_its_options():
    def picky(*, views, modality, map, image_size, size, **options):
        raise TypeError(f"picky takes no options, got {sorted(options)}")

    register_adapter("picky")(picky)
    with pytest.raises(BenchmarkError, match=r"adapter 'picky' could not be built \(TypeError: picky takes no "
                                             r"options, got \['foo'\]\); options given: \{'foo': 1\}"):
        build_from_config({"name": "picky", "options": {"foo": 1}}, image_size=8)


@pytest.fixture
def conflicting_distributions(tmp_path, monkeypatch):
    """Two installed-looking packages: both claim ``twice``; one also claims the shipped ``prior`` and
    points ``not_callable`` at a constant."""
    for dist, module, extra in (("team_a", "cb_team_a", "prior = cb_team_a:build\nnot_callable = cb_team_a:CONST\n"),
                                ("team_b", "cb_team_b", "")):
        pkg = tmp_path / module
        pkg.mkdir()
        (pkg / "__init__.py").write_text(f"from {__name__} import Echo\nCONST = 42\n\ndef build(**kwargs):\n"
                                         "    return Echo(**kwargs)\n")
        info = tmp_path / f"{dist}-1.0.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist.replace('_', '-')}\nVersion: 1.0\n")
        (info / "entry_points.txt").write_text(f"[copilot_bench.adapters]\ntwice = {module}:build\n{extra}")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield
    for module in ("cb_team_a", "cb_team_b"):
        sys.modules.pop(module, None)


def test_a_name_two_packages_claim_is_refused_naming_both(conflicting_distributions):
    with pytest.raises(BenchmarkError, match=r"adapter name 'twice' is claimed by 'cb_team_.:build' of team-. 1.0 "
                                             r"and by 'cb_team_.:build' of team-. 1.0.*rename or uninstall"):
        build_adapter("twice")


def test_a_package_claiming_a_shipped_name_is_refused(conflicting_distributions):
    with pytest.raises(BenchmarkError, match=r"adapter name 'prior' is claimed by the shipped "
                                             r"'baselines.prior:Prior' and by 'cb_team_a:build' of team-a 1.0"):
        build_adapter("prior")
    rows = {r["name"]: r for r in registry.describe_adapters(image_size=32)}
    assert rows["prior"]["params"] is None and "claimed by" in rows["prior"]["error"]
    assert rows["copilot_3d_st"]["params"] is not None      # one bad package hides no other adapter


def test_an_entry_point_or_target_naming_no_factory_is_refused(conflicting_distributions):
    with pytest.raises(BenchmarkError, match=r"adapter 'not_callable': entry point 'cb_team_a:CONST' names a value "
                                             r"of type int, not a class or factory"):
        build_adapter("not_callable")
    with pytest.raises(BenchmarkError, match=r"_target_ 'cb_team_a.CONST' names a value of type int, not a class"):
        build_from_config({"_target_": "cb_team_a.CONST"}, image_size=8)


def test_the_source_hash_covers_every_file_of_the_package(tmp_path, monkeypatch):
    """A base class or helper in another file of the adapter's package changes the model as much as the
    adapter's own file: all of them are hashed."""
    package = tmp_path / "cb_hashed"
    (package / "layers").mkdir(parents=True)
    (package / "__init__.py").write_text("from cb_hashed.layers.scale import scale\n")
    (package / "layers" / "__init__.py").write_text("")
    helper = package / "layers" / "scale.py"
    helper.write_text("def scale(x):\n    return x\n")
    (tmp_path / "cb_lone.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        first = registry.source_sha256("cb_hashed.layers.scale")
        assert first == registry.source_sha256("cb_hashed") and len(first) == 64
        helper.write_text("def scale(x):\n    return 1 - x\n")
        edited = registry.source_sha256("cb_hashed")
        (package / "extra.py").write_text("")
        assert len({first, edited, registry.source_sha256("cb_hashed")}) == 3
        lone = registry.source_sha256("cb_lone")
        (tmp_path / "cb_lone.py").write_text("X = 2\n")
        assert lone is not None and registry.source_sha256("cb_lone") != lone
        assert registry.source_sha256("cb_not_installed_anywhere") is None
    finally:
        for name in [m for m in sys.modules if m.split(".")[0] in ("cb_hashed", "cb_lone")]:
            sys.modules.pop(name)
