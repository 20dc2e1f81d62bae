"""VCRW3 in the exact model: the controller's error dynamics, the torque's coefficients,
the 4-step cycle, its energy and the open question's presets (docs/vcrw3.md). The
presets' SR and walking limits are checked independently in test_independent_checks.py."""
import math

import numpy as np
import pytest

from reference_solver import vcrw3 as r3
from reference_solver.dynamics import solve_accel
from reference_solver.params import make_params


@pytest.fixture(scope="module")
def p():
    return make_params("vcrw3")          # the default preset (paper_sr)


@pytest.fixture(scope="module")
def walk(p):
    return r3.run_walk(p, 1.4)


@pytest.fixture(scope="module")
def cycle(p):
    c = r3.find_cycle(p)
    assert c.converged, c.notes
    return c


def _phases(r):
    """(start, end) of every contact phase in a WalkResult (between events)."""
    times = sorted({0.0, *[e.t for e in r.events if e.kind in ("touchdown", "liftoff")],
                    float(r.t)})
    return list(zip(times, times[1:]))


def test_theta5_follows_the_double_pole_in_every_phase(p, walk):
    """e = theta5 - theta5d obeys e'' + 20 e' + 100 e = 0 within each phase (the
    linearisation is exact in single and double support), to integration accuracy;
    impacts only reset e' (frame 1's velocity jumps through the pin)."""
    r, _, _ = walk
    s = r.samples
    t, q, qd = s["t"], s["q"], s["qd"]
    checked = 0
    for a, b in _phases(r):
        m = np.flatnonzero((t > a + 1e-9) & (t < b - 1e-9))
        if len(m) < 50:
            continue
        i0 = m[0]
        tt = t[m] - t[i0]
        e0, ed0 = q[i0, 14] - p.theta5d, qd[i0, 14]
        exact = (e0 + (ed0 + 10.0 * e0) * tt) * np.exp(-10.0 * tt)
        assert np.max(np.abs(q[m, 14] - p.theta5d - exact)) < 1e-9
        checked += 1
    assert checked >= 4      # single and double support phases of several steps


def test_torque_is_the_two_evaluation_linearisation(p, walk):
    """The core's closed-loop accelerations equal the open-loop ones plus u N e, with u
    from two open-loop evaluations (tau = 0, tau = e), and give theta5'' = v."""
    r, sys, u = walk
    s = r.samples
    e = r3.torque_direction()
    s0 = sys.sysa[:8] + (np.zeros(15),)
    s1 = sys.sysa[:8] + (e,)
    from reference_solver.dynamics import System
    open0 = System(sys.model, 15, s0, sys.pin_body, sys.pin_r, sys.lock_body,
                   sys.lock_off, sys.foot_body, sys.foot_r)
    open1 = System(sys.model, 15, s1, sys.pin_body, sys.pin_r, sys.lock_body,
                   sys.lock_off, sys.foot_body, sys.foot_r)
    for i in np.linspace(10, len(s["t"]) - 10, 25).astype(int):
        q, qd, ff = s["q"][i], s["qd"][i], s["foot_force"][i]
        contacts = [(k, q[3 * (k % 4)] - sys.foot_r[k] * math.sin(q[3 * (k % 4) + 2]))
                    for k in np.flatnonzero(np.abs(ff).sum(axis=1) > 0)]
        qc, _ = solve_accel(sys, q, qd, contacts)
        q0, _ = solve_accel(open0, q, qd, contacts)
        q1, _ = solve_accel(open1, q, qd, contacts)
        A = q1[14] - q0[14]
        assert A < 0                     # -u acts on the upper body
        assert np.allclose(qc, q0 + u[i] * (q1 - q0), atol=1e-9)
        v = p.KP * (p.theta5d - q[14]) - p.KD * qd[14]
        assert qc[14] == pytest.approx(v, abs=1e-9)


def test_four_step_cycle_is_stable_and_matches_a_long_walk(p, cycle):
    assert cycle.residual < 1e-9
    assert 0 < cycle.floquet_max < 1
    steps, _ = r3.cycle_steps(p, cycle.z)
    assert [s.stance for s in steps] == ["1A", "2A", "3A", "4A"]
    # the descriptors do not repeat every two steps: the torque acts on limb 1 only
    assert r3.pair_difference(steps) > 1e-3
    g = r3.gait(p, "simulate")           # 20 steps after 100 s from the default start
    assert g.failure is None and len(g.steps) == 20
    T = sum(s.T for s in steps) / 4
    assert g.step_period == pytest.approx(T, rel=1e-7)
    assert g.sr == pytest.approx(r3.specific_resistance(steps, p), rel=1e-5)


def test_energy_integral_is_converged(p, cycle):
    """Trapezoid rule between samples and event instants: second order, about 2e-5 of
    the step's energy at ENERGY_SAMPLE_DT (SR is quoted to 4 digits)."""
    coarse, _ = r3.cycle_steps(p, cycle.z, sample_dt=r3.ENERGY_SAMPLE_DT)
    fine, _ = r3.cycle_steps(p, cycle.z, sample_dt=r3.ENERGY_SAMPLE_DT / 4)
    for a, b in zip(coarse, fine):
        assert a.energy_input > 0
        assert a.energy_input == pytest.approx(b.energy_input, rel=5e-5)


@pytest.mark.parametrize("d5", [0.3, 0.15])
def test_paper_theta5d_does_not_walk(d5):
    """The open question: theta5d = 0.3 stops within a few steps for both readings."""
    p = make_params("vcrw3", preset="paper", d5=d5)
    r, _, _ = r3.run_walk(p, 10.0, sample_dt=1e-2)
    assert r.failure is not None and r.failure.reason == "stopped"
    assert len(r.steps) <= 3


def test_consistent_release_lifts_a_loaded_foot_when_release_is_consistent():
    """Under the reading 'consistent_release' the rear foot of the first double support
    leaves while its held normal force is still well positive, exactly where the
    released foot's vertical acceleration crosses zero; docs/model.md's reading holds it
    until lambda_z = 0 (docs/vcrw3.md)."""
    p = make_params("vcrw3", preset="paper")
    lift = {}
    for rd in r3.READINGS:
        r, sys, _ = r3.run_walk(p, 0.3, reading=rd)
        lift[rd] = next(e.t for e in r.events if e.kind == "liftoff")
    assert lift["consistent_release"] < lift["normal_force"] - 0.02
    r, sys, _ = r3.run_walk(p, lift["consistent_release"], reading="normal_force")
    q, qd = r.q, r.qd
    x = [q[3 * (k % 4)] - sys.foot_r[k] * math.sin(q[3 * (k % 4) + 2]) for k in range(8)]
    _, lam = solve_accel(sys, q, qd, [(0, x[0]), (1, x[1])])
    assert lam[1] > 10.0                             # held: 1A still carries > 10 N
    qdd, _ = solve_accel(sys, q, qd, [(1, x[1])])    # released
    zdd = qdd[1] + p.L * math.sin(q[2]) * qdd[2] + p.L * math.cos(q[2]) * qd[2] ** 2
    assert abs(zdd) < 1e-6
