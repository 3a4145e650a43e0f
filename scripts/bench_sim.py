"""Generation speed: ``simulate_scene`` against a bare MuJoCo render loop of the same frames.

Everything runs in this process on the same scene and camera poses, after a warm-up (a GL
context's first renders compile shaders), ``--repeat`` times: each run times both ``simulate_scene``
variants and every bare loop (those round robin in chunks of frames), orders alternating. Rates
are medians, in wall-clock images/s and per CPU second of this process (all its threads, the GL
library's included); ratios are medians of the paired runs, in CPU time, which a shared machine's
load hardly changes, and wall. Images are RGB-D frames (RGB plus metric depth).

- bare render loop, one pass: ``mjv_updateScene`` + one ``mjr_render`` + one ``mjr_readPixels``
  of RGB and depth per view, nothing else: the limit, and the machine's bare rate the README quotes;
- bare render loop, two passes: ``mujoco.Renderer``'s RGB render then depth render (before issue 15);
- ``simulate_scene`` as generation runs it, and with ``SceneSim`` drawing through the two passes.

``--levers`` also times variants of the one-pass loop (one scene update per frame instead of per
view; all views tiled in one framebuffer and read at once; a framebuffer the size of the image)
and says whether their frames are byte-identical to the plain one-pass loop's.

    .venv/bin/python scripts/bench_sim.py --tier synth_small --sequences 10 [--repeat 3] [--levers]
"""
from __future__ import annotations

import argparse
import contextlib
import platform
import time
from collections.abc import Callable
from pathlib import Path
from unittest import mock

import numpy as np

from benchmark.data.paths import load_tier_config
from benchmark.sim import rollout
from benchmark.sim.config import SynthConfig
from benchmark.sim.render import TwoPassRenderer, mujoco
from benchmark.sim.rollout import SceneSim
from benchmark.sim.scenes import random_plan
from benchmark.sim.simulate import scene_id, simulate_scene

CHUNK = 10      # frames per turn in the round robin


def clock() -> np.ndarray:
    """[wall, CPU] seconds now: this process's CPU time (all threads, the GL library's included) hardly
    depends on what else the machine runs, so ratios of it are steady where wall-clock ones are not."""
    return np.array([time.perf_counter(), time.process_time()])


class BareLoop:
    """The one-pass render loop in raw MuJoCo calls; the keyword arguments are the levers it tries."""

    def __init__(self, sim: SceneSim, *, update_per_frame: bool = False, tiled: bool = False,
                 framebuffer: int | None = None) -> None:
        from mujoco import gl_context

        m, size = sim.model, sim.image_size
        self.sim, self.update_per_frame, self.tiled = sim, update_per_frame, tiled
        self.n, self.size = m.ncam, size
        width = size * self.n if tiled else size
        saved = m.vis.global_.offwidth, m.vis.global_.offheight
        m.vis.global_.offwidth = framebuffer or max(width, saved[0])
        m.vis.global_.offheight = framebuffer or saved[1]
        self.gl = gl_context.GLContext(m.vis.global_.offwidth, m.vis.global_.offheight)
        self.gl.make_current()
        self.con = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        m.vis.global_.offwidth, m.vis.global_.offheight = saved
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self.con)
        self.con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self.scene = mujoco.MjvScene(m, maxgeom=10_000)
        self.cams = []
        for v in range(self.n):
            cam = mujoco.MjvCamera()
            cam.type, cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, v
            self.cams.append(cam)
        self.rects = [mujoco.MjrRect(size * v if tiled else 0, 0, size, size) for v in range(self.n)]
        self.full = mujoco.MjrRect(0, 0, width, size)
        self.rgb = np.empty((size, width, 3), np.uint8) if tiled else np.empty((self.n, size, size, 3), np.uint8)
        self.z = np.empty((size, width), np.float32) if tiled else np.empty((self.n, size, size), np.float32)

    def __call__(self) -> tuple[np.ndarray, np.ndarray]:
        """Raw buffers of every view at the poses in ``sim.data``: ([V, H, W, 3] RGB, [V, H, W] window depth)."""
        m, d, opt = self.sim.model, self.sim.data, self.sim.option
        self.gl.make_current()
        for v, cam in enumerate(self.cams):
            if self.update_per_frame and v:
                mujoco.mjv_updateCamera(m, d, cam, self.scene)
                mujoco.mjv_makeLights(m, d, self.scene)
            else:
                mujoco.mjv_updateScene(m, d, opt, None, cam, mujoco.mjtCatBit.mjCAT_ALL.value, self.scene)
            mujoco.mjr_render(self.rects[v], self.scene, self.con)
            if not self.tiled:
                mujoco.mjr_readPixels(self.rgb[v], self.z[v], self.rects[v], self.con)
        if not self.tiled:
            return self.rgb, self.z
        mujoco.mjr_readPixels(self.rgb, self.z, self.full, self.con)
        s = self.size
        return (self.rgb.reshape(s, self.n, s, 3).transpose(1, 0, 2, 3),
                self.z.reshape(s, self.n, s).transpose(1, 0, 2))

    def close(self) -> None:
        self.gl.make_current()
        self.con.free()
        self.gl.free()


