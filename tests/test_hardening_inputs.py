"""Hardening: a corpus of bad inputs to the real ``vcrw`` command line.

Every case must be answered by exactly one line on stderr ("vcrw: error: ...") and
exit code 2, with no traceback, and must leave nothing written half: an output path
named on the command line does not appear, and a file already there is unchanged.
Most cases run ``cli.main(argv)`` in this process (they fail before any work);
a few go through the installed ``.venv/bin/vcrw`` to check the shell entry point too.
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from reference_solver.params import ParameterError, make_params
from vcrw_mj.cli import main
from waiting import HANG_S

VCRW = Path(sys.executable).with_name("vcrw")
#: Content of a file that was there before the command ran.
OLD = b"pre-existing content\n"


def _one_error_line(err: str) -> None:
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("vcrw: error: "), err
    assert len(lines[0]) > len("vcrw: error: ") + 5, err


def _bad(argv, capsys, *must_contain):
    rc = main(argv)
    cap = capsys.readouterr()
    assert rc == 2, (argv, cap.err)
    _one_error_line(cap.err)
    assert cap.out == "", cap.out
    for word in must_contain:
        assert word in cap.err, (word, cap.err)
    return cap.err


# -- models, engines, parameter names and values ------------------------------------
BAD_PARAMS = [
    # (argv after "gait", words the message must hold)
    (["vcrw9"], ["vcrw9"]),
    (["VCRW2"], ["VCRW2"]),
    (["vcrw2", "--engine", "bullet"], ["bullet"]),
    (["vcrw2", "--set", "foo=1"], ["foo"]),
    (["vcrw2", "--set", "M=1"], ["'M'"]),                   # names are case-sensitive
    (["vcrw2", "--set", "L5=0.2"], ["L5", "vcrw3"]),        # VCRW3-only on VCRW2
    (["vcrw2", "--preset", "nope"], ["nope"]),
    (["vcrw2", "--set", "m=abc"], ["abc"]),
    (["vcrw2", "--set", "m=1,0"], ["1,0"]),
    (["vcrw2", "--set", "m="], ["not a number"]),
    (["vcrw2", "--set", "m=nan"], ["nan"]),
    (["vcrw2", "--set", "k=inf"], ["inf"]),
    (["vcrw2", "--set", "c=-inf"], ["-inf"]),
    (["vcrw2", "--set", "g=1e999"], ["1e999"]),
    (["vcrw2", "--slope", "nan"], ["slope"]),
    (["vcrw2", "--slope", "inf"], ["slope"]),
    (["vcrw2", "--slope", "abc"], ["abc"]),
    (["vcrw2", "--set", "m=-1"], ["m=-1"]),
    (["vcrw2", "--set", "m=0"], ["m=0"]),
    (["vcrw2", "--set", "a=0"], ["a=0"]),
    (["vcrw2", "--set", "a=-0.1"], ["a=-0.1"]),
    (["vcrw2", "--set", "L=0"], ["L=0"]),
    (["vcrw2", "--set", "L=-0.3"], ["L=-0.3"]),
    (["vcrw2", "--set", "b=0"], ["b=0"]),
    (["vcrw2", "--set", "b=-0.1"], ["b=-0.1"]),
    (["vcrw2", "--set", "b=0.31"], ["b=0.31", "L=0.3"]),     # b outside (0, L]
    (["vcrw2", "--set", "L=0.2", "--set", "b=0.25"], ["b=0.25", "L=0.2"]),
    (["vcrw2", "--set", "L0=-0.1"], ["L0=-0.1"]),
    (["vcrw2", "--set", "k=-200"], ["k=-200"]),
    (["vcrw2", "--set", "c=-1"], ["c=-1"]),
    (["vcrw2", "--set", "mu=-0.5"], ["mu=-0.5"]),
    (["vcrw2", "--set", "g=0"], ["g=0"]),
    (["vcrw2", "--slope", "0.5"], ["slope=0.5"]),           # beyond pi/8: cannot stand
    (["vcrw2", "--slope", "-0.4"], ["slope=-0.4"]),
    (["vcrw2", "--set", "slope=2"], ["slope=2"]),
    (["vcrw2", "--set", "theta1=1"], ["theta1=1"]),
    (["vcrw2", "--set", "omega0=50"], ["omega0=50"]),
    (["vcrw3", "--set", "m5=0"], ["m5=0"]),
    (["vcrw3", "--set", "I5=-1"], ["I5=-1"]),
    (["vcrw3", "--set", "d5=0.5"], ["d5=0.5", "L5"]),
    (["vcrw3", "--set", "theta5d=3"], ["theta5d=3"]),
    (["vcrw1", "--engine", "mujoco", "--method", "cycle"], ["cycle"]),
    (["vcrw1", "--method", "newton"], ["newton"]),
    (["vcrw3", "--liftoff", "bogus"], ["bogus"]),
    # valid for the exact model, refused by MuJoCo's compiler (inertia below mjMINVAL)
    (["vcrw2", "--engine", "mujoco", "--set", "a=1e-9"], ["MuJoCo", "inertia"]),
    (["vcrw1", "--engine", "mujoco", "--set", "m=1e-16"], ["MuJoCo", "mass"]),
    (["vcrw3", "--engine", "mujoco", "--set", "m5=1e-16"], ["MuJoCo", "mass"]),
]


@pytest.mark.parametrize("argv,words", BAD_PARAMS, ids=[" ".join(a) for a, _ in BAD_PARAMS])
def test_gait_bad_parameters(argv, words, capsys):
    _bad(["gait", *argv], capsys, *words)


@pytest.mark.parametrize("model,engine", [("vcrw1", "reference"), ("rw8", "reference"),
                                          ("vcrw3", "reference"), ("vcrw2", "mujoco")])
def test_an_unknown_name_is_answered_with_the_names_this_model_takes(model, engine, capsys):
    """What --set takes for this walker and engine, not every walker's parameters."""
    err = _bad(["gait", model, "--engine", engine, "--set", "foo=1"], capsys, "'foo'")
    listed = err.split(f"{model}'s: ")[1].split(";")[0].strip().split(", ")
    assert listed == list(make_params(model).as_dict(model)), err
    assert ("MuJoCo contact settings: version, timestep" in err) == (engine == "mujoco"), err


