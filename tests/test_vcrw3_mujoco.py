"""VCRW3 in MuJoCo: the motor's sign, the controller's A and B against the exact model,
its sensed contact phase, theta5 tracking, energy per step, where MuJoCo's contact
releases the rear foot, and the cross-validation rows of docs/vcrw3.md."""
import mujoco
import numpy as np
import pytest

from reference_solver import vcrw3 as r3
from reference_solver.geometry import default_start
from reference_solver.params import make_params
from vcrw_mj.engine import model as vm
from vcrw_mj.engine import vcrw3 as m3
from vcrw_mj.engine.contact import CONTACT_V1
from vcrw_mj.engine.names import Layout


@pytest.fixture(scope="module")
def p():
    return make_params("vcrw3")          # the default preset (paper_sr)


def _loaded(p):
    """Model and data at the default start, settled onto the floor for 5 steps."""
    m = vm.build("vcrw3", p, m3.CONTACT)
    d = mujoco.MjData(m)
    lay = Layout.of("vcrw3", m)
    vm.set_paper_state("vcrw3", m, d, *default_start("vcrw3", p))
    ctl = m3.Controller(m, lay, p)
    for _ in range(5):
        mujoco.mj_step1(m, d)
        ctl.torque(d)
        mujoco.mj_step2(m, d)
    return m, d, lay, ctl


def test_motor_puts_plus_u_on_limb1_and_minus_u_on_the_upper_body(p):
    m, d, lay, _ = _loaded(p)
    d.ctrl[lay.motor] = 1.0
    mujoco.mj_forward(m, d)
    f = d.qfrc_actuator
    # generalized forces on th1 (root) and on the hinge th5 - th1: +1 on limb 1, -1 on
    # the upper body is -1 on the hinge coordinate and 0 on the root angle's total
    assert f[lay.qvel["th5"]] == pytest.approx(-1.0)
    assert f[lay.qvel["th1"]] == pytest.approx(0.0)


@pytest.mark.parametrize("feet", [[0], [0, 1], [7, 0]])
def test_A_and_B_match_the_exact_phase(p, feet):
    """MuJoCo's A, B (its mass matrix, forces and foot Jacobians, the phase's feet held
    rigidly) against the exact model's io_coefficients at the same state, in single
    and double support: the same formula, so to rounding (1e-9)."""
    m, d, lay, ctl = _loaded(p)
    mujoco.mj_step1(m, d)
    A, B = ctl.coefficients(d, feet)
    q, qd = vm.paper_from_state("vcrw3", m, d)
    sys = r3.build_system(p)
    ff = np.zeros((8, 2))
    ff[feet, 1] = 1.0                    # these feet held
    _, A_ref, B_ref = r3.io_coefficients(sys, p, q, qd, ff)[0]
    assert A == pytest.approx(A_ref, rel=1e-9)
    assert B == pytest.approx(B_ref, rel=1e-9, abs=1e-9)


def _phase_accel_as_written(m, d, ctl, feet):
    """The held-feet system [[M, J^T], [J, 0]] [qacc; f] = [qfrc_passive - qfrc_bias,
    u's column; -J' qd, 0] assembled afresh in numpy and solved."""
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    J, Jdqd = [], []
    jac, jacdot = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for k in feet:
        mujoco.mj_jacSite(m, d, jac, None, ctl.site[k])
        mujoco.mj_jacDot(m, d, jacdot, None, d.site_xpos[ctl.site[k]], ctl.body[k])
        J.append(jac[[0, 2]])
        Jdqd.append(jacdot[[0, 2]] @ d.qvel)
    J = np.concatenate(J) if J else np.zeros((0, m.nv))
    Jdqd = np.concatenate(Jdqd) if Jdqd else np.zeros(0)
    nv, nc = m.nv, len(Jdqd)
    K = np.zeros((nv + nc, nv + nc))
    K[:nv, :nv], K[:nv, nv:], K[nv:, :nv] = M, J.T, J
    rhs = np.zeros((nv + nc, 2))
    rhs[:nv, 0], rhs[nv:, 0], rhs[:nv, 1] = d.qfrc_passive - d.qfrc_bias, -Jdqd, ctl.e
    sol = np.linalg.solve(K, rhs)
    return sol[:nv, 0], sol[:nv, 1]


