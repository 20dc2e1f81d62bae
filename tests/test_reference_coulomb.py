"""Coulomb friction in the exact model: sliding phases, stick/slip events, impacts in
and out of the friction cone, Painleve cases, and what it changes against no slip."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reference_solver import engine, hybrid
from reference_solver.cycle import find_cycle, section_state
from reference_solver.dynamics import (FREE, HELD, SLIDE_NEG, SLIDE_POS, Impact,
                                       apply_impact, build_system, forces, foot_motion,
                                       jacobian, mechanical_energy, painleve_values,
                                       unilateral_impact)
from reference_solver.errors import InputError
from reference_solver.geometry import default_start
from reference_solver.hybrid import Options, walk
from reference_solver.params import make_params

COULOMB = Options(friction="coulomb")
TIGHT = dict(rtol=1e-12, atol=1e-14)


@pytest.fixture(scope="module")
def cycles():
    return {m: find_cycle(m, make_params(m)) for m in ("vcrw1", "vcrw2")}


def _sep(model, z):
    return float(z[2] if model == "vcrw1" else z[4])


def _step_from_section(model, p, z, opts, t_end, **kw):
    sys = build_system(model, p)
    q, qd = section_state(model, p, z)
    return sys, walk(sys, p, q, qd, contacts=[(0, 0.0), (1, _sep(model, z))], lead=1,
                     t_end=t_end, opts=opts, open_step=True, **kw)


def _rigid_cross_painleve(p, theta, s):
    """S / S0 of a foot of a rigid cross (VCRW1's frame: mass 2 m, inertia 2 m a^2)
    sliding along s x: 1 + mu s L^2 sin cos / (a^2 + L^2 sin^2) (see dynamics)."""
    sn, cs = math.sin(theta), math.cos(theta)
    return 1 + p.mu * s * p.L ** 2 * sn * cs / (p.a ** 2 + p.L ** 2 * sn ** 2)


# -- what Coulomb friction does on Table I ------------------------------------------------
@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_coulomb_slides_the_unloading_rear_foot_and_removes_the_release_dip(model):
    p = make_params(model)
    sys = build_system(model, p)
    q, qd = default_start(model, p)
    runs = {law: walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0, t_end=10.0,
                      opts=Options(friction=law)) for law in ("no_slip", "coulomb")}
    ns, cl = runs["no_slip"], runs["coulomb"]
    assert ns.failure is None and cl.failure is None and len(cl.steps) > 15
    assert ns.max_dip > 1e-5                    # m: the no-slip released foot sinks
    assert cl.max_dip == 0.0                    # a Coulomb foot leaves with zero force
    assert all(s.slide_distance == 0.0 for s in ns.steps)
    steady = cl.steps[5:]
    assert all(1e-6 < s.slide_distance < 1e-4 for s in steady)          # m
    assert all(s.peak_friction_ratio <= p.mu * (1 + 1e-12) for s in cl.steps)
    # every rear foot slides (ratio reaching mu) before it leaves; nothing else slides
    kinds = [(e.kind, e.spoke) for e in cl.events if e.kind in ("slide", "liftoff")]
    for (k1, s1), (k2, s2) in zip(kinds[::2], kinds[1::2]):
        assert (k1, k2) == ("slide", "liftoff") and s1 == s2


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_huge_mu_agrees_with_no_slip_until_the_rear_foot_unloads(cycles, model):
    """With mu = 1e6 the walk is the no-slip one until the rear foot's ratio reaches
    mu, which happens where no slip releases it (lambda_z of order 1e-6 N): the slide
    starts within 1e-6 T of the no-slip lift-off and the fore foot landed at the same
    time. After that the two readings differ, because releasing the foot in both
    directions (no slip) is not the mu -> infinity limit of Coulomb friction: there
    the foot stays down, sliding, while its normal force vanishes and its friction
    stays finite (the next test)."""
    z = cycles[model].z
    p = make_params(model, mu=1e6)
    T = cycles[model].steps[0].T
    _, ns = _step_from_section(model, p, z, Options(**TIGHT), 2.0, stop_after=1)
    _, cl = _step_from_section(model, p, z, Options(friction="coulomb", **TIGHT), 2.0,
                               stop_after=1)
    lift = next(e.t for e in ns.events if e.kind == "liftoff")
    slide = next(e.t for e in cl.events if e.kind == "slide")
    assert abs(slide - lift) < 1e-6 * T
    assert cl.steps[0].S == pytest.approx(ns.steps[0].S, rel=1e-5)


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_huge_mu_coulomb_converges_to_its_own_limit_not_to_no_slip(model):
    """T, S, V of the Coulomb cycle converge as mu grows (first order in 1/mu); their
    limit is the gait whose rear foot slides with a vanishing normal force before it
    leaves, a few tenths of a per mille from the no-slip gait's T."""
    g = {mu: engine.gait(model, make_params(model, mu=mu), "cycle", friction="coulomb")
         for mu in (1e4, 1e5, 1e6)}
    g0 = engine.gait(model, make_params(model), "cycle")
    for name in ("step_period", "step_length", "speed"):
        v = [getattr(g[mu], name) for mu in (1e4, 1e5, 1e6)]
        assert abs(v[2] - v[1]) < 0.2 * abs(v[1] - v[0]) + 1e-15 * abs(v[2])
        assert abs(v[2] / v[1] - 1) < 1e-5
    assert 1e-4 < abs(g[1e6].step_period / g0.step_period - 1) < 1e-3
    # the mechanism: at mu = 1e6 the rear foot slides for milliseconds with a normal
    # force below 1e-5 N and a friction force of newtons, falling to zero at lift-off
    p = make_params(model, mu=1e6)
    z = find_cycle(model, p, opts=Options(friction="coulomb", rtol=1e-11, atol=1e-13)).z
    _, r = _step_from_section(model, p, z, Options(friction="coulomb", sample_dt=1e-4),
                              1.0, stop_after=1, record=True)
    t0 = next(e.t for e in r.events if e.kind == "slide")
    t1 = next(e.t for e in r.events if e.kind == "liftoff")
    assert t1 - t0 > 1e-3
    s = r.samples
    inside = (s["t"] > t0 + 1e-4) & (s["t"] < t1 - 1e-4)
    fx, fz = s["foot_force"][inside, 0, 0], s["foot_force"][inside, 0, 1]
    assert inside.sum() > 5 and np.all(fz < 1e-5) and np.max(np.abs(fx)) > 1.0


# -- energy and an independent integration of a sliding phase ------------------------------
@pytest.fixture(scope="module")
def conservative_slide(cycles):
    """VCRW2 without dampers from a touchdown of the Table I cycle: its double support,
    the rear foot's slide and lift-off, sampled every 2 us."""
    p = make_params("vcrw2", c=0.0)
    opts = Options(friction="coulomb", sample_dt=2e-6, **TIGHT)
    sys, r = _step_from_section("vcrw2", p, cycles["vcrw2"].z, opts, 0.1, record=True)
    return p, sys, r


def test_energy_lost_in_a_slide_is_the_friction_work(conservative_slide):
    p, sys, r = conservative_slide
    assert r.failure is None
    assert [(e.kind, e.spoke) for e in r.events] == [("slide", "1A"), ("liftoff", "1A")]
    s = r.samples
    E = np.array([mechanical_energy(sys, a, b) for a, b in zip(s["q"], s["qd"])])
    power = np.zeros(len(s["t"]))          # lambda_x x_foot' of the sliding feet [W]
    for i in np.flatnonzero(s["foot_slide"].any(axis=1)):
        for k in np.flatnonzero(s["foot_slide"][i]):
            vx = foot_motion(sys, s["q"][i], s["qd"][i], np.zeros(sys.nq), k)[0]
            power[i] += s["foot_force"][i, k, 0] * vx
    work = float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(s["t"])))
    assert work < -1e-5                                   # J: friction takes energy
    assert abs((E[-1] - E[0]) - work) < 1e-6 * abs(work)
    assert np.all(power <= 1e-12)                         # friction never feeds energy


