"""Videos of a run: the MuJoCo model posed from the logged paper coordinates.

Either engine's Run renders the same way: each frame takes the sample nearest its
time, maps it to qpos (vcrw_mj.engine.model.qpos_from_paper) and draws the MJCF model, so
the springs are MuJoCo's tendons. Offscreen through EGL (Mesa's software renderer on
machines without a GPU), H.264 through imageio-ffmpeg. The camera looks along +y at
the walker's centre and is rolled so that true vertical is vertical in the picture:
the floor then appears inclined by the slope (the models tilt gravity, not the floor).
Shadows, reflections and multisampling are off: they cost most of the frame time on a
CPU and add nothing to a plot of a planar walker. The sky (models/scene.xml's gradient)
stays, so that no frame shows a black background.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reference_solver.params import Params
from reference_solver.records import Run

#: Default output: frame size [px] and rate [1/s].
WIDTH, HEIGHT, FPS = 640, 480, 30
#: Camera: distance from the walker's centre [m], elevation (negative looks down so the
#: floor shows as a band, not an edge) [deg], vertical field of view [deg].
CAMERA_DISTANCE = 2.0
CAMERA_ELEVATION = -12.0
CAMERA_FOVY = 45.0
#: Time constant of the camera's follow of the walker's centre [s] (smooths the
#: vaulting motion of the rimless wheel, which would otherwise shake the picture).
CAMERA_LAG_S = 0.3
#: Floor drawn in the video: margin beyond the walk [m] and half width across it [m].
#: The models' floor is an infinite plane; a finite one renders at half the cost.
FLOOR_MARGIN = 4.0
FLOOR_HALF_WIDTH = 1.5
#: Tessellation of spheres and capsules: the bars are a few pixels wide, and MuJoCo's
#: defaults (28 x 16) cost a third of the frame on a software renderer.
MESH_SLICES, MESH_STACKS = 12, 6
#: x264 settings: 'veryfast' keeps encoding well ahead of software rendering.
X264_PRESET = "veryfast"
X264_CRF = 23


class VideoError(ValueError):
    """The run cannot be rendered (no samples, bad size or rate)."""


@dataclass
class RenderStats:
    frames: int
    width: int
    height: int
    fps: float
    render_s: float        # drawing and reading back frames [s]
    total_s: float         # everything, model building and encoding included [s]

    @property
    def render_fps(self) -> float:
        return self.frames / self.render_s if self.render_s > 0 else math.inf


def _gl_context(width: int, height: int):
    """An offscreen GL context: MuJoCo's choice when MUJOCO_GL is set, else EGL (works
    headless, on a GPU or through Mesa on a CPU). MUJOCO_GL is read when mujoco is
    first imported, often before this module, so it cannot be defaulted here."""
    if os.environ.get("MUJOCO_GL"):
        import mujoco
        return mujoco.GLContext(width, height)
    from mujoco.egl import GLContext
    return GLContext(width, height)


def frame_times(t: np.ndarray, fps: float) -> np.ndarray:
    """Times of the video frames: every 1/fps from the first sample to the last."""
    if len(t) == 0:
        return np.zeros(0)
    n = int(math.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    return t[0] + np.arange(n) / fps


def _follow(x: np.ndarray, fps: float, lag: float) -> np.ndarray:
    """First-order lag of the camera target, started on the first value."""
    a = 1.0 - math.exp(-1.0 / (fps * lag)) if lag > 0 else 1.0
    out = np.empty_like(x)
    acc = x[0]
    for i, v in enumerate(x):
        acc += a * (v - acc)
        out[i] = acc
    return out


class Renderer:
    """Draws poses of one walker into RGB frames (bottom row first, as OpenGL reads).
    On uneven ground (``terrain``, a reference_solver.terrain.Profile) the floor is the
    height field of the MuJoCo engine over the stretch walked."""

    def __init__(self, model: str, p: Params, width: int = WIDTH, height: int = HEIGHT,
                 floor_x: tuple[float, float] = (-FLOOR_MARGIN, FLOOR_MARGIN),
                 terrain=None):
        import mujoco

        from vcrw_mj.engine import model as vm
        from vcrw_mj.engine import names
        self.model, self.p = model, p
        self.width, self.height = width, height
        x0, x1 = floor_x[0] - FLOOR_MARGIN, floor_x[1] + FLOOR_MARGIN
        if terrain is not None and not terrain.flat:   # the field over the stretch walked
            m = vm.build(model, p, terrain=terrain.crop(x0, x1))
            m.hfield_size[0][1] = FLOOR_HALF_WIDTH      # as wide as the flat floor
        else:   # a copy for drawing only: its floor may change size
            m = vm.build(model, p)
            floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, names.FLOOR)
            m.geom_pos[floor][0] = 0.5 * (x0 + x1)
            m.geom_size[floor][:2] = (0.5 * (x1 - x0), FLOOR_HALF_WIDTH)
        m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
        m.vis.global_.offheight = max(m.vis.global_.offheight, height)
        m.vis.quality.offsamples = 0
        m.vis.quality.shadowsize = 0
        m.vis.quality.numslices, m.vis.quality.numstacks = MESH_SLICES, MESH_STACKS
        self.m, self.d = m, mujoco.MjData(m)
        self._gl = _gl_context(width, height)
        self._gl.make_current()
        self.ctx = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.ctx)
        self.scn = mujoco.MjvScene(m, maxgeom=500)
        for flag in ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_HAZE"):
            self.scn.flags[getattr(mujoco.mjtRndFlag, flag)] = 0
        self.opt = mujoco.MjvOption()
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.azimuth, self.cam.elevation = 90.0, CAMERA_ELEVATION
        self.cam.distance = CAMERA_DISTANCE
        m.vis.global_.fovy = CAMERA_FOVY
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self.rgb = np.empty((height, width, 3), dtype=np.uint8)
        # world "up" in the model's (slope) frame: the picture's vertical
        self._up = np.array([-math.sin(p.slope), 0.0, math.cos(p.slope)])

    def frame(self, qpos: np.ndarray, lookat: tuple[float, float], text: str = "") -> np.ndarray:
        """Render one pose; returns the renderer's buffer (reused by the next call)."""
        import mujoco
        m, d = self.m, self.d
        d.qpos[:] = qpos
        mujoco.mj_fwdPosition(m, d)          # bodies, sites and tendon paths
        self.cam.lookat[:] = (lookat[0], 0.0, lookat[1])
        mujoco.mjv_updateScene(m, d, self.opt, None, self.cam,
                               mujoco.mjtCatBit.mjCAT_ALL, self.scn)
        for c in self.scn.camera:              # roll the eye about its line of sight
            f = np.asarray(c.forward)
            up = self._up - np.dot(self._up, f) * f
            c.up[:] = up / np.linalg.norm(up)
        mujoco.mjr_render(self.rect, self.scn, self.ctx)
        if text:
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT,
                               self.rect, text, None, self.ctx)
        mujoco.mjr_readPixels(self.rgb, None, self.rect, self.ctx)
        return self.rgb

    def close(self) -> None:
        self.ctx.free()
        self._gl.free()