MALFORMED_SET = ["m", "=1", "m==1", " =2", "m=1=2"]


@pytest.mark.parametrize("text", MALFORMED_SET)
def test_malformed_set(text, capsys):
    _bad(["gait", "vcrw1", "--set", text], capsys)


def test_no_command_or_model(capsys):
    _bad([], capsys)
    _bad(["gait"], capsys)
    _bad(["fly", "vcrw1"], capsys, "fly")


@pytest.mark.parametrize("argv, unknown", [
    (["simulate", "vcrw1", "--bogus"], "--bogus"),
    (["mfpt", "vcrw2", "--sigma", "0.006", "--out", "never.csv", "--grid", "3"], "--grid 3"),
])
def test_an_unknown_option_names_its_command(argv, unknown, capsys):
    _bad(argv, capsys, f"vcrw: error: vcrw {argv[0]}: unrecognized arguments: {unknown}")


# -- simulate: durations and outputs ------------------------------------------------
@pytest.mark.parametrize("duration", ["0", "-1", "nan", "inf", "abc"])
def test_simulate_bad_duration_writes_nothing(duration, tmp_path, capsys):
    log, video = tmp_path / "run.mcap", tmp_path / "run.mp4"
    _bad(["simulate", "vcrw2", f"--duration={duration}", "--log", str(log),
          "--video", str(video)], capsys, "duration")
    assert not log.exists() and not video.exists()


def _targets(tmp_path: Path) -> dict[str, Path]:
    """Output paths that cannot be written, even by root: a missing folder, a regular
    file used as a folder, a directory used as a file, a place in /proc."""
    (tmp_path / "plain").write_bytes(OLD)
    (tmp_path / "adir").mkdir()
    return {"missing_folder": tmp_path / "no" / "such" / "out.x",
            "file_as_folder": tmp_path / "plain" / "out.x",
            "directory": tmp_path / "adir",
            "proc": Path("/proc/vcrw-hardening/out.x")}


