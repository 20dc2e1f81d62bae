"""VCRW3 in MuJoCo: the motor's sign, the controller's A and B against the exact model,
theta5 tracking, energy per step, and the cross-validation rows of docs/vcrw3.md."""
import mujoco
import numpy as np
import pytest

from reference_solver import vcrw3 as r3
from reference_solver.geometry import default_start
from reference_solver.params import make_params
from vcrw_mj.engine import model as vm
from vcrw_mj.engine import vcrw3 as m3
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
    ctl = m3.Controller(m, lay, p, impact_hold=m3.CONTACT.timeconst)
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


def test_A_and_B_match_the_exact_single_support(p):
    """MuJoCo's two-evaluation A, B in single support against the exact model's at the
    same state (soft contact: within 1 %)."""
    m, d, lay, ctl = _loaded(p)
    mujoco.mj_step1(m, d)
    A, B = ctl.coefficients(d)
    q, qd = vm.paper_from_state("vcrw3", m, d)
    sys = r3.build_system(p)
    ff = np.zeros((8, 2))
    ff[0] = (0.0, 1.0)                   # foot 1A held
    _, A_ref, B_ref = r3.io_coefficients(sys, p, q, qd, ff)[0]
    assert A == pytest.approx(A_ref, rel=1e-2)
    assert B == pytest.approx(B_ref, rel=1e-2, abs=0.05)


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
    """MuJoCo against the exact model under the lift-off reading that a compliant
    contact realises (consistent_release, docs/vcrw3.md): T, S, V, SR within 3 %."""
    mj, ref = gaits
    g = ref["consistent_release"]
    assert g.failure is None and mj.failure is None
    assert mj.step_period == pytest.approx(g.step_period, rel=0.03)
    assert mj.step_length == pytest.approx(g.step_length, rel=0.03)
    assert mj.speed == pytest.approx(g.speed, rel=0.03)
    assert mj.sr == pytest.approx(g.sr, rel=0.03)


def test_no_torque_impulse_at_impacts(p):
    """Linearising through MuJoCo's few-step impact would put hundreds of N m on limb 1
    as frame 1 lands; the controller holds u for one contact time constant instead,
    so the torque stays of the exact model's size (a few N m)."""
    held = m3.walk(p, 1.5)
    assert np.max(np.abs(held.trajectory.u)) < 10.0
    m = vm.build("vcrw3", p, m3.CONTACT)
    d = mujoco.MjData(m)
    lay = Layout.of("vcrw3", m)
    vm.set_paper_state("vcrw3", m, d, *default_start("vcrw3", p))
    ctl = m3.Controller(m, lay, p, impact_hold=0.0)
    peak = 0.0
    while d.time < 1.5:
        mujoco.mj_step1(m, d)
        peak = max(peak, abs(ctl.torque(d)))
        mujoco.mj_step2(m, d)
    assert peak > 50.0
