"""The MJCF models: every physical value against Params, the paper-coordinate mapping,
and a clean run (no MuJoCo warning) of each walker."""
import math

import mujoco
import numpy as np
import pytest

from reference_solver import geometry as G
from reference_solver.params import Params
from vcrw_mj.engine import model as vm
from vcrw_mj.engine import names
from vcrw_mj.engine.contact import DEFAULT
from vcrw_mj.engine.names import Layout

MODELS = ("vcrw1", "vcrw2")
#: Non-default values of every parameter build() writes, so nothing passes by accident.
ODD = Params(m=1.3, a=0.12, b=0.21, L=0.34, k=150.0, c=7.0, L0=0.08, g=9.7, mu=1.5,
             slope=0.05)
TOL = 1e-12


def _id(m, obj, name):
    i = mujoco.mj_name2id(m, obj, name)
    assert i >= 0, name
    return i


@pytest.mark.parametrize("model", MODELS)
def test_xml_holds_table_one(model):
    """The XML itself carries Table I (what a reader sees is what build() writes)."""
    m = mujoco.MjModel.from_xml_path(str(vm.model_path(model)))
    built = vm.build(model, Params())
    for field in ("body_mass", "body_inertia", "site_pos", "geom_pos", "tendon_stiffness",
                  "tendon_damping", "tendon_lengthspring", "geom_friction"):
        a, b = getattr(m, field), getattr(built, field)
        if field == "geom_pos":   # the floor is lowered by the foot radius in build()
            a, b = np.delete(a, 0, axis=0), np.delete(b, 0, axis=0)
        np.testing.assert_allclose(a, b, atol=1e-9, err_msg=field)
    np.testing.assert_allclose(m.opt.gravity, built.opt.gravity, atol=2e-3)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("p", [Params(), ODD], ids=["tableI", "odd"])
def test_physical_values_match_params(model, p):
    m = vm.build(model, p)
    B, S, T, Gm = (mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE,
                   mujoco.mjtObj.mjOBJ_TENDON, mujoco.mjtObj.mjOBJ_GEOM)
    for body in names.LIMB_BODIES:
        b = _id(m, B, body)
        assert m.body_mass[b] == pytest.approx(p.m, abs=TOL)
        assert m.body_inertia[b][1] == pytest.approx(p.m * p.a ** 2, abs=TOL)
        np.testing.assert_allclose(m.body_ipos[b], 0.0, atol=TOL)
    assert sum(m.body_mass) == pytest.approx(p.total_mass(model), abs=1e-12)
    for bar in names.BAR_GEOMS:       # the drawn bar: half length L about the centre
        g = _id(m, Gm, bar)
        assert m.geom_size[g][1] == pytest.approx(p.L, abs=TOL)
        np.testing.assert_allclose(m.geom_pos[g], 0.0, atol=TOL)
    for k, spoke in enumerate(G.SPOKES):
        z = -G.spoke_sign(k)
        np.testing.assert_allclose(m.site_pos[_id(m, S, names.foot_site(spoke))], [0, 0, z * p.L], atol=TOL)
        np.testing.assert_allclose(m.site_pos[_id(m, S, names.attach_site(spoke))], [0, 0, z * p.b], atol=TOL)
        g = _id(m, Gm, names.foot_geom(spoke))
        np.testing.assert_allclose(m.geom_pos[g], [0, 0, z * p.L], atol=TOL)
        assert m.geom_size[g][0] == DEFAULT.foot_radius
        assert m.geom_friction[g][0] == p.mu
    for spring in G.SPRING_NAMES:
        t = _id(m, T, names.spring_tendon(spring))
        assert m.tendon_stiffness[t] == p.k
        assert m.tendon_damping[t] == p.c
        np.testing.assert_allclose(m.tendon_lengthspring[t], [p.L0, p.L0], atol=TOL)
    np.testing.assert_allclose(m.opt.gravity, [p.g * math.sin(p.slope), 0, -p.g * math.cos(p.slope)],
                               atol=TOL)
    assert m.opt.timestep == DEFAULT.timestep
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


@pytest.mark.parametrize("model", MODELS)
def test_only_feet_collide_and_only_with_floor(model):
    m = vm.build(model, Params())
    floor = _id(m, mujoco.mjtObj.mjOBJ_GEOM, names.FLOOR)
    feet = {_id(m, mujoco.mjtObj.mjOBJ_GEOM, names.foot_geom(s)) for s in G.SPOKES}

    def collide(i, j):
        return bool(m.geom_contype[i] & m.geom_conaffinity[j] or m.geom_contype[j] & m.geom_conaffinity[i])

    for i in range(m.ngeom):
        for j in range(i + 1, m.ngeom):
            expected = (i == floor and j in feet) or (j == floor and i in feet)
            assert collide(i, j) == expected, (i, j)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("p", [Params(), ODD], ids=["tableI", "odd"])
