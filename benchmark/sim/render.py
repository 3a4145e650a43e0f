"""RGB-D frames of the body cameras with one render pass per view.

``mujoco.Renderer`` gives RGB and depth from two passes: a colour render, then a second render
(with segmentation flags) whose depth buffer it reads. One ``mjr_render`` already fills both
the colour and the depth buffer, so ``RGBDRenderer`` reads them with one ``mjr_readPixels``
and converts depth to metres with the reversed-Z formula ``mujoco.Renderer`` applies. Its
frames are byte-identical to the two-pass ones (``TwoPassRenderer``, kept as the reference that
``tests/sim/test_render.py`` and ``scripts/bench_sim.py`` compare against); docs/simulator.md
has the speed-up.
"""
from __future__ import annotations

import numpy as np

from benchmark.errors import BenchmarkError
from benchmark.sim.gl import import_mujoco

mujoco = import_mujoco()
from mujoco import gl_context  # noqa: E402  (after import_mujoco: it reads MUJOCO_GL once)

#: Visual geoms a scene may hold (mujoco.Renderer's default).
MAX_GEOM = 10_000


def _check_size(model: mujoco.MjModel, size: int) -> None:
    """Frames larger than the model's offscreen buffer would read past it."""
    buffer = model.vis.global_
    largest = min(buffer.offwidth, buffer.offheight)
    if size > largest:
        raise BenchmarkError(f"image size {size} exceeds the scene's offscreen buffer "
                             f"({buffer.offwidth}x{buffer.offheight}); valid: 1..{largest}")


class RGBDRenderer:
    """RGB and metric depth of every fixed camera of ``model``, one ``mjr_render`` per view."""

    def __init__(self, model: mujoco.MjModel, size: int, option: mujoco.MjvOption) -> None:
        _check_size(model, size)
        self.model, self.size, self.option = model, size, option
        self._gl = gl_context.GLContext(size, size)
        self._gl.make_current()
        self._context: mujoco.MjrContext | None = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._context)
        self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=MAX_GEOM)
        self._cameras = []
        for cam_id in range(model.ncam):
            cam = mujoco.MjvCamera()
            cam.type, cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, cam_id
            self._cameras.append(cam)
        self._rect = mujoco.MjrRect(0, 0, size, size)
        # mujoco.Renderer's reversed-Z coefficients, in its float32 arithmetic.
        near = np.float32(model.vis.map.znear * model.stat.extent)
        far = np.float32(model.vis.map.zfar * model.stat.extent)
        c, d = -(far + near) / (far - near), -(np.float32(2) * far * near) / (far - near)
        self._c, self._d = np.float32(-0.5) * c - np.float32(0.5), np.float32(-0.5) * d

    def render(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """([C, H, W, 3] uint8 RGB, [C, H, W] float32 depth in metres) from the poses in
        ``data.cam_xpos`` / ``data.cam_xmat``, rows top-down like ``mujoco.Renderer``'s."""
        if self._context is None:
            raise RuntimeError("RGBDRenderer.render called after close")
        n, size = len(self._cameras), self.size
        rgb = np.empty((n, size, size, 3), np.uint8)
        window_z = np.empty((n, size, size), np.float32)
        self._gl.make_current()
        for v, cam in enumerate(self._cameras):
            mujoco.mjv_updateScene(self.model, data, self.option, None, cam, mujoco.mjtCatBit.mjCAT_ALL.value,
                                   self._scene)
            mujoco.mjr_render(self._rect, self._scene, self._context)
            mujoco.mjr_readPixels(rgb[v], window_z[v], self._rect, self._context)
        # GL rows start at the bottom; the metric depth needs float64 to match mujoco.Renderer bit for bit.
        depth = (self._d / (window_z[:, ::-1].astype(np.float64) + self._c)).astype(np.float32)
        return np.ascontiguousarray(rgb[:, ::-1]), depth

    def close(self) -> None:
        """Free the MuJoCo and GL contexts (the GL context's __del__ prints EGL errors at exit otherwise)."""
        if self._context is not None:
            self._gl.make_current()
            self._context.free()
            self._context = None
            self._gl.free()


class TwoPassRenderer:
    """The same frames through ``mujoco.Renderer``: an RGB render, then a depth render, per view.

    What ``SceneSim`` did before issue 15; the reference ``RGBDRenderer`` is checked and timed against.
    """

    def __init__(self, model: mujoco.MjModel, size: int, option: mujoco.MjvOption) -> None:
        _check_size(model, size)
        self.option = option
        self._renderer = mujoco.Renderer(model, size, size)

    def render(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Same contract as ``RGBDRenderer.render``."""
        r, n = self._renderer, self._renderer.model.ncam
        rgb = np.empty((n, r.height, r.width, 3), np.uint8)
        depth = np.empty((n, r.height, r.width), np.float32)
        for v in range(n):
            r.update_scene(data, camera=v, scene_option=self.option)
            rgb[v] = r.render()
            r.enable_depth_rendering()
            depth[v] = r.render()
            r.disable_depth_rendering()
        return rgb, depth

    def close(self) -> None:
        self._renderer.close()
