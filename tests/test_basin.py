"""vcrw basin: starts are classified against each engine's own gait, both planes, in
both engines; the table streams and resumes; bad input is refused before work."""
from __future__ import annotations

import csv

import numpy as np
import pytest

from reference_solver.params import make_params
from vcrw_mj import cli
from vcrw_mj.studies import basin


def _rows(path):
    with open(path, newline="") as f:
        return {(float(r["x"]), float(r["y"])): r for r in csv.DictReader(f)}


@pytest.mark.parametrize("engine", ["reference", "mujoco"])
def test_start_plane(tmp_path, monkeypatch, engine):
    monkeypatch.setenv("VCRW_PROGRESS", "0")
    out = tmp_path / "b.csv"
    # the default start converges; a slow start leaning back (theta1 < 0: limb 1 short of
    # the vertical over foot 1A) stops before its first vertical
    assert cli.main(["basin", "vcrw2", "--engine", engine, "--x=-0.3,0", "--y", "0.2,1.5",
                     "--steps", "25", "--jobs", "1", "--out", str(out)]) == 0
    rows = _rows(out)
    assert rows[(0.0, 1.5)]["status"] == "converged"
    assert float(rows[(0.0, 1.5)]["deviation"]) <= basin.TOLERANCE
    slow = rows[(-0.3, 0.2)]
    assert slow["status"] == "failed" and slow["failure_reason"] == "stopped"
    assert int(float(slow["failure_step"])) == 0
    assert (tmp_path / "b.png").stat().st_size > 0


def test_spring_plane_starts_and_resume(tmp_path, monkeypatch):
    monkeypatch.setenv("VCRW_PROGRESS", "0")
    p = make_params("vcrw2")
    q0, qd0 = basin.spring_start("vcrw2", p, 0.0, 0.0)
    q, qd = basin.spring_start("vcrw2", p, 0.2, -1.0)
    # frame 2 (limbs 2, 4) turned and slowed, frame 1 and every centre unchanged
    np.testing.assert_array_equal(q[[2, 8]], q0[[2, 8]])
    np.testing.assert_allclose(q[[5, 11]], q0[[5, 11]] + 0.2)
    np.testing.assert_allclose(qd[[5, 11]], qd0[[5, 11]] - 1.0)
    np.testing.assert_array_equal(q[0::3], q0[0::3])
    out = tmp_path / "s.csv"
    argv = ["basin", "vcrw2", "--plane", "springs", "--x=-0.2,0,0.2", "--y", "0",
            "--steps", "25", "--jobs", "1", "--out", str(out)]
    assert cli.main(argv) == 0
    first = _rows(out)
    assert first[(0.0, 0.0)]["status"] == "converged"
    # a second run has nothing left to do and changes nothing
    lines = out.read_text()
    assert cli.main(argv) == 0
    assert out.read_text() == lines
    assert set(first) == {(-0.2, 0.0), (0.0, 0.0), (0.2, 0.0)}


@pytest.mark.parametrize("argv, words", [
    (["--plane", "elsewhere"], "invalid choice"),
    (["--plane", "springs", "--x", "0.5"], "outside (-pi/8, pi/8)"),
    (["--x", "0.5"], "theta1"),
    (["--steps", "1"], "at least 2"),
    (["--x", "0,0"], "repeat"),
])
def test_bad_input(tmp_path, capsys, argv, words):
    assert cli.main(["basin", "vcrw1", *argv, "--out", str(tmp_path / "b.csv")]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("model, argv, words", [
    ("vcrw3", ["--x", "0", "--y", "1.5", "--steps", "3"], "does not take vcrw3"),
    ("rw8", ["--plane", "springs", "--steps", "3"], "rw8 has no springs"),
])
@pytest.mark.parametrize("engine", ["reference", "mujoco"])
def test_studies_a_walker_cannot_take_are_refused(tmp_path, capsys, model, argv, words,
                                                  engine):
    assert cli.main(["basin", model, "--engine", engine, *argv,
                     "--out", str(tmp_path / "b.csv")]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_every_outcome_has_its_own_colour_on_the_map():
    """The map's colour scale has one colour per outcome: with fewer colours than
    failure reasons, matplotlib stretches the scale and a cell and its legend entry
    show different colours (as wrong_tip did once fold joined the reasons)."""
    from reference_solver.records import FAILURE_REASONS
    from vcrw_mj.studies.basin_plot import COLOURS, FAILURE_COLOURS
    colours = [*COLOURS.values(), *FAILURE_COLOURS]
    assert len(FAILURE_COLOURS) == len(FAILURE_REASONS)
    assert len(set(colours)) == len(colours)
