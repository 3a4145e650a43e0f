import pytest

from benchmark.errors import BenchmarkError
from benchmark.sim.gl import select_gl_backend


def test_prefers_egl_then_osmesa():
    env = {}
    assert select_gl_backend(env, lambda name: "lib" if name == "EGL" else None) == "egl"
    assert env["MUJOCO_GL"] == "egl"
    env = {}
    assert select_gl_backend(env, lambda name: "lib" if name == "OSMesa" else None) == "osmesa"
    assert env["MUJOCO_GL"] == "osmesa" and env["PYOPENGL_PLATFORM"] == "osmesa"


def test_keeps_users_choice():
    assert select_gl_backend({"MUJOCO_GL": "osmesa"}, lambda name: "lib" if name == "OSMesa" else None) == "osmesa"


def test_users_choice_without_its_library_is_one_line():
    """Issue 11.11: MUJOCO_GL=osmesa without libOSMesa failed at the first render, in a traceback."""
    with pytest.raises(BenchmarkError, match=r"MUJOCO_GL=osmesa but libOSMesa is not installed \(apt-get install "
                                             r"libosmesa6\); or set MUJOCO_GL=egl \(found\)"):
        select_gl_backend({"MUJOCO_GL": "osmesa"}, lambda name: "lib" if name == "EGL" else None)
    with pytest.raises(BenchmarkError, match="or unset MUJOCO_GL to auto-detect"):
        select_gl_backend({"MUJOCO_GL": "egl"}, lambda name: None)


def test_neither_backend_names_both_and_how_to_install():
    with pytest.raises(BenchmarkError, match=r"EGL.*OSMesa.*libosmesa6"):
        select_gl_backend({}, lambda name: None)


def test_unknown_backend_lists_valid_ones():
    with pytest.raises(BenchmarkError, match=r"'vulkan'.*egl, osmesa"):
        select_gl_backend({"MUJOCO_GL": "vulkan"}, lambda name: "lib")


def test_default_arguments_use_the_process_environment(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr("ctypes.util.find_library", lambda name: None)
    with pytest.raises(BenchmarkError, match="no headless OpenGL"):
        select_gl_backend()
