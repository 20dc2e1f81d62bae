"""Command-line edge cases of the streams and of repeated options."""
import subprocess
import sys

import pytest

from vcrw_mj.cli import EXIT_BROKEN_PIPE, main
from waiting import HANG_S


@pytest.mark.parametrize("argv", [["gait", "vcrw2", "--set", "m=1", "--set", "m=2"],
                                  ["gait", "vcrw2", "--engine", "mujoco",
                                   "--set", "timestep=1e-3", "--set", "timestep=2e-3"],
                                  ["sweep", "vcrw2", "--set", "k=1", "--set", "k=2",
                                   "--out", "{tmp}/never-written.csv"]])
def test_a_parameter_set_twice_is_refused(argv, capsys, tmp_path):
    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    assert list(tmp_path.iterdir()) == []
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "given twice" in err[0]


def test_a_closed_pipe_ends_quietly():
    """`vcrw ... | head`: the reader left; no traceback, the shell's SIGPIPE status."""
    proc = subprocess.Popen([sys.executable, "-m", "vcrw_mj.cli", "gait", "vcrw2", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=HANG_S) == EXIT_BROKEN_PIPE
    assert "Traceback" not in err


@pytest.mark.parametrize("model", ["vcrw2", "vcrw3"])
def test_a_recording_too_large_for_memory_is_refused_before_work(model, capsys):
    """The command keeps no samples (they stream to the log), but every step and
    event: 1e9 s of them does not fit."""
    assert main(["simulate", model, "--engine", "mujoco", "--duration", "1e9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "GiB of steps and events in memory" in err[0]


@pytest.mark.parametrize("module", ["vcrw_mj", "vcrw_mj.cli"])
def test_python_dash_m_gives_the_same_one_line_errors(module, tmp_path):
    """A subcommand module's error (render's missing log) is one line either way."""
    r = subprocess.run([sys.executable, "-m", module, "render", str(tmp_path / "missing.mcap"),
                        "-o", str(tmp_path / "x.mp4")], capture_output=True, text=True,
                       timeout=HANG_S, cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_sweep_says_contact_settings_are_not_taken(capsys, tmp_path):
    assert main(["sweep", "vcrw2", "--engine", "mujoco", "--set", "timestep=5e-4",
                 "--out", str(tmp_path / "never-written.csv")]) == 2
    assert list(tmp_path.iterdir()) == []
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "contact settings are for vcrw gait and simulate" in err[0]
