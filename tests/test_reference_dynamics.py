"""The constrained dynamics core against finite differences and its own equations."""
import numpy as np
import pytest

from reference_solver.dynamics import (apply_impact, build_system, forces, jacobian,
                                       solve_accel)
from reference_solver.geometry import SPRINGS, default_start, spring_lengths
from reference_solver.params import make_params


def _state(model, seed=0):
    """A generic (not nominal) state: the default start, perturbed."""
    p = make_params(model)
    q, qd = default_start(model, p)
    rng = np.random.default_rng(seed)
    return p, q + 0.05 * rng.standard_normal(12), qd + 0.5 * rng.standard_normal(12)


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_constraint_jacobian_matches_finite_differences(model):
    p, q, qd = _state(model)
    sys = build_system(model, p)
    contacts = [(0, 0.01), (1, 0.2)]
    J, jdqd, _ = jacobian(sys, q, qd, contacts)
    eps = 1e-6
    fd = np.empty_like(J)
    for j in range(12):
        e = np.zeros(12)
        e[j] = eps
        fd[:, j] = (jacobian(sys, q + e, qd, contacts)[2]
                    - jacobian(sys, q - e, qd, contacts)[2]) / (2 * eps)
    assert np.max(np.abs(J - fd)) < 1e-8
    # Jdot qdot = d/dt (J(q)) qdot along qdot
    jd = (jacobian(sys, q + eps * qd, qd, contacts)[0]
          - jacobian(sys, q - eps * qd, qd, contacts)[0]) / (2 * eps)
    assert np.max(np.abs(jd @ qd - jdqd)) < 1e-7
    assert J.shape == (8 + (2 if model == "vcrw1" else 0), 12)   # 2 feet, 2 pins, locks


def test_spring_force_is_the_gradient_of_elastic_energy_and_dissipation():
    p, q, qd = _state("vcrw2", 1)
    sys = build_system("vcrw2", p)
    h0, ln, f = forces(sys, q, np.zeros(12))
    assert np.allclose(ln, spring_lengths(q, p), atol=1e-14)
    grav = np.zeros(12)
    grav[0::3] = -p.m * p.g * np.sin(p.slope)
    grav[1::3] = p.m * p.g * np.cos(p.slope)

    def pe(x):
        return 0.5 * p.k * np.sum((spring_lengths(x, p) - p.L0) ** 2)

    eps = 1e-6
    grad = np.array([(pe(q + eps * e) - pe(q - eps * e)) / (2 * eps) for e in np.eye(12)])
    assert np.max(np.abs(h0 - grav - grad)) < 1e-6
    # damper: dR/dqd with R = c/2 sum ldot^2, ldot = dl/dq qd
    h1, _, f1 = forces(sys, q, qd)
    dl = np.array([(spring_lengths(q + eps * e, p) - spring_lengths(q - eps * e, p)) / (2 * eps)
                   for e in np.eye(12)])            # (12, 8): dl_j/dq_i
    ldot = dl.T @ qd
    assert np.max(np.abs((h1 - h0) - p.c * dl @ ldot)) < 1e-6
    assert np.allclose(f1 - f, p.c * ldot, atol=1e-6)
    assert len(f) == len(SPRINGS)


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_multipliers_solve_the_equations_of_motion(model):
    p, q, qd = _state(model, 2)
    sys = build_system(model, p)
    contacts = [(0, 0.0), (1, 0.2)]
    qdd, lam = solve_accel(sys, q, qd, contacts)
    J, jdqd, _ = jacobian(sys, q, qd, contacts)
    h, _, _ = forces(sys, q, qd)
    M = np.diag(1 / sys.minv)
    assert np.max(np.abs(M @ qdd + h - J.T @ lam)) < 1e-10       # Eq. (1)
    assert np.max(np.abs(J @ qdd + jdqd)) < 1e-10                 # Eq. (10)


def test_inelastic_impact_loses_the_closed_form_energy_and_spares_the_standing_frame():
    p, q, qd = _state("vcrw2", 3)
    sys = build_system("vcrw2", p)
    # make the standing frame (limbs 1, 3 on foot 1A) consistent with its constraints
    stand = [(0, 0.0)]
    J, _, _ = jacobian(sys, q, qd, stand)
    Minv = np.diag(sys.minv)
    qd = qd - Minv @ J.T @ np.linalg.solve(J @ Minv @ J.T, J @ qd)
    qd_plus, imp = apply_impact(sys, q, qd, [(0, 0.0), (1, 0.2)])
    M = np.diag(1 / sys.minv)
    loss = 0.5 * (qd @ M @ qd - qd_plus @ M @ qd_plus)
    dq = qd - qd_plus
    assert loss > 0
    assert abs(loss - 0.5 * dq @ M @ dq) < 1e-12 * max(1.0, loss)
    J2, _, _ = jacobian(sys, q, qd_plus, [(0, 0.0), (1, 0.2)])
    assert np.max(np.abs(J2 @ qd_plus)) < 1e-12
    # rows: 1A x, z, 2A x, z, pin 1-3 (x, z), pin 2-4 (x, z): frame 1's rows get nothing
    assert np.max(np.abs(imp[[0, 1, 4, 5]])) < 1e-12
    assert np.max(np.abs(qd_plus[[0, 1, 2, 6, 7, 8]] - qd[[0, 1, 2, 6, 7, 8]])) < 1e-12