def _sliding_rhs(sys, contacts, mu):
    """The equations of a phase with sliding feet, written out as one KKT system
    (M qdd - W^T lambda = -h, J qdd = -Jdot qdot over the enforced rows, W the force
    directions: a sliding foot's normal row carries J_z - mu s J_x)."""
    M = np.diag(1 / sys.minv)
    nq = sys.nq
    plain = [c[:2] for c in contacts]

    def rhs(t, y):
        q, qd = y[:nq], y[nq:]
        J, jd, _ = jacobian(sys, q, qd, plain)
        h, _, _ = forces(sys, q, qd)
        W, keep = J.copy(), np.ones(len(J), bool)
        for i, c in enumerate(contacts):
            if len(c) > 2 and c[2] != HELD:
                W[2 * i + 1] = J[2 * i + 1] - mu * c[2] * J[2 * i]
                keep[2 * i] = False
        Jk, Wk = J[keep], W[keep]
        m = len(Jk)
        K = np.block([[M, -Wk.T], [Jk, np.zeros((m, m))]])
        sol = np.linalg.solve(K, np.concatenate([-h, -jd[keep]]))
        return np.concatenate([qd, sol[:nq]])
    return rhs


def test_a_sliding_phase_matches_an_independent_integration(conservative_slide):
    p, sys, r = conservative_slide
    s = r.samples
    t0 = next(e.t for e in r.events if e.kind == "slide")
    t1 = next(e.t for e in r.events if e.kind == "liftoff")
    i0 = np.flatnonzero(s["t"] == t0)[-1]
    i1 = np.flatnonzero((s["t"] > t0) & (s["t"] < t1))[-1]
    assert s["foot_slide"][i0 + 1, 0] == SLIDE_POS           # the rear foot slides forward
    v_fore = foot_motion(sys, s["q"][i0], s["qd"][i0], np.zeros(sys.nq), 1)
    x1a = s["q"][i0][0] - p.L * math.sin(s["q"][i0][2])
    x2a = s["q"][i0][3] - p.L * math.sin(s["q"][i0][5])
    rhs = _sliding_rhs(sys, [(0, x1a, SLIDE_POS), (1, x2a)], p.mu)
    y0 = np.concatenate([s["q"][i0], s["qd"][i0]])
    sol = solve_ivp(rhs, (t0, s["t"][i1]), y0, method="DOP853", rtol=1e-12, atol=1e-14)
    assert sol.success and abs(v_fore[0]) < 1e-12              # the fore foot is held
    y1 = np.concatenate([s["q"][i1], s["qd"][i1]])
    assert np.max(np.abs(sol.y[:, -1] - y1)) < 1e-8
    # and the rear foot slid forward by what the walker reports for the step
    slid = (s["q"][i1][0] - p.L * math.sin(s["q"][i1][2])) - x1a
    assert slid > 1e-6


