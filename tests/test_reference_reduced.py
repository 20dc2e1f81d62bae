"""The integrator's fast path (reference_solver/reduced.py) against the full solve.

With the pins and locks eliminated, a phase's accelerations, feet's forces and
projection are the same equations in other coordinates: they must agree with
``dynamics.accel_ws`` and ``dynamics.project`` to roundoff, for every passive walker
and contact set, on flat and uneven ground; walkers outside the fast path's case
must not take it.
"""
import numpy as np
import pytest

from reference_solver.dynamics import (SLIDE_POS, accel_ws, build_system, n_rows, project,
                                       workspace)
from reference_solver.geometry import default_start, feet
from reference_solver.params import make_params
from reference_solver.reduced import applies, evaluate, phase_project, reduction

#: Contact sets (spokes) each passive walker can stand on; rw8 is one rigid body, so
#: two feet held are redundant for it (the impact releases its rear foot).
CONTACTS = {"vcrw1": [(), (0,), (0, 1)], "vcrw2": [(), (0,), (0, 1)],
            "rw8": [(), (0,)], "tw4": [(), (0,), (0, 1)]}
CASES = [(m, c, rough) for m, sets in CONTACTS.items() for c in sets for rough in (False, True)]


def _phase(model, spokes, rough, seed):
    """A generic state near the default start, and the constraints of ``spokes`` held
    where its feet are (at floor heights of a few mm on uneven ground)."""
    p = make_params(model)
    sys = build_system(model, p)
    q, qd = default_start(model, p)
    rng = np.random.default_rng(seed)
    q = q + 0.02 * rng.standard_normal(q.shape)
    qd = qd + 0.3 * rng.standard_normal(qd.shape)
    f = feet(q, p)
    contacts = [(k, float(f[k, 0])) for k in spokes]
    heights = [float(f[k, 1]) for k in spokes] if rough and spokes else None
    con = sys.constraints(contacts, heights=heights)
    return sys, q, qd, con


@pytest.mark.parametrize("model,spokes,rough", CASES)
def test_reduced_accelerations_are_the_full_solve(model, spokes, rough):
    for seed in range(5):
        sys, q, qd, con = _phase(model, spokes, rough, seed)
        n = n_rows(con)
        ws = workspace(sys.nq, len(sys.sysa[3]), n)
        red = reduction(sys.sysa, con)
        assert applies(red)
        qdd, lam = np.empty(sys.nq), np.zeros(n)
        assert accel_ws(q, qd, sys.sysa, con, qdd, lam, ws)
        f, lam_r = np.empty(2 * sys.nq), np.zeros(n)
        assert evaluate(np.concatenate([q, qd]), f, lam_r, sys.sysa, red, ws)
        assert np.array_equal(f[:sys.nq], qd)
        assert np.max(np.abs(f[sys.nq:] - qdd)) <= 1e-13 * np.max(np.abs(qdd))
        k = 2 * len(spokes)        # the feet's rows (the pins' and locks' are not solved)
        scale = max(1.0, float(np.max(np.abs(lam[:k]), initial=0.0)))
        assert np.max(np.abs(lam_r[:k] - lam[:k]), initial=0.0) <= 1e-13 * scale


@pytest.mark.parametrize("model,spokes,rough", CASES)
def test_reduced_projection_is_the_full_projection(model, spokes, rough):
    """From the constraint manifold perturbed as an integration step leaves it
    (1e-9 m, 1e-7 m/s), both projections land on the same state and report the
    same residual."""
    for seed in range(5):
        sys, q, qd, con = _phase(model, spokes, rough, seed)
        project(q, qd, con, sys.minv)
        rng = np.random.default_rng(100 + seed)
        q = q + 1e-9 * rng.standard_normal(q.shape)
        qd = qd + 1e-7 * rng.standard_normal(qd.shape)
        ws = workspace(sys.nq, len(sys.sysa[3]), n_rows(con))
        red = reduction(sys.sysa, con)
        q1, qd1, q2, qd2 = q.copy(), qd.copy(), q.copy(), qd.copy()
        before = project(q1, qd1, con, sys.minv)
        before_r = phase_project(q2, qd2, con, red, sys.minv, ws)
        assert np.max(np.abs(q2 - q1)) <= 1e-14
        assert np.max(np.abs(qd2 - qd1)) <= 1e-13
        assert before_r == pytest.approx(before, rel=1e-6)
        # and the result is on the manifold: a second projection finds nothing to do
        assert phase_project(q2.copy(), qd2.copy(), con, red, sys.minv, ws) < 1e-13


def test_the_fast_path_is_taken_by_the_passive_walkers_only():
    from reference_solver import vcrw3
    p = make_params("vcrw3")
    sys = vcrw3.build_system(p)
    con = sys.constraints([(0, 0.0)])
    assert not applies(reduction(sys.sysa, con))       # hinge off-centre, feedback torque
    p = make_params("vcrw2")
    sys = build_system("vcrw2", p)
    assert applies(reduction(sys.sysa, sys.constraints([(0, 0.0), (1, 0.23)])))
    sliding = sys.constraints([(0, 0.0, SLIDE_POS), (1, 0.23)], p.mu)
    assert not applies(reduction(sys.sysa, sliding))    # Coulomb: the mixed solve