def render_run(run: Run, path: str | Path, *, fps: float = FPS, width: int = WIDTH,
               height: int = HEIGHT, overlay: bool = True) -> RenderStats:
    """Render ``run`` (its trajectory, either engine) to an H.264 MP4 at ``path``."""
    import imageio_ffmpeg

    from vcrw_mj.engine import model as vm
    from .progress import progress

    start = time.perf_counter()
    if Path(path).suffix.lower() != ".mp4":
        raise VideoError(f"cannot write {path}: the video must be an .mp4 file")
    tr = run.trajectory
    if tr is None or len(tr.t) == 0:
        raise VideoError("the run has no samples to render")
    if not (fps > 0 and width >= 16 and height >= 16 and width % 2 == 0 and height % 2 == 0):
        raise VideoError(f"bad video format {width}x{height} at {fps:g} fps "
                         "(even sizes of at least 16 px, positive rate)")
    p = Params().with_values(**run.params)
    times = frame_times(tr.t, fps)
    idx = np.clip(np.searchsorted(tr.t, times, side="right") - 1, 0, len(tr.t) - 1)
    q = tr.q[idx]
    ok = np.isfinite(q).all(axis=1)
    if not ok.any():
        raise VideoError("the run has no finite state to render")
    # Non-finite samples (a numerical failure) show the last finite pose before them
    # (the first finite one, for frames before it).
    last_ok = np.maximum.accumulate(np.where(ok, np.arange(len(q)), int(np.argmax(ok))))
    q = q[last_ok]
    qpos = vm.qpos_from_paper(run.model, q)
    centre_x = _follow(0.5 * (q[:, 0] + q[:, 3]), fps, CAMERA_LAG_S)
    ground_z = np.zeros(len(q)) if run.terrain is None else \
        _follow(run.terrain.height(centre_x), fps, CAMERA_LAG_S)
    label = f"{run.model}  {run.engine}  slope {p.slope:g} rad"
    if run.terrain is not None:
        label += f"  {run.terrain.spec}"

    xs = q[:, 0:12:3]
    r = Renderer(run.model, p, width, height, floor_x=(float(xs.min()), float(xs.max())),
                 terrain=run.terrain)
    writer = imageio_ffmpeg.write_frames(
        str(path), (width, height), fps=fps, codec="libx264", pix_fmt_in="rgb24",
        pix_fmt_out="yuv420p", quality=None, macro_block_size=1, ffmpeg_log_level="error",
        output_params=["-vf", "vflip", "-preset", X264_PRESET, "-crf", str(X264_CRF),
                       "-movflags", "+faststart"])
    writer.send(None)
    render_s = 0.0
    try:
        for i in progress(range(len(times)), desc="rendering", unit="frame"):
            t0 = time.perf_counter()
            text = f"t = {times[i]:6.2f} s\n{label}" if overlay else ""
            rgb = r.frame(qpos[i], (centre_x[i], ground_z[i] + p.L), text)
            render_s += time.perf_counter() - t0
            writer.send(rgb)
        writer.close()
    finally:
        r.close()
    return RenderStats(frames=len(times), width=width, height=height, fps=fps,
                       render_s=render_s, total_s=time.perf_counter() - start)