def test_sites_and_tendons_follow_paper_geometry(model, p):
    """World positions of tips and attachments and the spring lengths equal the paper's
    formulas in every state the model can take."""
    m = vm.build(model, p)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = G.default_start(model, p)
        q = q + 0.0
        q[[0, 1]] += rng.normal(0, 0.1, 2)
        q[[3, 4]] += rng.normal(0, 0.1, 2)
        q[[6, 7, 9, 10]] = q[[0, 1, 3, 4]]
        q[2] += rng.normal(0, 1)
        q[5] += rng.normal(0, 1)
        if model == "vcrw1":
            q[8], q[11] = q[2] - math.pi / 2, q[5] - math.pi / 2
        else:
            q[8], q[11] = rng.normal(0, 2, 2)
        vm.set_paper_state(model, m, d, q)
        tips, att = G.feet(q, p), G.attachments(q, p)
        for k, spoke in enumerate(G.SPOKES):
            np.testing.assert_allclose(d.site_xpos[_id(m, mujoco.mjtObj.mjOBJ_SITE, names.foot_site(spoke))][[0, 2]], tips[k], atol=1e-12)
            np.testing.assert_allclose(d.site_xpos[_id(m, mujoco.mjtObj.mjOBJ_SITE, names.attach_site(spoke))][[0, 2]], att[k], atol=1e-12)
        lay = Layout.of(model, m)
        np.testing.assert_allclose(d.ten_length[lay.tendon], G.spring_lengths(q, p), atol=1e-12)
        np.testing.assert_allclose(lay.spring_lengths(d.sensordata), G.spring_lengths(q, p), atol=1e-12)
        np.testing.assert_allclose(lay.tips(d.sensordata), tips, atol=1e-12)


@pytest.mark.parametrize("model", MODELS)
def test_paper_mapping_round_trip(model):
    p = Params()
    m = vm.build(model, p)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    d.qpos[:] = rng.normal(0, 1, m.nq)
    d.qvel[:] = rng.normal(0, 1, m.nv)
    q, qd = vm.paper_from_state(model, m, d)
    np.testing.assert_allclose(vm.qpos_from_paper(model, q), d.qpos, atol=1e-14)
    np.testing.assert_allclose(vm.qvel_from_paper(model, qd), d.qvel, atol=1e-14)
    # the nominal shape is qpos = 0 on the limb hinges
    q0, qd0 = G.default_start(model, p)
    qp = vm.qpos_from_paper(model, q0)
    lay = Layout.of(model, m)
    for j in ("th3", "th4"):
        if j in lay.qpos:
            assert qp[lay.qpos[j]] == pytest.approx(0.0, abs=1e-15)
    # paper velocities agree with finite differences of paper positions
    d.qpos[:] = vm.qpos_from_paper(model, q0)
    d.qvel[:] = vm.qvel_from_paper(model, qd0)
    h = 1e-7
    qa, qda = vm.paper_from_state(model, m, d)
    mujoco.mj_integratePos(m, d.qpos, d.qvel, h)
    qb, _ = vm.paper_from_state(model, m, d)
    np.testing.assert_allclose((qb - qa) / h, qda, atol=1e-6)


@pytest.mark.parametrize("model", MODELS)
def test_foot_force_sensor_is_floor_on_foot(model):
    """Standing still on foot 1A (no springs, level): the floor pushes up with the
    walker's weight and the sign convention of Layout.foot_forces holds."""
    p = Params(slope=0.0, omega0=0.0)
    m = vm.build(model, p)
    d = mujoco.MjData(m)
    q, _ = G.default_start(model, p)
    vm.set_paper_state(model, m, d, q)
    # hold frame 2 away from the floor so only 1A touches: raise it and remove springs
    m.tendon_stiffness[:] = 0
    m.tendon_damping[:] = 0
    lay = Layout.of(model, m)
    d.qpos[lay.qpos["z2"]] += 0.5
    m.opt.gravity[:] = [0, 0, -p.g]
    for _ in range(200):
        mujoco.mj_step(m, d)
        d.qvel[lay.qvel["x2"]:] = 0.0
        d.qpos[lay.qpos["z2"]] = q[4] + 0.5
    f = lay.foot_forces(d.sensordata)
    frame1 = 2 * p.m * p.g
    assert f[0, 1] == pytest.approx(frame1, rel=1e-3)
    assert abs(f[0, 0]) < 1e-6 * frame1
    np.testing.assert_allclose(np.delete(f, 0, axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(lay.foot_force(d, "1A"), f[0])


@pytest.mark.parametrize("model", MODELS)
def test_walk_raises_no_mujoco_warning(model):
    p = Params()
    m = vm.build(model, p)
    d = mujoco.MjData(m)
    vm.set_paper_state(model, m, d, *G.default_start(model, p))
    mujoco.mj_step(m, d, nstep=int(3.0 / m.opt.timestep))
    counts = {mujoco.mjtWarning(i).name: d.warning[i].number for i in range(mujoco.mjtWarning.mjNWARNING)}
    assert not any(counts.values()), counts
    assert np.isfinite(d.qpos).all()
    assert d.qpos[0] > 0.5      # it went down the slope