# -- impacts -------------------------------------------------------------------------------
def _landing(vx, vz, theta1=0.3):
    """VCRW1 in flight, foot 1A at the floor at x = 0, every body moving (vx, vz)."""
    p = make_params("vcrw1", theta1=theta1, mu=2.0)
    sys = build_system("vcrw1", p)
    q, _ = default_start("vcrw1", p)
    qd = np.zeros(12)
    qd[0::3], qd[1::3] = vx, vz
    return p, sys, q, qd


def _foot_compliance(sys, q, k):
    """The foot's 2x2 inverse inertia through the pins and locks (no other contact)."""
    Minv = np.diag(sys.minv)
    Jp, _, _ = jacobian(sys, q, np.zeros(sys.nq), [])
    N = Minv - Minv @ Jp.T @ np.linalg.solve(Jp @ Minv @ Jp.T, Jp @ Minv)
    Jf = jacobian(sys, q, np.zeros(sys.nq), [(k, 0.0)])[0][:2]
    return Jf @ N @ Jf.T, Jf


def test_an_impact_inside_the_cone_sticks_under_both_laws():
    p, sys, q, qd = _landing(-1.0, -1.0)
    A, Jf = _foot_compliance(sys, q, 0)
    P_closed = -np.linalg.solve(A, Jf @ qd)
    for coulomb in (False, True):
        imp = unilateral_impact(sys, q, qd, [(0, 0.0)], coulomb=coulomb, mu=p.mu)
        assert imp.determinate and imp.modes == (HELD,)
        assert np.max(np.abs(imp.impulse[0] - P_closed)) < 1e-12
        assert abs(imp.impulse[0, 0]) < p.mu * imp.impulse[0, 1]
        assert np.max(np.abs(foot_motion(sys, q, imp.qd, qd, 0)[:2])) < 1e-12