@pytest.mark.parametrize("where", ["missing_folder", "file_as_folder", "directory", "proc"])
@pytest.mark.parametrize("option", ["--log", "--video"])
def test_simulate_unwritable_output(option, where, tmp_path, capsys):
    target = _targets(tmp_path)[where]
    _bad(["simulate", "vcrw2", "--duration", "0.2", option, str(target)], capsys,
         str(target))
    assert (tmp_path / "plain").read_bytes() == OLD
    assert sorted(os.listdir(tmp_path / "adir")) == []
    assert not target.is_file()


def test_simulate_duration_too_large_for_memory(tmp_path, capsys):
    """Samples stream to the log, but the run keeps its steps and events: 1e9 s would
    need terabytes for those alone."""
    log = tmp_path / "run.mcap"
    _bad(["simulate", "vcrw2", "--duration", "1e9", "--log", str(log)], capsys, "memory")
    assert not log.exists()


@pytest.mark.parametrize("name", ["v.txt", "v", "v.gif"])
def test_simulate_video_must_be_mp4_before_any_work(name, tmp_path, capsys):
    log = tmp_path / "run.mcap"
    _bad(["simulate", "vcrw1", "--duration", "0.2", "--log", str(log),
          "--video", str(tmp_path / name)], capsys, ".mp4")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("value", ["a=1e-300", "k=1e300", "mu=1e300", "c=1e300"])
@pytest.mark.parametrize("engine", ["reference", "mujoco"])
def test_simulate_extremes_with_outputs_never_crash(engine, value, tmp_path, capsys):
    """Valid but extreme values, with --log and --video: a walk (0), a classified
    failure (3, log and video of what there was, or a warning line when there was no
    sample at all) or MuJoCo's refusal to build (2, nothing written); no traceback."""
    log, video = tmp_path / "run.mcap", tmp_path / "run.mp4"
    rc = main(["simulate", "vcrw2", "--engine", engine, "--set", value, "--duration", "0.3",
               "--log", str(log), "--video", str(video)])
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.splitlines()) <= 1, err
    assert rc in (0, 2, 3), err
    if rc == 2:
        _one_error_line(err)
    if rc == 2 or "no log or video" in err:
        assert os.listdir(tmp_path) == []
    else:
        from vcrw_mj.outputs.mcap_log import read_log
        assert read_log(log).trajectory is not None and video.stat().st_size > 0


def test_bad_input_leaves_an_existing_log_unchanged(tmp_path, capsys):
    log, video = tmp_path / "old.mcap", tmp_path / "old.mp4"
    log.write_bytes(OLD)
    video.write_bytes(OLD)
    for extra in (["--set", "foo=1"], ["--set", "b=0.9"], ["--engine", "ode"],
                  ["--set", "mu=bad"]):
        _bad(["simulate", "vcrw1", "--duration", "0.2", "--log", str(log),
              "--video", str(video), *extra], capsys)
    # a good log path with a bad video path: the log is not written either
    _bad(["simulate", "vcrw1", "--duration", "0.2", "--log", str(log),
          "--video", str(tmp_path / "no" / "v.mp4")], capsys)
    assert log.read_bytes() == OLD and video.read_bytes() == OLD
    assert sorted(os.listdir(tmp_path)) == ["old.mcap", "old.mp4"]


# -- sweep: lists, ranges, grids, jobs, output ----------------------------------------
BAD_SWEEP = [
    (["--b", "0.2,,0.3"], "malformed"),
    (["--b", ""], "malformed"),
    (["--b", "0.2,x"], "'x'"),
    (["--b", "nan"], "nan"),
    (["--b", "0.1:0.3"], "START:STOP:N"),
    (["--b", "0.1:0.3:2:4"], "START:STOP:N"),
    (["--b", "0.5"], "b=0.5"),
    (["--b", "0:0.2:3"], "b=0"),
    (["--slope", "0.1:0.2:x"], "integer"),
    (["--slope", "0.1:0.2:0"], "at least 1"),
    (["--slope", "0.1:0.2:-3"], "at least 1"),
    (["--slope", "0.1:0.2:2.5"], "integer"),
    (["--slope", "inf:0.2:3"], "inf"),
    (["--slope", "0.1:0.9:3"], "slope=0.5"),
    (["--slope", "0.1,1e400"], "1e400"),
    (["--grid", "foo=1"], "foo"),
    (["--grid", "k"], "NAME=LIST"),
    (["--grid", "k=1:2"], "START:STOP:N"),
    (["--grid", "k=-5,10"], "k=-5"),
    (["--grid", "c=nan"], "nan"),
    (["--jobs", "0"], "jobs"),
    (["--jobs", "-2"], "jobs"),
    (["--jobs", "two"], "two"),
    (["--grid", "L5=0.1,0.2"], "vcrw3"),
    (["--grid", "b=0.2,0.3"], "swept twice"),
    (["--grid", "slope=0.1,0.2"], "swept twice"),
    (["--set", "k=nan"], "nan"),
    (["--set", "foo=1"], "foo"),
    (["--preset", "nope"], "nope"),
    (["--engine", "ode"], "ode"),
]


