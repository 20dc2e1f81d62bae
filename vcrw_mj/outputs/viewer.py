"""MuJoCo's interactive viewer on a walker, or replaying a log, at real time.

``view_walker`` walks a model from its keyframe ``start`` in MuJoCo (VCRW3 under the
paper's controller, installed as MuJoCo's control callback); ``view_log`` poses the
model from a log of either engine, sample by sample at the log's own clock. Both use
mujoco.viewer's passive window (mouse: rotate, zoom, pan as in MuJoCo's viewer) and
keep their own real-time clock:

- space pauses and resumes;
- backspace starts over (the walker from ``start``, the log from its first sample).

The window needs a display (on a server: under Xvfb). ``duration`` closes it after
that much simulated or replayed time [s]; without it the window stays until closed,
and a log's last frame stays on screen.
"""
from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
import warnings
from pathlib import Path

from reference_solver.errors import InputError
from reference_solver.params import Params

#: Redraws per second of wall time.
FRAME_RATE = 60.0
#: Camera: side view (looking along +y) that follows frame 1, as the videos do.
CAMERA_AZIMUTH, CAMERA_ELEVATION, CAMERA_DISTANCE = 90.0, -12.0, 2.0
#: Most simulated time one redraw of a walk may catch up [s]: slower than real time,
#: the walk slows down instead of freezing the window.
MAX_CATCH_UP_S = 4.0 / FRAME_RATE
#: How long closing waits for the window's thread to finish [s].
CLOSE_TIMEOUT_S = 5.0
#: GLFW key codes of the viewer's own keys (pause, restart).
KEY_SPACE, KEY_BACKSPACE = 32, 259


def check_display(command: str = "vcrw view ...") -> None:
    """A window needs a display: refuse at once, in one line, where there is none
    (MuJoCo's viewer would end the process). ``command``: what to run under Xvfb."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise InputError("the viewer needs a display and DISPLAY is not set (on a "
                         f"server, run it under Xvfb: xvfb-run {command})")
    import glfw               # the library MuJoCo's viewer opens its window with
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")       # GLFW's own message about the display
        ready = glfw.init()
    if not ready:
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or "the display"
        raise InputError(f"the viewer cannot open the display {where} (is its X server "
                         f"running? on a server, run it under Xvfb: xvfb-run {command})")


def track_camera(viewer, m) -> None:
    """Point the viewer's camera at frame 1 from the side, following it."""
    import mujoco

    from vcrw_mj.engine import names
    # frame 1's root body: limb 1, or rw8's one rigid wheel
    root = next(b for b in (names.LIMB_BODIES[0], names.WHEEL_BODY)
                if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) >= 0)
    with viewer.lock():
        viewer.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        viewer.cam.trackbodyid = m.body(root).id
        viewer.cam.azimuth, viewer.cam.elevation = CAMERA_AZIMUTH, CAMERA_ELEVATION
        viewer.cam.distance = CAMERA_DISTANCE


class _Keys:
    """Space and backspace, from the viewer's key callback (its own thread)."""

    def __init__(self):
        self.paused = False
        self.restart = False

    def __call__(self, key: int) -> None:
        if key == KEY_SPACE:
            self.paused = not self.paused
        elif key == KEY_BACKSPACE:
            self.restart = True


@contextlib.contextmanager
def _window(m, d, keys: _Keys):
    """mujoco.viewer's passive window, closed and its UI thread finished on exit (the
    thread is a daemon: left running, it can draw into a destroyed window as the
    interpreter exits, and crash it)."""
    import mujoco.viewer
    before = set(threading.enumerate())
    viewer = mujoco.viewer.launch_passive(m, d, key_callback=keys)
    ui = set(threading.enumerate()) - before
    try:
        track_camera(viewer, m)
        yield viewer
    finally:
        viewer.close()
        for thread in ui:
            thread.join(timeout=CLOSE_TIMEOUT_S)


def _loop(viewer, keys: _Keys, advance, restart, duration: float | None,
          catch_up: float = float("inf")) -> None:
    """Real-time loop: ``advance(t)`` brings the scene to time t (returns False at the
    end of what there is to show); ``restart()`` goes back to t = 0. ``catch_up`` caps
    the time one redraw may advance [s]: a simulation slower than real time then slows
    down instead of freezing the window (a replay has nothing to compute)."""
    t = 0.0
    wall = time.perf_counter()
    more = True
    while viewer.is_running():
        frame_start = time.perf_counter()
        if keys.restart:
            keys.restart = False
            with viewer.lock():
                restart()
            t, more = 0.0, True
        elif not keys.paused:          # the clock runs on after the end of a log
            t += min(frame_start - wall, catch_up)
            if duration is not None and t >= duration:
                t = duration
            if more:
                with viewer.lock():
                    more = advance(t)
            if duration is not None and t >= duration:
                break
        wall = frame_start
        viewer.sync()
        time.sleep(max(0.0, 1.0 / FRAME_RATE - (time.perf_counter() - frame_start)))


def view_walker(model: str, p: Params, contact=None, duration: float | None = None) -> None:
    """The walker from its keyframe ``start`` in MuJoCo's viewer (VCRW3 controlled)."""
    import mujoco

    from vcrw_mj.engine import control, names
    from vcrw_mj.engine import model as vm
    from vcrw_mj.engine.contact import default_for

    check_display()
    m = vm.build(model, p, default_for(model) if contact is None else contact)
    d = mujoco.MjData(m)
    key = m.key(names.START_KEY).id

    def restart():
        mujoco.mj_resetDataKeyframe(m, d, key)
        mujoco.mj_forward(m, d)

    def advance(t: float) -> bool:
        while d.time < t:
            mujoco.mj_step(m, d)
        return True

    restart()
    if m.nu:
        control.install(m, p)
    keys = _Keys()
    try:
        with _window(m, d, keys) as viewer:
            _loop(viewer, keys, advance, restart, duration, MAX_CATCH_UP_S)
    finally:
        if m.nu:
            control.uninstall()


def view_log(path: str | Path, duration: float | None = None) -> None:
    """Replay a log of either engine in MuJoCo's viewer at the log's clock."""
    import mujoco
    import numpy as np

    from vcrw_mj.engine import model as vm

    from .mcap_log import LogError, read_log

    try:
        run = read_log(path)
    except LogError as e:
        raise InputError(str(e)) from None
    tr = run.trajectory
    if tr is None or len(tr.t) == 0:
        raise InputError(f"{path} holds no samples to replay")
    check_display()
    p = Params().with_values(**run.params)
    m = vm.build(run.model, p)
    d = mujoco.MjData(m)
    qpos = vm.qpos_from_paper(run.model, tr.q)
    t0 = float(tr.t[0])

    def show(i: int) -> None:
        if np.isfinite(qpos[i]).all():
            d.qpos[:] = qpos[i]
            d.time = float(tr.t[i])
            mujoco.mj_fwdPosition(m, d)

    def advance(t: float) -> bool:
        i = int(np.searchsorted(tr.t, t0 + t, side="right")) - 1
        show(min(max(i, 0), len(tr.t) - 1))
        return i < len(tr.t) - 1

    show(0)
    keys = _Keys()
    with _window(m, d, keys) as viewer:
        _loop(viewer, keys, advance, lambda: show(0), duration)