def test_phase_accel_is_the_held_feet_system_bit_for_bit(p):
    """The controller keeps one linear system per number of held feet and rewrites
    only its changing blocks: its accelerations equal the system assembled afresh, to
    the last bit, whatever phases came before (single, double and no support)."""
    m, d, lay, ctl = _loaded(p)
    mujoco.mj_step1(m, d)
    for feet in ([0], [0, 1], [], [7, 0], [0], [1, 2], [0, 1]):
        got = ctl.phase_accel(d, feet)
        want = _phase_accel_as_written(m, d, ctl, feet)
        for g, w in zip(got, want):
            assert g.tobytes() == w.tobytes(), feet


def test_a_one_step_dropout_keeps_the_phase(p):
    """Hysteresis: a held foot off the floor for one step stays in the phase; after
    RELEASE_HOLD_S off it leaves, and at once if its tip rises RELEASE_RISE_M."""
    m, d, lay, ctl = _loaded(p)
    assert ctl.held == [0]
    low = [0.0] * 8
    t0 = d.time
    assert ctl.update(t0, [], low) == [0]                     # one step off
    assert ctl.update(t0 + 5e-4, [0], low) == [0]             # back
    assert ctl.update(t0 + 1e-3, [], low) == [0]              # off from here
    assert ctl.update(t0 + 1e-3 + 0.5 * m3.RELEASE_HOLD_S, [], low) == [0]
    assert ctl.update(t0 + 1e-3 + 1.01 * m3.RELEASE_HOLD_S, [], low) == []
    ctl.update(t0, [0, 1], low)
    up = [2 * m3.RELEASE_RISE_M] + [0.0] * 7
    assert ctl.update(t0 + 1e-4, [1], up) == [1]              # 1A's tip is up: gone


def test_theta5_tracks_in_single_support(p):
    """Before the first touchdown theta5 follows the double pole at -10 (MuJoCo's
    integrator and soft contact: within 1e-3 rad)."""
    run = m3.walk(p, 0.15)
    tr = run.trajectory
    t = tr.t
    e = tr.q[:, 14] - p.theta5d
    i0 = int(np.searchsorted(t, 0.01))
    tt = t[i0:] - t[i0]
    exact = (e[i0] + (tr.qd[i0, 14] + 10 * e[i0]) * tt) * np.exp(-10 * tt)
    assert np.max(np.abs(e[i0:] - exact)) < 1e-3


@pytest.fixture(scope="module")
def gaits(p):
    mj = m3.gait(p, settle=20.0, n_steps=8)
    ref = {rd: r3.gait(p, "cycle", reading=rd) for rd in r3.READINGS}
    return mj, ref


def test_energy_filled_per_step(gaits):
    mj, ref = gaits
    for g in (mj, ref["normal_force"]):
        assert g.failure is None
        assert all(s.energy_input is not None and s.energy_input > 0 for s in g.steps)


def test_cross_validation_within_3_percent(gaits):
    """MuJoCo against docs/model.md's normal_force reading (the rear foot held until
    its normal force reaches zero): T, S, V, SR within 3 %; the consistent_release
    reading, whose rear foot leaves 30 ms earlier, is 7 % shorter (docs/vcrw3.md)."""
    mj, ref = gaits
    g = ref["normal_force"]
    assert g.failure is None and mj.failure is None
    assert mj.step_period == pytest.approx(g.step_period, rel=0.03)
    assert mj.step_length == pytest.approx(g.step_length, rel=0.03)
    assert mj.speed == pytest.approx(g.speed, rel=0.03)
    assert mj.sr == pytest.approx(g.sr, rel=0.03)
    early = ref["consistent_release"]
    assert 0.05 < early.step_period / mj.step_period - 1 < 0.09


def test_no_torque_impulse_at_impacts(p):
    """MuJoCo's impact lasts a few timesteps; a linearisation of MuJoCo's contact
    solution would cancel it on the upper body with hundreds of N m on limb 1. The
    phase's rigid linearisation gives the exact model's torque through impacts: a few
    N m, the largest |u| over the first 1.5 s the reference's within 10 %."""
    held = m3.walk(p, 1.5)
    u_ref = r3.run_walk(p, 1.5, reading="consistent_release")[2]
    assert np.max(np.abs(held.trajectory.u)) < 10.0
    assert np.max(np.abs(held.trajectory.u)) == pytest.approx(np.max(np.abs(u_ref)), rel=0.10)