@pytest.mark.parametrize("vx", [3.0, 10.0])
def test_an_impact_outside_the_cone_slides_with_the_impulse_on_its_edge(vx):
    p, sys, q, qd = _landing(vx, -1.0)
    A, Jf = _foot_compliance(sys, q, 0)
    v = Jf @ qd
    held = unilateral_impact(sys, q, qd, [(0, 0.0)], mu=p.mu)        # no slip
    assert held.modes == (HELD,) and abs(held.impulse[0, 0]) > p.mu * held.impulse[0, 1]
    imp = unilateral_impact(sys, q, qd, [(0, 0.0)], coulomb=True, mu=p.mu)
    assert imp.determinate and imp.modes == (SLIDE_POS,)
    # closed form: P_z = -v_z / (A_zz - mu A_zx), P_x = -mu P_z, foot sliding forward
    pz = -v[1] / (A[1, 1] - p.mu * A[1, 0])
    assert imp.impulse[0] == pytest.approx([-p.mu * pz, pz], rel=1e-12)
    vxp, vzp = foot_motion(sys, q, imp.qd, qd, 0)[:2]
    assert abs(vzp) < 1e-12 and vxp == pytest.approx(v[0] + (A[0, 1] - p.mu * A[0, 0]) * pz,
                                                     rel=1e-12) and vxp > 0
    M = 1 / sys.minv
    assert np.sum(M * imp.qd ** 2) < np.sum(M * qd ** 2)   # it loses energy


def test_a_walk_whose_landing_foot_slides_at_impact_reports_the_cone(cycles):
    """mu = 0.3, below the impulse ratio the Table I touchdown needs (about 0.43): the
    landing foot slides from the impact, its impulse on the cone's edge, and the
    standing frame gets nothing."""
    p = make_params("vcrw2", mu=0.3)
    z = cycles["vcrw2"].z
    sys, r = _step_from_section("vcrw2", p, z, COULOMB, 2.0, stop_after=1, record=True)
    assert r.failure is None
    td = r.touchdowns[-1]
    assert td.modes == (HELD, SLIDE_POS)
    assert r.steps[0].impact_friction_ratio == pytest.approx(0.3, rel=1e-12)
    s = r.samples
    pre, post = np.flatnonzero(s["t"] == td.t)[[0, -1]]
    assert (td.rear, td.fore) == (1, 2)       # 2A stands (limbs 2, 4), 3A lands
    standing = [3, 4, 5, 9, 10, 11]
    assert np.max(np.abs(s["qd"][post, standing] - s["qd"][pre, standing])) < 1e-12
    assert s["foot_slide"][post, 1] == HELD and s["foot_slide"][post, 2] == SLIDE_POS
    # under no slip the same touchdown holds the foot with a ratio above 0.4
    _, ns = _step_from_section("vcrw2", make_params("vcrw2"), z, Options(), 2.0, stop_after=1)
    assert ns.failure is None and ns.steps[0].impact_friction_ratio > 0.4


