"""The MuJoCo paths of the command line: parameters and contact settings from --set."""
import json

from vcrw_mj.cli import main


def test_simulate_with_contact_settings(capsys):
    rc = main(["simulate", "vcrw1", "--engine", "mujoco", "--duration", "1.5",
               "--set", "timestep=1e-3", "--set", "timeconst=2e-3", "--set", "k=150",
               "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["status"] == "walking" and out["params"]["k"] == 150.0
    assert len(out["steps"]) >= 2


def test_contact_settings_need_the_mujoco_engine(capsys):
    assert main(["simulate", "vcrw1", "--duration", "1", "--set", "timestep=1e-3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--engine mujoco" in err


def test_bad_contact_setting_is_one_line_exit_2(capsys):
    for bad in ("cone=round", "timestep=fast", "solimp=1,2"):
        assert main(["gait", "vcrw2", "--engine", "mujoco", "--set", bad]) == 2
        assert capsys.readouterr().err.count("\n") == 1


def test_a_failed_walk_exits_3(capsys):
    rc = main(["simulate", "vcrw1", "--engine", "mujoco", "--duration", "2",
               "--set", "mu=0.05", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 3 and out["failure"]["reason"] == "slip"
