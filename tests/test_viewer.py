"""``vcrw view``: MuJoCo's viewer on a walker and on a log, in a virtual display."""
from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from vcrw_mj.outputs import viewer
from waiting import HANG_S
from xdisplay import screenshot, walker_on_sky, xvfb

#: A drawn scene has at least this many pixels of sky and of each frame's colour.
MIN_PIXELS = {"sky": 5000, "orange": 100, "blue": 100}


def _vcrw(*args, env=None, **kw):
    return subprocess.Popen([sys.executable, "-m", "vcrw_mj", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _watch(args: list[str], duration: float):
    """Run ``vcrw view ... --duration`` in Xvfb; returns (counts of the first drawn
    screenshot, exit code, stderr, wall time)."""
    with xvfb() as display:
        env = {**os.environ, "DISPLAY": display}
        start = time.perf_counter()
        proc = _vcrw("view", *args, "--duration", str(duration), env=env)
        counts = {}
        try:
            # the event: a screenshot with the walker drawn (or the viewer gone)
            while proc.poll() is None:
                assert time.perf_counter() - start < HANG_S, "the viewer hangs"
                time.sleep(0.5)
                counts = walker_on_sky(screenshot(display))
                if all(counts[k] >= n for k, n in MIN_PIXELS.items()):
                    break
            _, err = proc.communicate(timeout=HANG_S)
        finally:
            if proc.poll() is None:
                proc.kill()
        return counts, proc.returncode, err, time.perf_counter() - start


@pytest.mark.slow
def test_view_vcrw3_shows_the_walker_and_closes_after_its_duration():
    counts, rc, err, wall = _watch(["vcrw3"], 8.0)
    assert all(counts[k] >= n for k, n in MIN_PIXELS.items()), (counts, rc, err[-2000:], wall)
    assert rc == 0, err
    assert wall >= 8.0          # real time: 8 s of walking take at least 8 s


@pytest.mark.slow
def test_view_replays_a_log(tmp_path):
    from vcrw_mj import api
    from vcrw_mj.outputs.mcap_log import write_run
    log = tmp_path / "walk.mcap"
    write_run(api.simulate("vcrw2", 3.0), log)         # the reference engine's log
    counts, rc, err, wall = _watch([str(log)], 8.0)     # the last frame stays
    assert all(counts[k] >= n for k, n in MIN_PIXELS.items()), (counts, rc, err[-2000:])
    assert rc == 0, err
    assert wall >= 8.0


@pytest.mark.parametrize("args, message", [
    (["vcrw2"], "needs a display"),
    (["vcrw2", "--engine", "reference"], "invalid choice"),
    (["vcrw9"], "unknown model"),
    (["missing.mcap"], "cannot read log"),
    (["vcrw2", "--duration", "-1"], "positive finite"),
])
def test_view_refuses_in_one_line(args, message):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = _vcrw("view", *args, env=env)
    out, err = proc.communicate(timeout=HANG_S)
    assert proc.returncode == 2
    assert message in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.slow
def test_view_rw8_follows_its_one_rigid_wheel():
    """rw8 has no limb bodies (one body, 'wheel'): the camera tracks the wheel (it
    raised KeyError 'limb1')."""
    counts, rc, err, _ = _watch(["rw8"], 2.0)
    assert rc == 0, err
    assert counts["sky"] >= MIN_PIXELS["sky"], counts


def test_a_display_that_cannot_be_opened_is_one_line():
    """DISPLAY names no X server: one line and exit 2 (GLFW's messages and exit 1,
    and a MUJOCO_LOG.TXT, before)."""
    env = {**os.environ, "DISPLAY": ":987"}
    env.pop("WAYLAND_DISPLAY", None)
    proc = _vcrw("view", "vcrw2", "--duration", "1", env=env)
    _, err = proc.communicate(timeout=HANG_S)
    assert proc.returncode == 2 and "cannot open the display :987" in err, err
    assert len(err.strip().splitlines()) == 1


class _FakeViewer:
    """Stands in for mujoco.viewer's handle: runs for a number of redraws."""

    def __init__(self, frames: int, keys: viewer._Keys, press: dict[int, int]):
        self.frames, self.keys, self.press = frames, keys, press
        self.synced = 0

    def is_running(self):
        return self.synced < self.frames

    def lock(self):
        import contextlib
        return contextlib.nullcontext()

    def sync(self):
        self.synced += 1
        if self.synced in self.press:
            self.keys(self.press[self.synced])


def test_space_pauses_and_backspace_restarts(monkeypatch):
    """The loop's clock: it stands still while paused, goes back to 0 on backspace."""
    monkeypatch.setattr(viewer, "FRAME_RATE", 1000.0)
    keys = viewer._Keys()
    shown: list[float] = []
    restarts = []
    fake = _FakeViewer(60, keys, {10: viewer.KEY_SPACE, 30: viewer.KEY_SPACE,
                                  40: viewer.KEY_BACKSPACE})
    # (advance always answers "more to show": a log's end is the next test)
    viewer._loop(fake, keys, lambda t: shown.append(t) or True,
                 lambda: restarts.append(len(shown)), None)
    # frames 11..30 paused: no advance; the restart came after frame 40
    assert len(shown) == 60 - 20 - 1
    assert restarts == [len(shown) - 19]
    assert shown[restarts[0]] < shown[restarts[0] - 1]          # the clock went back
    assert all(b >= a for a, b in zip(shown[:restarts[0] - 1], shown[1:restarts[0]]))


def test_duration_counts_past_the_end_of_a_log(monkeypatch):
    """A replay that reaches its last sample keeps the frame and still closes after
    its duration."""
    monkeypatch.setattr(viewer, "FRAME_RATE", 1000.0)
    keys = viewer._Keys()
    shown: list[float] = []
    fake = _FakeViewer(10 ** 6, keys, {})
    viewer._loop(fake, keys, lambda t: shown.append(t) or t < 0.01, lambda: None, 0.05)
    assert fake.synced < 10 ** 6                      # it closed by itself
    assert shown[-1] >= 0.01 and max(shown) < 0.05    # no advance after the end