def _replayed_liftoff(p, contact, t_ref, u):
    """With the exact model's torque u(t) replayed open loop (no feedback), when
    MuJoCo's rear foot 1A starts its first 10 ms without force, after 2A lands."""
    class Replay(m3.Controller):
        def __call__(self, d):
            self.u = float(np.interp(d.time, t_ref, u))
            d.ctrl[self.a] = self.u
            return self.u
        torque = __call__

    m = vm.build("vcrw3", p, contact)
    d = mujoco.MjData(m)
    lay = Layout.of("vcrw3", m)
    vm.set_paper_state("vcrw3", m, d, *default_start("vcrw3", p))
    ctl = Replay(m, lay, p)
    zero_since, landed = None, False
    while d.time < 0.3:
        mujoco.mj_step1(m, d)
        ctl(d)
        mujoco.mj_step2(m, d)
        fz = lay.foot_forces(d.sensordata)[:, 1]
        landed = landed or fz[1] > 0
        if landed and fz[0] <= 0:
            zero_since = d.time if zero_since is None else zero_since
            if d.time - zero_since >= 0.01:
                return zero_since
        else:
            zero_since = None
    return None


def test_the_rear_foot_is_held_until_its_normal_force_vanishes(p):
    """The evidence of docs/vcrw3.md, with the exact model's torque (reading
    normal_force) replayed open loop: at VCRW3's settings MuJoCo's rear foot 1A
    leaves within 5 ms of the exact lift-off (its normal force reaching zero); at
    MuJoCo's default impedance (0.9 at zero penetration, mj-contact-1) its force
    flickers out and it leaves near the consistent_release lift-off, more than
    20 ms early. The release is the contact's impedance, not the controller."""
    r, _, u = r3.run_walk(p, 0.3)                       # normal_force
    held_lift = [e.t for e in r.events if e.kind == "liftoff"][0]
    rel = r3.run_walk(p, 0.3, reading="consistent_release")[0]
    consistent_lift = [e.t for e in rel.events if e.kind == "liftoff"][0]
    t_ref = r.samples["t"]
    assert held_lift - consistent_lift > 0.02
    held = _replayed_liftoff(p, m3.CONTACT, t_ref, u)
    assert held is not None and abs(held - held_lift) < 0.005, (held, held_lift)
    stiff = _replayed_liftoff(p, CONTACT_V1, t_ref, u)
    assert stiff is not None and abs(stiff - consistent_lift) < 0.01, (stiff, consistent_lift)


def test_a_failed_walk_ends_at_its_failure():
    """The walk is tracked a block (2 s) at a time: a failure found in a block ends
    the samples and the run there; the walk went on to the block's end before, and
    its log showed the wheel walking on after a 'stopped'."""
    p = make_params("vcrw3", preset="paper_sr", omega0=0.2)
    run = m3.walk(p, 5.0)
    f = run.failure
    assert f is not None and f.t < 0.1
    assert run.trajectory.t[-1] <= f.t and run.duration == run.trajectory.t[-1]
    assert f.t - run.duration < 2 * m3.CONTACT.timestep


def test_a_singular_controller_system_is_a_numerical_failure(monkeypatch):
    """Held feet whose rows leave the controller's system singular (a third foot
    down) end the walk as 'numerical', with the samples up to it, not a traceback."""
    real = m3.Controller.torque

    def torque(self, d):
        if d.time > 0.3:
            raise np.linalg.LinAlgError("Singular matrix")
        return real(self, d)
    monkeypatch.setattr(m3.Controller, "torque", torque)
    run = m3.walk(make_params("vcrw3", preset="paper_sr"), 2.0)
    f = run.failure
    assert f.reason == "numerical" and "singular constraint matrix" in f.detail
    assert f.t == pytest.approx(0.3, abs=1e-3) and run.trajectory.t[-1] <= f.t
    assert run.steps == [s for s in run.steps if s.t0 + s.T <= f.t]