# -- indeterminate (Painleve) cases --------------------------------------------------------
def test_a_sliding_mode_with_negative_compliance_is_reported_at_once():
    """Foot 1A of VCRW1 sliding backward with limb 1 at 0.3 rad and mu = 2: friction
    makes the foot's normal compliance negative (Painleve): the walk ends at its start
    with the value, which is the rigid cross's closed form."""
    p = make_params("vcrw1", theta1=0.3, mu=2.0)
    sys = build_system("vcrw1", p)
    q, qd = default_start("vcrw1", p)
    qd[:] = 0.0
    qd[2::3] = 1.0
    qd[0::3] = p.L * math.cos(0.3) * 1.0 - 0.5        # foot 1A moving backward 0.5 m/s
    qd[1::3] = -p.L * math.sin(0.3) * 1.0
    assert foot_motion(sys, q, qd, qd, 0)[0] == pytest.approx(-0.5)
    r = walk(sys, p, q, qd, contacts=[(0, 0.0, SLIDE_NEG)], lead=0, t_end=1.0, opts=COULOMB)
    f = r.failure
    closed = _rigid_cross_painleve(p, 0.3, -1)
    assert closed < 0
    assert f is not None and f.reason == "indeterminate_contact" and f.t == 0.0
    _, _, pv = painleve_values(sys, q, qd, [(0, 0.0, SLIDE_NEG)], p.mu)
    assert pv[0] == pytest.approx(closed, rel=1e-9)
    assert f"{closed:.4g}" in f.detail and "mu = 2" in f.detail


def test_a_rear_foot_that_would_slide_backward_into_painleve_is_located():
    """On level ground from a start spinning the wheel on a foot sliding backward, the
    foot sticks, the wheel steps, and at the end of double support the rear foot needs
    forward friction beyond mu: it would slide backward with a negative normal
    compliance. The walk ends there, at the located stick-slip event."""
    p = make_params("vcrw1", mu=2.0, slope=0.0)
    sys = build_system("vcrw1", p)
    q, qd = default_start("vcrw1", p)
    qd[:] = 0.0
    qd[2::3] = 3.0
    r = walk(sys, p, q, qd, contacts=[(0, 0.0, SLIDE_NEG)], lead=0, t_end=1.0, opts=COULOMB)
    f = r.failure
    assert f is not None and f.reason == "indeterminate_contact"
    kinds = [(e.kind, e.spoke) for e in r.events]
    assert kinds[:4] == [("stick", "1A"), ("touchdown", "2A"), ("slide", "1A"),
                         ("failure", "")]
    assert f.t == r.events[2].t and f.contact == ("1A", "2A")
    x1a = r.q[0] - p.L * math.sin(r.q[2])
    x2a = r.q[3] - p.L * math.sin(r.q[5])
    _, lam, pv = painleve_values(sys, r.q, r.qd, [(0, x1a, SLIDE_NEG), (1, x2a)], p.mu)
    assert lam[0] > 0 and lam[0] == pytest.approx(p.mu * lam[1], rel=1e-6)   # on the cone
    assert pv[0] == pytest.approx(_rigid_cross_painleve(p, r.q[2], -1), rel=1e-9)
    assert pv[0] < 0


def test_sliding_feet_need_coulomb_friction():
    p = make_params("vcrw1")
    sys = build_system("vcrw1", p)
    q, qd = default_start("vcrw1", p)
    with pytest.raises(InputError):
        walk(sys, p, q, qd, contacts=[(0, 0.0, SLIDE_POS)], lead=0, t_end=1.0)
    with pytest.raises(InputError):
        Options(friction="dry")


# -- the unilateral impact -----------------------------------------------------------------
def _rigid_wheel():
    """VCRW1 with its two frames welded (a pin and an angle lock at the nominal
    pi/4) and no springs: a rigid eight-spoked rimless wheel of mass 4 m and central
    inertia 4 m a^2."""
    from dataclasses import replace
    p = make_params("vcrw1", k=0.0, c=0.0)
    base = build_system("vcrw1", p)
    sys = replace(base, pin_body=np.vstack([base.pin_body, [[0, 1]]]),
                  pin_r=np.vstack([base.pin_r, [[0.0, 0.0]]]),
                  lock_body=np.vstack([base.lock_body, [[0, 1]]]),
                  lock_off=np.append(base.lock_off, math.pi / 4))
    return p, sys


