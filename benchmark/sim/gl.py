"""Pick a headless OpenGL backend for MuJoCo before it is imported (it reads MUJOCO_GL once)."""
from __future__ import annotations

import ctypes.util
import os
from collections.abc import Callable, MutableMapping
from types import ModuleType

from benchmark.errors import BenchmarkError

#: MUJOCO_GL value -> the shared library it needs.
BACKENDS = {"egl": "EGL", "osmesa": "OSMesa", "glfw": "glfw"}
#: How to install each backend's library (Debian/Ubuntu).
INSTALL = {"egl": "apt-get install libegl1", "osmesa": "apt-get install libosmesa6", "glfw": "apt-get install libglfw3"}


def select_gl_backend(environ: MutableMapping[str, str] | None = None,
                      find_library: Callable[[str], str | None] | None = None) -> str:
    """Return the backend to use (EGL, else OSMesa) and write it to ``MUJOCO_GL``.

    A backend the user already chose through ``MUJOCO_GL`` is kept if it is a known one whose
    library is installed.
    """
    environ = os.environ if environ is None else environ
    find_library = ctypes.util.find_library if find_library is None else find_library
    chosen = environ.get("MUJOCO_GL", "").lower()
    if chosen:
        if chosen not in BACKENDS:
            raise BenchmarkError(f"MUJOCO_GL={chosen!r} is not supported; valid: {', '.join(BACKENDS)}")
        if not find_library(BACKENDS[chosen]):  # else MuJoCo fails at the first render, in a traceback
            found = [b for b in BACKENDS if b != chosen and find_library(BACKENDS[b])]
            alternative = f"set MUJOCO_GL={found[0]} (found)" if found else "unset MUJOCO_GL to auto-detect"
            raise BenchmarkError(f"MUJOCO_GL={chosen} but lib{BACKENDS[chosen]} is not installed "
                                 f"({INSTALL[chosen]}); or {alternative}")
        return chosen
    for backend in ("egl", "osmesa"):
        if find_library(BACKENDS[backend]):
            environ["MUJOCO_GL"] = backend
            if backend == "osmesa":
                environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
            return backend
    raise BenchmarkError(
        "no headless OpenGL for MuJoCo: neither EGL (libEGL, e.g. Mesa EGL / NVIDIA driver: "
        "apt-get install libegl1) nor OSMesa (apt-get install libosmesa6) was found")


def import_mujoco() -> ModuleType:
    """Import mujoco with a headless backend selected first."""
    select_gl_backend()
    import mujoco

    return mujoco
