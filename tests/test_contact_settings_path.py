"""MuJoCo's contact settings reach the model MuJoCo runs, from ``--set`` and from the
Python API's ``contact=``: every value here differs from the defaults, and each test
checks the compiled MjModel (captured where ``engine.model.build`` returns it), the
run's contact record and what the walk itself shows."""
from __future__ import annotations

import json

import numpy as np
import pytest

import vcrw_mj
from vcrw_mj.cli import main
from vcrw_mj.engine import model as vm
from vcrw_mj.engine import names
from vcrw_mj.engine.contact import CLOSED_LOOP_DEFAULT, DEFAULT
from vcrw_mj.engine.vcrw3 import CONTACT as VCRW3_CONTACT
from reference_solver.geometry import SPOKES

#: Settings that differ from every default (MuJoCo engine and VCRW3's closed loop).
CHANGED = {"timestep": 8e-4, "timestep_max": 1.6e-3, "timeconst": 4e-3, "dampratio": 0.8,
           "foot_radius": 2e-3}


def test_the_changed_values_are_not_the_defaults():
    for c in (DEFAULT, CLOSED_LOOP_DEFAULT, VCRW3_CONTACT):
        assert all(getattr(c, k) != v for k, v in CHANGED.items())


@pytest.fixture
def built(monkeypatch):
    """Every MjModel that engine.model.build compiles during the test."""
    models = []
    original = vm.build

    def spy(model, p, contact=None, *ground, **options):
        m = original(model, p, contact, *ground, **options)
        models.append(m)
        return m
    monkeypatch.setattr(vm, "build", spy)
    return models


def _check_model(m):
    import mujoco
    assert m.opt.timestep == CHANGED["timestep"]
    for geom in [names.FLOOR] + [names.foot_geom(s) for s in SPOKES]:
        g = m.geom(geom)
        np.testing.assert_array_equal(g.solref, [CHANGED["timeconst"], CHANGED["dampratio"]])
    assert m.geom(names.foot_geom("1A")).size[0] == CHANGED["foot_radius"]
    assert m.geom(names.FLOOR).pos[2] == -CHANGED["foot_radius"]
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4   # untouched: the default


def _set_args():
    return [a for k, v in CHANGED.items() for a in ("--set", f"{k}={v}")]


@pytest.mark.parametrize("model", ["vcrw1", "vcrw3"])
def test_simulate_set_reaches_the_model(model, built, capsys):
    rc = main(["simulate", model, "--engine", "mujoco", "--duration", "0.3", "--json",
               *_set_args()])
    out = json.loads(capsys.readouterr().out)
    assert rc in (0, 3), out
    assert len(built) == 1
    m = built[0]
    assert m.opt.timestep == CHANGED["timestep"]
    assert m.geom(names.FLOOR).solref[0] == CHANGED["timeconst"]
    for k, v in CHANGED.items():          # the run's own record of what it ran
        assert out["contact"][k] == v, k
    assert all(f"{k}={v}" in out["contact"]["version"] for k, v in CHANGED.items())


def test_gait_set_reaches_the_model_and_moves_the_gait(built, capsys):
    """The gait's period shortens with the foot radius (about 0.7 % per mm,
    docs/contact_settings.md): 2 mm must move T by more than 0.5 %. Every model the
    gait builds (its walk and its Floquet batch) carries the settings."""
    assert main(["gait", "vcrw2", "--engine", "mujoco", "--json", *_set_args()]) == 0
    changed = json.loads(capsys.readouterr().out)
    assert built
    for m in built:
        _check_model(m)
    built.clear()
    assert main(["gait", "vcrw2", "--engine", "mujoco", "--json"]) == 0
    default = json.loads(capsys.readouterr().out)
    assert built and all(m.opt.timestep == DEFAULT.timestep for m in built)
    assert any("foot_radius=0.002" in n for n in changed["notes"])
    assert changed["step_period"] < (1 - 5e-3) * default["step_period"]


def test_api_contact_mapping_reaches_the_model(built):
    run = vcrw_mj.simulate("vcrw1", 0.5, engine="mujoco", contact=CHANGED)
    (m,) = built
    _check_model(m)
    assert run.contact == {**DEFAULT.as_dict(), **CHANGED,
                           "version": run.contact["version"]}
    assert run.contact["version"].startswith(DEFAULT.version + "+")
    # samples at every step of the model that ran: its finest step and its coarsest
    # (event-aware stepping), nothing else but the last step, cut to the duration
    dt = np.diff(run.trajectory.t)[:-1]
    on_rung = np.isclose(dt, CHANGED["timestep"], rtol=1e-6) | np.isclose(
        dt, CHANGED["timestep_max"], rtol=1e-6)
    assert on_rung.all(), np.unique(np.round(dt, 9))
    assert on_rung.any() and np.isclose(dt, CHANGED["timestep"], rtol=1e-6).any()


def test_api_contact_settings_object_reaches_the_model(built):
    c = DEFAULT.with_values(**CHANGED)
    run = vcrw_mj.simulate("vcrw1", 0.5, engine="mujoco", contact=c)
    (m,) = built
    _check_model(m)
    assert run.contact == c.as_dict()


@pytest.mark.parametrize("contact", ["timestep=1e-3", 5e-4, ["timestep", 5e-4]])
def test_api_contact_of_another_kind_is_bad_input(contact):
    import vcrw_mj
    with pytest.raises(vcrw_mj.InputError, match="mapping of setting names"):
        vcrw_mj.gait("vcrw2", engine="mujoco", contact=contact)


@pytest.mark.parametrize("engine", ["reference", "mujoco"])
def test_api_unknown_liftoff_reading_is_bad_input(engine):
    import vcrw_mj
    with pytest.raises(vcrw_mj.InputError, match="unknown lift-off reading"):
        vcrw_mj.gait("vcrw3", engine=engine, liftoff="bogus")