def _rolling_on_1a(p, omega, theta1=math.pi / 8):
    """The rigid wheel rotating rigidly at omega about foot 1A at x = 0."""
    G = np.array([p.L * math.sin(theta1), p.L * math.cos(theta1)])
    q, qd = np.zeros(12), np.zeros(12)
    for i, off in enumerate((0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4)):
        q[3 * i:3 * i + 3] = (*G, theta1 - off)
        qd[3 * i:3 * i + 3] = (omega * G[1], -omega * G[0], omega)
    return q, qd


@pytest.mark.parametrize("coulomb", [False, True])
def test_a_rigid_wheel_releases_its_rear_foot_at_the_impact(coulomb):
    """Angular momentum about the new foot: (I + M L^2 cos 2 alpha) w- = (I + M L^2) w+
    with 2 alpha = pi/4 the spoke angle, M = 4 m, I = 4 m a^2; the rear foot takes no
    impulse and leaves (its normal velocity upward), the fore foot's impulse pushes.
    Holding both feet (the classical impact) would stop the wheel dead."""
    p, sys = _rigid_wheel()
    w0 = 1.7
    q, qd = _rolling_on_1a(p, w0)
    x2a = 2 * p.L * math.sin(math.pi / 8)
    contacts = [(0, 0.0), (1, x2a)]
    imp = unilateral_impact(sys, q, qd, contacts, coulomb=coulomb, mu=p.mu)
    assert imp.determinate and imp.modes == (FREE, HELD)
    M, I = 4 * p.m, 4 * p.m * p.a ** 2
    ratio = (I + M * p.L ** 2 * math.cos(math.pi / 4)) / (I + M * p.L ** 2)
    assert np.max(np.abs(imp.qd[2::3] / w0 - ratio)) < 1e-9
    assert np.all(imp.impulse[0] == 0.0)
    assert imp.impulse[1, 1] > 0 and abs(imp.impulse[1, 0]) <= p.mu * imp.impulse[1, 1]
    assert foot_motion(sys, q, imp.qd, qd, 0)[1] > 0           # the rear foot rises
    assert np.max(np.abs(foot_motion(sys, q, imp.qd, qd, 1)[:2])) < 1e-12
    Mv = 1 / sys.minv
    loss = 1 - np.sum(Mv * imp.qd ** 2) / np.sum(Mv * qd ** 2)
    assert loss == pytest.approx(1 - ratio ** 2, abs=1e-9)
    dead, _ = apply_impact(sys, q, qd, contacts)
    assert np.max(np.abs(dead)) < 1e-12


def test_a_rigid_wheel_walks_on_one_foot_at_a_time():
    """hybrid.walk with the welded System: every touchdown releases the rear foot at
    once (no double support) and keeps the closed-form rotation ratio."""
    p, sys = _rigid_wheel()
    p = p.with_values(slope=0.2)
    q, qd = default_start("vcrw1", p)
    r = walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0, t_end=3.0, record=True)
    assert r.failure is None and len(r.steps) >= 4
    assert all(s.dls_fraction == 0.0 for s in r.steps[1:])
    released = [e for e in r.events if e.kind == "liftoff"]
    tds = [e for e in r.events if e.kind == "touchdown"]
    assert len(released) == len(tds) and all(e.detail == "released by the impact"
                                             for e in released)
    M, I = 4 * p.m, 4 * p.m * p.a ** 2
    ratio = (I + M * p.L ** 2 * math.cos(math.pi / 4)) / (I + M * p.L ** 2)
    s = r.samples
    for e in tds:
        pre, post = np.flatnonzero(s["t"] == e.t)[[0, -1]]
        assert s["qd"][post, 2] / s["qd"][pre, 2] == pytest.approx(ratio, rel=1e-9)


