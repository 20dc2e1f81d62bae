"""The MJCF files stand alone, as MuJoCo users expect (Menagerie's smoke test): every
file in models/ loads by itself; every walker file (one that no other file includes)
holds a keyframe ``start``, and from it plain ``mj_step`` walks 20 s with no MuJoCo
warning. A new file in models/ is picked up without editing this test. The files also
agree with what ``build`` writes at the defaults, and carry the engine's contact
settings, so a change of either shows up here."""
from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from reference_solver.params import make_params
from vcrw_mj.engine import control, names
from vcrw_mj.engine import model as vm
from vcrw_mj.engine import vcrw3
from vcrw_mj.engine.contact import default_for

MODEL_DIR = names.MODEL_DIR
FILES = sorted(MODEL_DIR.glob("*.xml"))
INCLUDED = {m for f in FILES for m in re.findall(r'<include\s+file="([^"]+)"', f.read_text())}
WALKERS = [f for f in FILES if f.name not in INCLUDED]
#: The walkers vcrw_mj.engine.model.build writes (files checked against it and the settings).
BUILT_WALKERS = ("vcrw1", "vcrw2", "vcrw3", "rw8", "tw4")
#: Controllers for walkers with actuators, by model name: an actuated file without one
#: fails the walk test instead of standing still.
CONTROLLERS = {"vcrw3": control.install}
DURATION_S = 20.0
#: A step: a foot lands at least this far ahead of the previous landing [m].
STEP_MIN_ADVANCE_M = 0.01


def _warnings(d: mujoco.MjData) -> dict[str, int]:
    return {mujoco.mjtWarning(i).name: d.warning[i].number
            for i in range(mujoco.mjtWarning.mjNWARNING) if d.warning[i].number}


def _plain(path: Path) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(path))


def test_the_walkers_are_found():
    """The discovery itself: the paper's three walkers and the scene they include."""
    assert {f.stem for f in WALKERS} >= set(BUILT_WALKERS)
    assert "scene.xml" in INCLUDED and all(f.name != "scene.xml" for f in WALKERS)


@pytest.mark.parametrize("path", FILES, ids=lambda f: f.name)
def test_every_file_loads_on_its_own(path):
    m = _plain(path)
    assert m.ngeom > 0


@pytest.mark.parametrize("path", WALKERS, ids=lambda f: f.stem)
def test_qpos0_stands_on_the_floor(path):
    """At qpos0 the lowest foot touches the floor and none is inside it."""
    m = _plain(path)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    floor = m.geom(names.FLOOR).id
    feet = [g for g in range(m.ngeom) if m.geom_contype[floor] & m.geom_conaffinity[g]]
    gaps = [d.geom_xpos[g][2] - m.geom_size[g][0] - d.geom_xpos[floor][2] for g in feet]
    assert min(gaps) == pytest.approx(0.0, abs=1e-9)
    assert all(np.asarray(d.contact.dist[:d.ncon]) >= -1e-9)


@pytest.mark.parametrize("path", WALKERS, ids=lambda f: f.stem)
def test_walks_20_s_from_start_in_plain_mujoco(path):
    """Reset to the keyframe, mj_step for 20 s: no warning, steps are taken (a foot
    lands ahead of the last landing, at least one a second) and the centre of mass
    advances in every second of the walk."""
    m = _plain(path)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(names.START_KEY).id)
    if m.nu:
        assert path.stem in CONTROLLERS, f"{path.name} has actuators but no controller"
        CONTROLLERS[path.stem](m)
    floor = m.geom(names.FLOOR).id
    per_second = int(round(1.0 / m.opt.timestep))
    com_x = [d.subtree_com[0][0]]
    down: set[int] = set()
    last_landing, steps = -np.inf, 0
    try:
        for i in range(int(DURATION_S) * per_second):
            mujoco.mj_step(m, d)
            now = {}
            for c in d.contact[:d.ncon] if d.ncon else ():
                if floor in (c.geom1, c.geom2):
                    now[c.geom2 if c.geom1 == floor else c.geom1] = c.pos[0]
            for g in now.keys() - down:
                if now[g] > last_landing + STEP_MIN_ADVANCE_M:
                    steps += 1
                    last_landing = now[g]
                last_landing = max(last_landing, now[g])
            down = set(now)
            if (i + 1) % per_second == 0:
                com_x.append(d.subtree_com[0][0])
    finally:
        control.uninstall()
    assert not _warnings(d), _warnings(d)
    assert steps >= DURATION_S, steps
    assert (np.diff(com_x) > 0).all(), np.diff(com_x)


@pytest.mark.parametrize("model", BUILT_WALKERS)
def test_file_carries_the_engine_contact_settings(model):
    """The files hold the current default settings (contact.default_for). When the
    default changes (a new version), this fails: write the new values into the files."""
    c = default_for(model)
    m = _plain(vm.model_path(model))
    assert m.opt.timestep == c.timestep
    assert m.opt.integrator == getattr(mujoco.mjtIntegrator, {"rk4": "mjINT_RK4", "euler": "mjINT_EULER",
                                                              "implicit": "mjINT_IMPLICIT",
                                                              "implicitfast": "mjINT_IMPLICITFAST"}[c.integrator])
    assert m.opt.cone == getattr(mujoco.mjtCone, f"mjCONE_{c.cone.upper()}")
    assert (m.opt.impratio, m.opt.noslip_iterations, m.opt.iterations, m.opt.tolerance) == \
        (c.impratio, c.noslip_iterations, c.iterations, c.tolerance)
    floor = m.geom(names.FLOOR).id
    assert m.geom_pos[floor][2] == -c.foot_radius
    for spoke in ("1A", "2A", "3A", "4A", "1B", "2B", "3B", "4B"):
        g = m.geom(names.foot_geom(spoke))
        assert g.size[0] == c.foot_radius
        np.testing.assert_array_equal(g.solref, c.solref)
        np.testing.assert_array_equal(g.solimp, c.solimp)
        assert g.priority[0] > m.geom_priority[floor]      # the foot's values are the contact's


