"""The MuJoCo engine end to end on short walks: records filled, failures named,
batches equal to single runs."""
import numpy as np
import pytest

from reference_solver import geometry as G
from reference_solver.params import ParameterError, Params
from reference_solver.geometry import SPOKES
from reference_solver.records import FAILURE_REASONS
from vcrw_mj import engine
@pytest.fixture(scope="module")
def run2():
    return engine.simulate("vcrw2", Params(), 3.0)


def test_simulate_fills_the_shared_trajectory(run2):
    tr = run2.trajectory
    n = len(tr.t)
    assert run2.failure is None and run2.engine == "mujoco"
    assert tr.q.shape == (n, 12) and tr.qd.shape == (n, 12)
    assert tr.foot_force.shape == (n, 8, 2)
    assert tr.spring_length.shape == (n, 8) and tr.spring_force.shape == (n, 8)
    assert tr.t[-1] == pytest.approx(3.0, abs=1e-9)
    p = Params()
    np.testing.assert_allclose(tr.spring_length, G.spring_lengths(tr.q, p), atol=1e-12)
    # springs of the nominal octagon are in tension (side 0.191 m > L0 = 0.1 m)
    assert (tr.spring_force[0] > 0).all()
    # the walker starts from the default start
    q0, qd0 = G.default_start("vcrw2", p)
    np.testing.assert_allclose(tr.q[0], q0, atol=1e-12)
    np.testing.assert_allclose(tr.qd[0], qd0, atol=1e-12)
    # a stance foot carries about the weight, the others nothing
    fn = tr.foot_force[..., 1]
    assert np.median(fn.sum(axis=1)) == pytest.approx(4 * p.m * p.g * np.cos(p.slope), rel=0.1)


def test_touchdowns_follow_the_ring(run2):
    td = [e.spoke for e in run2.trajectory.events if e.kind == "touchdown"]
    stances = [s.stance for s in run2.steps]
    assert len(stances) >= 5
    for a, b in zip(stances, stances[1:]):
        assert SPOKES.index(b) == (SPOKES.index(a) + 1) % 8
    assert set(stances) <= set(td)
    for s in run2.steps:
        assert 0.3 < s.T < 0.7 and 0.2 < s.S < 0.26 and 0.0 <= s.dls_fraction < 0.5


def test_level_ground_does_not_walk():
    run = engine.simulate("vcrw1", Params(slope=0.0), 10.0)
    assert run.failure is not None
    assert run.failure.reason in ("stopped", "rolled_back", "wrong_tip")
    assert run.failure.reason in FAILURE_REASONS


def test_low_friction_slips():
    run = engine.simulate("vcrw1", Params(mu=0.05), 3.0)
    assert run.failure is not None and run.failure.reason == "slip"


def test_cycle_method_is_refused():
    with pytest.raises(ParameterError):
        engine.gait("vcrw1", Params(), "cycle")


def test_batch_equals_single_runs():
    ps = [Params(), Params(b=0.2), Params(slope=0.0)]
    kw = dict(warmup=3.0, nsteps=3)
    batch = engine.gait_batch("vcrw2", ps, nthread=2, **kw)
    single = [engine.gait_batch("vcrw2", [p], nthread=1, **kw)[0] for p in ps]
    for a, b in zip(batch, single):
        assert a.to_json()["steps"] == b.to_json()["steps"]
        assert (a.failure is None) == (b.failure is None)
    assert batch[0].failure is None and len(batch[0].steps) == 3
    assert batch[2].failure is not None


def test_a_failed_gait_has_no_note_of_a_mean():
    """A walk that stopped averaged no steps: its notes said "mean of 20 steps after
    100 s of walking" (Table I's walkers) and "mean of 0 steps" (VCRW3) all the same."""
    from reference_solver.params import make_params
    from vcrw_mj.engine import vcrw3
    walks, stops = engine.gait_batch("vcrw2", [Params(), Params(slope=0.01)], nthread=1,
                                     warmup=3.0, nsteps=3)
    assert walks.failure is None and "mean of 3 steps after 3 s of walking" in walks.notes
    stopped = vcrw3.gait(make_params("vcrw3", preset="paper", theta5d=0.1), settle=5.0,
                         n_steps=4)
    for g in (stops, stopped):
        assert g.failure is not None and not any("mean of" in n for n in g.notes)
    assert not any("Floquet" in n for n in stopped.notes)   # no cycle to estimate it on