def _held_impact(sys, q, qd, contacts, coulomb=False, mu=0.0):
    """The impact before the unilateral one: every foot down held (Eq. 13)."""
    qd_plus, imp = apply_impact(sys, q, qd, [c[:2] for c in contacts])
    nc = len(contacts)
    return Impact(qd_plus, imp[:2 * nc].reshape(nc, 2).copy(), (HELD,) * nc, 1)


@pytest.mark.parametrize("friction", ["no_slip", "coulomb"])
def test_the_unilateral_impact_leaves_vcrw_results_bit_for_bit(monkeypatch, friction):
    """For VCRW1/2/3 the standing frame takes no impulse, so the unilateral impact
    holds both feet and gives exactly the numbers of the impact that always does."""
    points = [("vcrw1", {}), ("vcrw2", {}),
              ("vcrw1", dict(slope=0.11, k=260.0, c=12.0, b=0.27, a=0.13)),
              ("vcrw2", dict(slope=0.15, b=0.2)), ("vcrw2", dict(slope=0.12, k=300.0, c=8.0))]

    def results():
        out = []
        for model, values in points:
            p = make_params(model, **values)
            c = find_cycle(model, p, opts=engine.options(None, friction, cycle=True))
            assert c.converged
            out.append((tuple(c.z), [(s.T, s.S, s.V) for s in c.steps]))
        mu = 0.5 if friction == "coulomb" else 2.0   # VCRW3 Coulomb walks below 0.7
        run = engine.simulate("vcrw3", make_params("vcrw3", mu=mu), 3.0, friction=friction)
        assert run.failure is None and len(run.steps) > 4
        out.append([(s.T, s.S, s.V, s.energy_input) for s in run.steps])
        return out

    new = results()
    monkeypatch.setattr(hybrid, "unilateral_impact", _held_impact)
    assert results() == new


def test_vcrw3_painleve_value_has_the_controller_in_the_loop():
    """VCRW3's torque holds theta5'' = v in every phase, so it acts like one more
    constraint; the sliding foot's compliance is the one with that row eliminated,
    checked against the KKT system written out with the torque as an unknown. At
    mu = 2 the first rear foot of the paper_sr gait would slide backward with a
    negative one: the exact Coulomb VCRW3 is indeterminate there."""
    from reference_solver import vcrw3
    p = make_params("vcrw3", mu=2.0)
    r, sys, _ = vcrw3.run_walk(p, 1.0, opts=COULOMB)
    assert r.failure is not None and r.failure.reason == "indeterminate_contact"
    q, qd = r.q, r.qd
    x1a, x2a = q[0] - p.L * math.sin(q[2]), q[3] - p.L * math.sin(q[5])
    _, _, pv = painleve_values(sys, q, qd, [(0, x1a, SLIDE_NEG), (1, x2a)], p.mu)
    J, _, _ = jacobian(sys, q, qd, [(0, x1a), (1, x2a)])
    nq = sys.nq
    e = vcrw3.torque_direction()
    JB = J[2:]                                   # foot 2A held, the three pins

    def normal_accel(direction):                 # d(z_1A'')/d(lambda_z), torque solved
        m = len(JB)
        K = np.zeros((nq + m + 1, nq + m + 1))
        K[:nq, :nq] = np.diag(1 / sys.minv)
        K[:nq, nq:nq + m], K[:nq, -1] = -JB.T, -e
        K[nq:nq + m, :nq] = JB
        K[-1, vcrw3.TH5] = 1.0
        rhs = np.zeros(nq + m + 1)
        rhs[:nq] = direction
        return J[1] @ np.linalg.solve(K, rhs)[:nq]
    closed = normal_accel(J[1] + p.mu * J[0]) / normal_accel(J[1])
    assert pv[0] == pytest.approx(closed, rel=1e-9) and closed < 0