#: What build() writes and the file must hold at the defaults.
MODEL_FIELDS = ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_pos", "body_quat",
                "jnt_axis", "jnt_pos", "qpos0", "site_pos", "geom_pos", "geom_size",
                "geom_friction", "geom_solref", "geom_solimp", "geom_priority",
                "tendon_stiffness", "tendon_damping", "tendon_lengthspring",
                "key_qpos", "key_qvel", "key_ctrl", "actuator_gear", "actuator_ctrlrange",
                "actuator_ctrllimited")
UNUSED_FLOOR_FIELDS = ("geom_friction", "geom_solref", "geom_solimp")
OPTION_FIELDS = ("gravity", "timestep", "integrator", "cone", "impratio", "iterations",
                 "tolerance", "noslip_iterations")


@pytest.mark.parametrize("model", BUILT_WALKERS)
def test_build_at_the_defaults_equals_the_file(model):
    """Masses, inertias, placements, sites, contact values, tendon constants, gravity
    and the keyframe: the file is what build() makes of the default parameters."""
    plain = _plain(vm.model_path(model))
    built = vm.build(model, make_params(model), default_for(model))
    floor = plain.geom(names.FLOOR).id
    for field in MODEL_FIELDS:
        a, b = getattr(plain, field), getattr(built, field)
        if field in UNUSED_FLOOR_FIELDS:   # the feet's priority makes the floor's unused
            a, b = np.delete(a, floor, axis=0), np.delete(b, floor, axis=0)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9, err_msg=field)
    for field in OPTION_FIELDS:
        np.testing.assert_allclose(getattr(plain.opt, field), getattr(built.opt, field),
                                   rtol=0, atol=1e-9, err_msg=field)


def test_keyframe_is_the_default_start_at_other_parameters():
    """build() rewrites the keyframe too: at other parameters it is their default start."""
    p = make_params("vcrw2", L=0.35, omega0=1.1, theta1=0.05, slope=0.12)
    m = vm.build("vcrw2", p)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(names.START_KEY).id)
    mujoco.mj_forward(m, d)
    from reference_solver.geometry import default_start
    q, qd = default_start("vcrw2", p)
    got_q, got_qd = vm.paper_from_state("vcrw2", m, d)
    np.testing.assert_allclose(got_q, q, atol=1e-12)
    np.testing.assert_allclose(got_qd, qd, atol=1e-12)
    lay = names.Layout.of("vcrw2", m)
    np.testing.assert_allclose(lay.tips(d.sensordata)[0], [0.0, 0.0], atol=1e-12)  # on foot 1A


def test_vcrw3_callback_walk_is_the_engine_walk():
    """The plain-MuJoCo loop under the installed controller reproduces the engine's
    closed-loop walk (vcrw3.walk) sample by sample: same law, same model."""
    p = make_params("vcrw3")
    run = vcrw3.walk(p, 2.0)
    m = _plain(vm.model_path("vcrw3"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(names.START_KEY).id)
    control.install(m, p)
    qpos, ctrl = [], []
    try:
        for _ in run.trajectory.t:
            qpos.append(d.qpos.copy())
            mujoco.mj_step(m, d)
            ctrl.append(d.ctrl[0])
    finally:
        control.uninstall()
    np.testing.assert_allclose(qpos, vm.qpos_from_paper("vcrw3", run.trajectory.q), atol=1e-7)
    np.testing.assert_allclose(ctrl, run.trajectory.u, atol=1e-6)
    assert np.abs(run.trajectory.u).max() < m.actuator_ctrlrange[0][1]   # never saturated


def test_callback_leaves_other_models_alone():
    """MuJoCo's control callback is global: the controller acts on its own model only,
    and a reset (the clock going back) starts its law afresh."""
    m3 = _plain(vm.model_path("vcrw3"))
    d3 = mujoco.MjData(m3)
    other = _plain(vm.model_path("vcrw3"))
    d_other = mujoco.MjData(other)
    mujoco.mj_resetDataKeyframe(other, d_other, other.key(names.START_KEY).id)
    ctl = control.install(m3)
    try:
        mujoco.mj_step(other, d_other, nstep=50)
        assert d_other.ctrl[0] == 0.0
        mujoco.mj_resetDataKeyframe(m3, d3, m3.key(names.START_KEY).id)
        mujoco.mj_step(m3, d3, nstep=400)
        first = d3.ctrl[0]
        assert first != 0.0
        mujoco.mj_resetDataKeyframe(m3, d3, m3.key(names.START_KEY).id)
        mujoco.mj_step(m3, d3, nstep=400)
        assert d3.ctrl[0] == pytest.approx(first, abs=1e-12)
        assert ctl.theta5(d3)[0] != 0.0
    finally:
        control.uninstall()
    with pytest.raises(ValueError, match="not VCRW3"):
        control.install(_plain(vm.model_path("vcrw2")))