@pytest.mark.parametrize("extra,word", BAD_SWEEP, ids=[" ".join(a) for a, _ in BAD_SWEEP])
def test_sweep_bad_ranges_leave_the_table_unchanged(extra, word, tmp_path, capsys):
    out = tmp_path / "table.csv"
    out.write_bytes(OLD)
    argv = ["sweep", "vcrw2", "--b", "0.2", "--slope", "0.1", "--out", str(out)]
    for i in range(0, len(extra), 2):      # the corpus entry replaces the default
        if extra[i] in argv:
            argv[argv.index(extra[i]) + 1] = extra[i + 1]
        else:
            argv += extra[i:i + 2]
    _bad(argv, capsys, word)
    assert out.read_bytes() == OLD
    assert sorted(os.listdir(tmp_path)) == ["table.csv"]


@pytest.mark.parametrize("address,env", [("nonsense", None), ("tcp://", None),
                                          (None, "no-port-here"),
                                          ("tcp://127.0.0.1:1", None)],   # refused: 10 s
                         ids=["malformed", "empty_host", "env_malformed", "unreachable"])
def test_sweep_bad_dask_scheduler_writes_nothing(address, env, tmp_path, capsys, monkeypatch):
    from vcrw_mj.studies.executors import SCHEDULER_ENV
    if env is not None:
        monkeypatch.setenv(SCHEDULER_ENV, env)
    argv = ["sweep", "vcrw2", "--b", "0.2", "--slope", "0.1", "--executor", "dask",
            "--out", str(tmp_path / "t.csv")]
    if address is not None:
        argv += ["--scheduler", address]
    _bad(argv, capsys, "Dask scheduler")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("command", [
    ["sweep", "vcrw2", "--b", "0.2", "--slope", "0.1"],
    ["mfpt", "vcrw2", "--sigma", "0.006", "--trials", "5", "--max-steps", "20"]])