def round_robin(loops: dict[str, Callable[[], object]], sim: SceneSim, cam_pos: np.ndarray, cam_xmat: np.ndarray,
                flip: bool = False) -> dict[str, np.ndarray]:
    """[wall, CPU] seconds per loop for one pass over all poses; the loops take turns every CHUNK frames."""
    seconds = {name: np.zeros(2) for name in loops}
    for start in range(0, len(cam_pos), CHUNK):
        names = list(loops) if (start // CHUNK + flip) % 2 == 0 else list(loops)[::-1]
        for name in names:
            t0 = clock()
            for pos, xmat in zip(cam_pos[start:start + CHUNK], cam_xmat[start:start + CHUNK]):
                sim.data.cam_xpos[:] = pos
                sim.data.cam_xmat[:] = xmat.reshape(-1, 9)
                loops[name]()
            seconds[name] += clock() - t0
    return seconds


def time_simulate(config: SynthConfig, index: int, *, two_passes: bool) -> np.ndarray:
    """[wall, CPU] seconds of one ``simulate_scene`` run, SceneSim drawing through TwoPassRenderer if asked."""
    with mock.patch.object(rollout, "RGBDRenderer", TwoPassRenderer) if two_passes else contextlib.nullcontext():
        t0 = clock()
        simulate_scene(config, index)
        return clock() - t0


def identical(a: Callable[[], tuple[np.ndarray, np.ndarray]], b: Callable[[], tuple[np.ndarray, np.ndarray]],
              sim: SceneSim, cam_pos: np.ndarray, cam_xmat: np.ndarray) -> str:
    """Whether two loops give the same RGB and depth bytes at every pose (or how far apart they are)."""
    rgb_px, depth_gap = 0, 0.0
    for pos, xmat in zip(cam_pos, cam_xmat):
        sim.data.cam_xpos[:] = pos
        sim.data.cam_xmat[:] = xmat.reshape(-1, 9)
        (rgb_a, z_a), (rgb_b, z_b) = [(rgb.copy(), z.copy()) for rgb, z in (a(), b())]
        rgb_px += int((rgb_a != rgb_b).any(axis=-1).sum())
        depth_gap = max(depth_gap, float(np.abs(z_a - z_b).max()))
    if rgb_px == 0 and depth_gap == 0:
        return "frames byte-identical"
    return f"frames DIFFER: {rgb_px} RGB pixels, window depth up to {depth_gap:.2g} apart"


def cpu_name() -> str:
    """The CPU model, for the rate's context (``lscpu``'s Model name)."""
    info = Path("/proc/cpuinfo")
    if info.exists():
        for line in info.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown CPU"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tier", default="synth_tiny")
    parser.add_argument("--scene", type=int, default=0)
    parser.add_argument("--sequences", type=int, default=None, help="override sequences_per_scene")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs of every variant (medians)")
    parser.add_argument("--levers", action="store_true", help="also time variants of the one-pass loop")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error(f"--repeat must be at least 1, got {args.repeat}")
    doc = load_tier_config(args.tier)["generator"]
    if args.sequences is not None:
        doc["sequences_per_scene"] = args.sequences
    config = SynthConfig.from_dict(doc)
    result = simulate_scene(config, args.scene)          # the poses to render; warms up the GL library
    windows = [w for s in result.sequences for w in s.windows]
    # [N * T, V, ...]: every rendered (frame, all views) pose, in generation order.
    cam_pos = np.concatenate([w.cam_pos.transpose(1, 0, 2) for w in windows]).astype(np.float64)
    cam_xmat = np.concatenate([w.cam_xmat.transpose(1, 0, 2, 3) for w in windows]).astype(np.float64)
    images = cam_pos.shape[0] * cam_pos.shape[1]

    rng = np.random.default_rng([config.seed, args.scene])
    plan = random_plan(rng, scene_id(args.scene), config.rooms, config.furniture)
    with SceneSim(plan, rng, image_size=config.image_size, fov_deg=config.fov_deg) as sim:
        two_pass = TwoPassRenderer(sim.model, sim.image_size, sim.option)
        loops: dict[str, Callable[[], object]] = {"one pass": BareLoop(sim),
                                                  "two passes": lambda: two_pass.render(sim.data)}
        if args.levers:
            loops |= {"scene update once per frame": BareLoop(sim, update_per_frame=True),
                      f"{sim.model.ncam} views tiled in one framebuffer": BareLoop(sim, tiled=True),
                      f"framebuffer {sim.image_size}x{sim.image_size}": BareLoop(sim, framebuffer=sim.image_size)}
        round_robin(loops, sim, cam_pos[:CHUNK], cam_xmat[:CHUNK])       # every context compiles its shaders
        # Each run: both simulate_scene variants and every bare loop, back to back, orders alternating.
        full: dict[str, list[np.ndarray]] = {"one pass": [], "two passes": []}
        bare: dict[str, list[np.ndarray]] = {name: [] for name in loops}
        for r in range(args.repeat):
            for name in (("one pass", "two passes") if r % 2 == 0 else ("two passes", "one pass")):
                full[name].append(time_simulate(config, args.scene, two_passes=name == "two passes"))
            for name, seconds in round_robin(loops, sim, cam_pos, cam_xmat, flip=bool(r % 2)).items():
                bare[name].append(seconds)
        verdicts = {name: identical(loops["one pass"], loop, sim, cam_pos, cam_xmat)
                    for name, loop in list(loops.items())[2:]}
        for loop in loops.values():
            if isinstance(loop, BareLoop):
                loop.close()
        two_pass.close()

    def rate(seconds: list[np.ndarray]) -> str:
        wall, cpu = images / np.median(np.array(seconds), axis=0)
        return f"{wall:.0f} images/s ({cpu:.0f} per CPU second)"

    def ratio(slow: list[np.ndarray], fast: list[np.ndarray]) -> str:
        runs = np.array(slow) / np.array(fast)            # [repeat, (wall, CPU)]
        wall, cpu = np.median(runs, axis=0)
        return f"{cpu:.2f}x in CPU time (runs {', '.join(f'{x:.2f}' for x in runs[:, 1])}), {wall:.2f}x wall"

    timings = ", ".join(f"{k} {v:.2f} s" for k, v in result.timings.items())
    print(f"tier {args.tier} scene {args.scene}: {len(result.sequences)} sequences, {len(windows)} windows, "
          f"{images} RGB-D images at {config.image_size}px; {args.repeat} runs each, medians; CPU {cpu_name()}")
    print(f"bare render loop, one pass:    {rate(bare['one pass'])}  <- this machine's bare render rate")
    print(f"bare render loop, two passes:  {rate(bare['two passes'])}  "
          f"(one pass is {ratio(bare['two passes'], bare['one pass'])} faster)")
    print(f"simulate_scene:                {rate(full['one pass'])}  (first run: {timings})")
    print(f"simulate_scene, two passes:    {rate(full['two passes'])}  (one pass makes generation "
          f"{ratio(full['two passes'], full['one pass'])} faster)")
    print(f"ratio simulate/bare time:      {ratio(full['one pass'], bare['one pass'])}")
    for name, verdict in verdicts.items():
        print(f"lever, {name}: {rate(bare[name])}, speed vs the one-pass loop "
              f"{ratio(bare['one pass'], bare[name])}; {verdict}")


if __name__ == "__main__":
    main()
