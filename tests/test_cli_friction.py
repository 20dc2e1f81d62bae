"""``--friction``: the exact model's friction law on the command line and in the API."""
import csv
import json

import pytest

import vcrw_mj
from reference_solver.errors import InputError
from vcrw_mj.cli import main


def _json(capsys, *argv):
    rc = main([*argv, "--json"])
    return rc, json.loads(capsys.readouterr().out)


def test_gait_and_simulate_report_the_slides(capsys):
    rc, held = _json(capsys, "gait", "vcrw2")
    rc2, slid = _json(capsys, "gait", "vcrw2", "--friction", "coulomb")
    assert rc == rc2 == 0
    assert held["steps"][0]["slide_distance"] == 0.0
    assert 1e-6 < slid["steps"][0]["slide_distance"] < 1e-4                  # m
    assert slid["step_period"] < held["step_period"]     # the rear foot leaves earlier
    assert any("coulomb" in n for n in slid["notes"])
    assert 0.3 < slid["steps"][0]["impact_friction_ratio"] < 0.6
    rc, run = _json(capsys, "simulate", "vcrw1", "--friction", "coulomb", "--duration", "3")
    assert rc == 0 and all(s["slide_distance"] > 0 for s in run["steps"][2:])


@pytest.mark.parametrize("argv", [["gait", "vcrw2", "--engine", "mujoco", "--friction",
                                   "coulomb"],
                                  ["simulate", "vcrw1", "--engine", "mujoco", "--friction",
                                   "no_slip"],
                                  ["gait", "vcrw2", "--friction", "dry"]])
def test_friction_elsewhere_is_bad_input(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "friction" in err[0]


def test_the_api_refuses_friction_for_mujoco():
    with pytest.raises(InputError, match="friction"):
        vcrw_mj.gait("vcrw2", engine="mujoco", friction="coulomb")
    with pytest.raises(InputError, match="friction"):
        vcrw_mj.sweep("vcrw2", "unused.csv", engine="mujoco", friction="coulomb")


def test_a_sweep_records_its_friction_law_and_refuses_another(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("VCRW_PROGRESS", "0")
    out = str(tmp_path / "s.csv")
    argv = ["sweep", "vcrw2", "--b", "0.25", "--slope", "0.1", "--jobs", "1", "--out", out]
    assert main([*argv, "--friction", "coulomb"]) == 0
    (row,) = list(csv.DictReader(open(out)))
    assert row["friction"] == "coulomb" and 1e-6 < float(row["slide_distance"]) < 1e-4
    capsys.readouterr()
    assert main(argv) == 2                  # the same table with no slip: refused
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "friction coulomb" in err[0]
