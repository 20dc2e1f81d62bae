"""Output files: a command never loses a file that was already at its path, refuses
paths it cannot honour before any work, and reads a log's window only as asked."""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

from reference_solver import engine as reference
from reference_solver.params import make_params
from vcrw_mj.outputs.mcap_log import LogWriter, PartialLogWarning, read_log

#: A profile 2 m long: VCRW1 walks off its end after about 2 s (bad input).
SHORT = "x,z\n-1,0\n0,0\n0.5,0\n1,0\n"


def _vcrw(*args, cwd):
    return subprocess.run([sys.executable, "-m", "vcrw_mj", *args], capture_output=True,
                          text=True, cwd=cwd, env={**os.environ, "MUJOCO_GL": "egl"})


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def old_files(tmp_path_factory):
    """A log and a video of an earlier run, as a user would have them."""
    folder = tmp_path_factory.mktemp("old")
    r = _vcrw("simulate", "vcrw1", "--duration", "1", "--log", "old.mcap", "--video",
              "old.mp4", cwd=folder)
    assert r.returncode == 0, r.stderr
    return folder / "old.mcap", folder / "old.mp4"


def _copies(old_files, tmp_path):
    out = []
    for src in old_files:
        dst = tmp_path / f"run{src.suffix}"
        dst.write_bytes(src.read_bytes())
        out.append(dst)
    return out


def test_bad_input_found_during_the_run_keeps_the_old_files(old_files, tmp_path):
    """A profile too short for the walk is found after the log and the video have
    begun: the command ends with exit 2 and the files that were there stay, byte for
    byte, with nothing beside them."""
    (tmp_path / "short.csv").write_text(SHORT)
    log, video = _copies(old_files, tmp_path)
    before = _digest(log), _digest(video)
    r = _vcrw("simulate", "vcrw1", "--duration", "10", "--terrain", "file:short.csv",
              "--log", "run.mcap", "--video", "run.mp4", cwd=tmp_path)
    assert r.returncode == 2 and "too short for this walk" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert (_digest(log), _digest(video)) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap", "run.mp4", "short.csv"]


def test_a_finished_run_replaces_the_old_files(old_files, tmp_path):
    log, video = _copies(old_files, tmp_path)
    before = _digest(log), _digest(video)
    r = _vcrw("simulate", "vcrw1", "--duration", "2", "--log", "run.mcap", "--video",
              "run.mp4", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert _digest(log) != before[0] and _digest(video) != before[1]
    run = read_log(log)
    assert run.duration == pytest.approx(2.0) and run.trajectory.t[-1] == pytest.approx(2.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap", "run.mp4"]


def test_rendering_a_corrupt_log_keeps_the_old_video(old_files, tmp_path):
    """The chunk whose CRC fails comes after frames were drawn: exit 2, and the video
    that was at the path is still the old one."""
    log, video = _copies(old_files, tmp_path)
    raw = bytearray(log.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (tmp_path / "corrupt.mcap").write_bytes(bytes(raw))
    before = _digest(video)
    r = _vcrw("render", "corrupt.mcap", "-o", "run.mp4", cwd=tmp_path)
    assert r.returncode == 2 and "crc" in r.stderr.lower()
    assert _digest(video) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["corrupt.mcap", "run.mcap",
                                                          "run.mp4"]


@pytest.mark.parametrize("args, words", [
    (["--log", ""], "file name is empty"),
    (["--video", ""], "file name is empty"),
    (["--log", "", "--log-rate", "full"], "file name is empty"),
    (["--log", "same.mp4", "--video", "./same.mp4"], "cannot be one file"),
])
def test_output_paths_that_cannot_be_honoured_are_refused(tmp_path, args, words):
    r = _vcrw("simulate", "vcrw2", "--duration", "1", *args, cwd=tmp_path)
    assert r.returncode == 2 and words in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_windows_beyond_any_log_time_read_nothing(old_files):
    log = old_files[0]
    for start in (float("inf"), 1e300, 1e10):
        run = read_log(log, start=start)
        assert len(run.trajectory.t) == 0 and not run.trajectory.events and not run.steps
    whole = read_log(log)
    run = read_log(log, end=float("inf"))
    assert len(run.trajectory.t) == len(whole.trajectory.t) > 0
    assert len(run.steps) == len(whole.steps) > 0


@pytest.mark.parametrize("bad", [float("nan"), "1", True])
def test_a_window_that_is_not_a_time_is_a_value_error(old_files, bad):
    with pytest.raises(ValueError, match="must be a time in seconds"):
        read_log(old_files[0], start=bad)
    with pytest.raises(ValueError, match="must be a time in seconds"):
        read_log(old_files[0], end=bad)


def test_render_of_a_window_after_the_log_is_one_line(old_files, tmp_path):
    r = _vcrw("render", str(old_files[0]), "-o", "clip.mp4", "--start", "1e300",
              cwd=tmp_path)
    assert r.returncode == 2 and "has no samples between" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_a_cut_log_says_where_its_events_and_steps_end(tmp_path):
    """An engine hands its events and steps to the log after the samples they fall
    in, so a writer killed mid-run can leave samples past its last event: the
    warning gives both times."""
    p = make_params("vcrw1")
    run = reference.simulate("vcrw1", p, 6.0)
    tr = run.trajectory
    path = tmp_path / "cut.mcap"
    w = LogWriter(path, "vcrw1", "reference", p.as_dict("vcrw1"), chunk_size=16 * 1024)
    half = int(np.searchsorted(tr.t, 3.0))
    fields = (tr.t, tr.q, tr.qd, tr.foot_force, tr.spring_length, tr.spring_force)
    w.samples(*(a[:half] for a in fields))
    for ev in tr.events:
        if ev.t < tr.t[half - 1]:
            w.event(ev)
    w.samples(*(a[half:] for a in fields))
    # the writer is abandoned here, as by SIGKILL: no close, no summary
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cut = read_log(path)
    message = " ".join(str(c.message) for c in caught if c.category is PartialLogWarning)
    last_event = max(e.t for e in cut.trajectory.events)
    assert cut.trajectory.t[-1] > 4.0 and last_event < 3.0
    assert f"up to t = {cut.trajectory.t[-1]:.6g} s" in message
    assert f"its events and steps up to t = {last_event:.6g} s" in message


def test_a_window_is_exact_to_below_a_nanosecond(old_files):
    """Records are read by their log time, whole nanoseconds; the window holds those
    whose own time lies in it, on either side."""
    log = old_files[0]
    whole = read_log(log)
    ev = whole.trajectory.events[len(whole.trajectory.events) // 2]
    st = whole.steps[len(whole.steps) // 2]
    after = read_log(log, start=ev.t + 1e-10)
    assert all(e.t >= ev.t + 1e-10 for e in after.trajectory.events)
    assert ev.t in [e.t for e in read_log(log, start=ev.t).trajectory.events]
    end = st.t0 + st.T
    before = read_log(log, end=end - 1e-10)
    assert all(s.t0 + s.T <= end - 1e-10 for s in before.steps)
    assert end in [s.t0 + s.T for s in read_log(log, end=end).steps]
