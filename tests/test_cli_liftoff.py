"""``--liftoff``: VCRW3's lift-off reading is a named choice on the command line."""
import json

import pytest

from vcrw_mj.cli import main


def _gait(capsys, *argv):
    rc = main(["gait", "vcrw3", "--json", *argv])
    return rc, json.loads(capsys.readouterr().out)


def test_the_two_readings_give_different_cycles(capsys):
    rc1, held = _gait(capsys)
    rc2, released = _gait(capsys, "--liftoff", "consistent_release")
    assert rc1 == rc2 == 0
    assert any("normal_force" in n for n in held["notes"])
    assert any("consistent_release" in n for n in released["notes"])
    # Releasing the rear foot early lengthens the step (docs/vcrw3.md: about 7 %).
    assert released["step_period"] > 1.03 * held["step_period"]


@pytest.mark.parametrize("argv", [["gait", "vcrw2", "--liftoff", "consistent_release"],
                                  ["gait", "vcrw2", "--engine", "mujoco",
                                   "--liftoff", "normal_force"],
                                  ["gait", "vcrw3", "--liftoff", "sometimes"]])
def test_liftoff_elsewhere_is_bad_input(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "liftoff" in err[0]