def test_a_port_that_accepts_but_does_not_answer_is_refused(command, tmp_path, capsys):
    """A web server's port, or the dashboard's, accepts the connection and then says
    nothing; Dask's own Client waits there for ever (dask/distributed#8071). A socket
    that listens and never answers is such a port (the kernel accepts for it)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(4)
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
        _bad([*command, "--executor", "dask", "--scheduler", address,
              "--out", str(tmp_path / "t.csv")], capsys, "does not answer")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("where", ["missing_folder", "file_as_folder", "directory", "proc"])
def test_sweep_unwritable_out(where, tmp_path, capsys):
    target = _targets(tmp_path)[where]
    _bad(["sweep", "vcrw2", "--b", "0.2", "--slope", "0.1", "--out", str(target)], capsys,
         str(target))
    assert (tmp_path / "plain").read_bytes() == OLD
    assert os.listdir(tmp_path / "adir") == []


@pytest.mark.parametrize("where", ["file_as_folder", "plain_file", "proc"])
def test_figures_unwritable_out(where, tmp_path, capsys):
    t = _targets(tmp_path)
    target = {"file_as_folder": t["file_as_folder"], "plain_file": tmp_path / "plain",
              "proc": t["proc"]}[where]
    _bad(["figures", "--out", str(target)], capsys, str(target))
    assert (tmp_path / "plain").read_bytes() == OLD


def test_demo_unwritable_out(tmp_path, capsys):
    (tmp_path / "plain").write_bytes(OLD)
    _bad(["demo", "--out", str(tmp_path / "plain" / "demo")], capsys, "plain")
    _bad(["demo", "--out", "/proc/vcrw-hardening"], capsys, "/proc")
    assert (tmp_path / "plain").read_bytes() == OLD


# -- render and the log reader: missing, corrupt and truncated MCAP ---------------------
@pytest.fixture(scope="module")
def small_log(tmp_path_factory) -> Path:
    """A real 0.3 s reference log (a few sample blocks, several chunks)."""
    from reference_solver import engine
    from vcrw_mj.outputs.mcap_log import write_run
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    run = engine.simulate("vcrw1", make_params("vcrw1"), 0.3)
    write_run(run, path)
    return path


def _corrupt(good: Path, dest: Path, how: str) -> Path:
    data = bytearray(good.read_bytes())
    if how == "missing":
        return dest
    if how == "empty":
        data = bytearray()
    elif how == "text":
        data = bytearray(b"t,x\n0,1\n")
    elif how == "magic_only":
        data = data[:8]
    elif how == "head_cut":
        data = data[:64]
    elif how == "garbage_after_magic":
        data = data[:8] + bytearray(np.random.default_rng(0).integers(0, 256, 4096,
                                                                      dtype=np.uint8))
    elif how == "zeroed_middle":
        mid = len(data) // 2
        data[mid - 2048:mid + 2048] = bytes(4096)
    dest.write_bytes(bytes(data))
    return dest


@pytest.mark.parametrize("how", ["missing", "empty", "text", "magic_only", "head_cut",
                                 "garbage_after_magic", "zeroed_middle"])
def test_render_refuses_corrupt_logs(how, small_log, tmp_path, capsys):
    log = _corrupt(small_log, tmp_path / f"{how}.mcap", how)
    video = tmp_path / "out.mp4"
    video.write_bytes(OLD)
    _bad(["render", str(log), "-o", str(video)], capsys)
    assert video.read_bytes() == OLD


@pytest.mark.parametrize("where", ["missing_folder", "file_as_folder", "directory", "proc"])
def test_render_unwritable_output(where, small_log, tmp_path, capsys):
    target = _targets(tmp_path)[where]
    _bad(["render", str(small_log), "-o", str(target)], capsys, str(target))


def test_reader_never_returns_silently_wrong_numbers(small_log, tmp_path):
    """Flip one byte at 64 places spread over the file: read_log either raises its
    one-line LogError, or returns samples that equal the original's (all of them, or a
    prefix with a PartialLogWarning). No other exception, no silently changed value."""
    from vcrw_mj.outputs.mcap_log import LogError, PartialLogWarning, read_log
    good = read_log(small_log).trajectory
    data = small_log.read_bytes()
    outcomes = {"error": 0, "full": 0, "prefix": 0}
    for at in np.linspace(8, len(data) - 1, 64).astype(int):
        bad = bytearray(data)
        bad[at] ^= 0x5A
        path = tmp_path / "flip.mcap"
        path.write_bytes(bytes(bad))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                run = read_log(path)
            except LogError as e:
                assert "\n" not in str(e)
                outcomes["error"] += 1
                continue
        tr = run.trajectory
        n = len(tr.t)
        partial = any(issubclass(w.category, PartialLogWarning) for w in caught)
        assert n == len(good.t) or (partial and 0 < n < len(good.t)), at
        for name in ("t", "q", "qd", "foot_force", "spring_length", "spring_force"):
            np.testing.assert_array_equal(getattr(tr, name), getattr(good, name)[:n],
                                          err_msg=f"byte {at}: {name} changed silently")
        outcomes["prefix" if n < len(good.t) else "full"] += 1
    assert outcomes["error"] > 0, outcomes


# -- MJCF: the package builds its own models; the Python API's errors ---------------------
def test_model_name_that_is_a_path_is_refused():
    """``vcrw_mj.engine.model.build`` takes a model name, not a path: a user cannot point the
    package at another MJCF file (no option, no environment variable)."""
    from vcrw_mj.engine.model import build
    p = make_params("vcrw2")
    for name in ("models/vcrw2.xml", "/tmp/x.xml", "vcrw4"):
        with pytest.raises(ParameterError, match="unknown model"):
            build(name, p)


@pytest.mark.parametrize("content, says", [
    (None, "does not exist"), ("<mujoco><worldbody><body>", "does not parse"),
    ("not xml at all", "does not parse"),
    ("<mujoco><worldbody/></mujoco>", "it has no body named 'limb1'")],
    ids=["missing", "truncated", "not-xml", "foreign"])
def test_missing_or_broken_mjcf_is_one_line_and_exit_2(content, says, tmp_path,
                                                        monkeypatch, capsys):
    """$VCRW_MODEL_DIR points the MuJoCo engine at a user's folder of MJCF files: a
    missing, unparsable or foreign file there is bad input naming the file."""
    from vcrw_mj.engine.model import MODEL_DIR_ENV
    if content is not None:
        (tmp_path / "vcrw2.xml").write_text(content)
    monkeypatch.setenv(MODEL_DIR_ENV, str(tmp_path))
    rc = main(["gait", "vcrw2", "--engine", "mujoco"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert str(tmp_path / "vcrw2.xml") in err[0] and says in err[0]


def test_a_copied_model_folder_is_used(tmp_path, monkeypatch):
    """The same files in another folder give the same model."""
    import shutil

    from vcrw_mj.engine import names
    from vcrw_mj.engine.model import MODEL_DIR_ENV, build
    for f in names.MODEL_DIR.glob("*.xml"):
        shutil.copy(f, tmp_path)
    p = make_params("vcrw2")
    here = build("vcrw2", p)
    monkeypatch.setenv(MODEL_DIR_ENV, str(tmp_path))
    there = build("vcrw2", p)
    assert here.nbody == there.nbody and (here.body_mass == there.body_mass).all()


# -- the installed command, from the shell ----------------------------------------------
SHELL_CASES = [
    ["gait", "vcrw2", "--set", "m=nan"],
    ["gait", "vcrw2", "--engine", "mujoco", "--set", "b=0"],
    ["simulate", "vcrw1", "--duration", "inf"],
    ["simulate", "vcrw1", "--duration", "0.1", "--log", "/proc/vcrw/x.mcap"],
    ["sweep", "vcrw2", "--b", "0.2", "--slope", "0.1:0.2", "--out", "x.csv"],
    ["render", "missing.mcap", "-o", "x.mp4"],
]


@pytest.mark.parametrize("argv", SHELL_CASES, ids=[" ".join(a) for a in SHELL_CASES])
def test_installed_command(argv, tmp_path):
    assert VCRW.exists(), VCRW
    proc = subprocess.run([str(VCRW), *argv], cwd=tmp_path, capture_output=True,
                          text=True, timeout=HANG_S)
    assert proc.returncode == 2, proc.stderr
    _one_error_line(proc.stderr)
    assert proc.stdout == ""
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("address", ["tcp://", "nonsense", "no-port-here", "tcp://host:x",
                                     "udp://h:1", "tcp://h:1/path", "tcp://:8786"])
def test_malformed_scheduler_address_refused_before_dask(address):
    from vcrw_mj.studies.executors import ExecutorError, check_scheduler_address
    with pytest.raises(ExecutorError, match="malformed Dask scheduler address"):
        check_scheduler_address(address)


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:8786", "10.0.0.2:8786",
                                     "tls://sched.example:8786"])
def test_wellformed_scheduler_address_accepted(address):
    from vcrw_mj.studies.executors import check_scheduler_address
    assert check_scheduler_address(address).split("://", 1)[1] == address.split("://")[-1]


def test_dask_client_start_failure_of_any_type_is_one_line(tmp_path, capsys, monkeypatch):
    """Dask's client can fail to start its IO loop with an AssertionError on a busy
    machine; the sweep must still end in one line, exit 2, nothing written."""
    import dask.distributed

    from vcrw_mj.studies import executors

    def broken_client(*args, **kwargs):
        raise AssertionError("loop is None")
    monkeypatch.setattr(dask.distributed, "Client", broken_client)
    # past the handshake probe (tested on its own): the scheduler answers, Client breaks
    monkeypatch.setattr(executors, "check_scheduler_answers", lambda address: None)
    _bad(["sweep", "vcrw2", "--b", "0.2", "--slope", "0.1", "--executor", "dask",
          "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "t.csv")],
         capsys, "Dask scheduler", "AssertionError")
    assert os.listdir(tmp_path) == []
