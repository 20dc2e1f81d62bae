"""Hardening: 1000 s of walking at Table I (slope 0.1 rad) without drift.

Reference (VCRW1 and VCRW2): the largest constraint residual met before any
projection stays below DRIFT_MAX, and the last steps equal the Newton cycle's step.
MuJoCo (VCRW1 and VCRW2, about 25-45 s each on one core): no MuJoCo warning in the
whole run, and the last steps equal MuJoCo's own steady steps after
100 s, and stay within 1 % of the reference cycle on T, S and V at the default
mu = 2 (the README's claim for Table I).
"""
from __future__ import annotations

import numpy as np
import pytest

from reference_solver import engine as ref
from reference_solver.dynamics import build_system
from reference_solver.geometry import default_start
from reference_solver.hybrid import walk
from reference_solver.params import make_params
from vcrw_mj.engine import model as vm
from vcrw_mj.engine.contact import DEFAULT
from vcrw_mj.engine import PERIOD_RTOL
from vcrw_mj.engine.events import Tracker
from vcrw_mj.engine.rollout import initial_state, run_many

#: Simulated time of a long run [s].
LONG_S = 1000.0
#: Largest constraint residual allowed over the run (pins, stance feet, locks) [m, m/s].
DRIFT_MAX = 1e-9
#: Reference's last steps against its Newton cycle: relative on T, absolute on S [m].
#: (Seen: 1e-10 and 4e-12 m; the cycle's Floquet multipliers are about 0.6.)
CYCLE_T_RTOL, CYCLE_S_ATOL = 1e-8, 1e-9
#: Number of last steps compared.
LAST = 20
#: MuJoCo's mean T and S over its last steps against its mean after 100 s (relative;
#: seen: 4e-5 on T, 1e-5 on S).
MJ_MEAN_RTOL = 1e-3
#: MuJoCo's steady T, S, V against the reference cycle at Table I, mu = 2 (README:
#: "At the user default mu = 2, Table I is still within 1 %").
TABLE_I_MU2_RTOL = 0.01


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_reference_1000_s_no_drift_on_the_cycle(model):
    p = make_params(model)
    sys = build_system(model, p)
    q, qd = default_start(model, p)
    r = walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0, t_end=LONG_S)
    assert r.failure is None, r.failure
    assert r.t >= LONG_S
    assert r.max_drift < DRIFT_MAX, r.max_drift
    assert np.isfinite(r.q).all() and np.isfinite(r.qd).all()
    assert len(r.steps) > 1500
    cyc = ref.gait(model, p, "cycle")
    assert cyc.failure is None and cyc.period == 1
    star = cyc.steps[0]
    for s in r.steps[-LAST:]:
        assert abs(s.T - star.T) <= CYCLE_T_RTOL * star.T, (s.T, star.T)
        assert abs(s.S - star.S) <= CYCLE_S_ATOL, (s.S, star.S)
        assert abs(s.dls_fraction - star.dls_fraction) <= 1e-6
        assert s.flags == star.flags


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_mujoco_1000_s_no_warnings_steady(model):
    p = make_params(model)
    m = vm.build(model, p, DEFAULT)
    tracker = Tracker(p, keep_events=False)
    warnings: list[str] = []
    final_ok = []

    def consume(block) -> bool:
        warnings.extend(block.warnings)    # a single run: MuJoCo's warnings are its own
        final_ok.append(bool(block.finite.all()))
        return tracker.feed(block)

    run_many(model, [m], [p], [initial_state(model, m, *default_start(model, p))],
             [consume], t_max=LONG_S, contact=DEFAULT, nthread=1)
    assert tracker.failure is None, tracker.failure
    assert warnings == []
    assert all(final_ok)
    steps = tracker.steps
    assert steps[-1].t0 > LONG_S - 5.0
    early = [s for s in steps if s.t0 >= 100.0][:LAST]
    late = steps[-LAST:]
    for name in ("T", "S"):
        e = np.mean([getattr(s, name) for s in early])
        last = np.array([getattr(s, name) for s in late])
        assert abs(last.mean() - e) <= MJ_MEAN_RTOL * abs(e), (name, last.mean(), e)
        assert np.all(np.abs(last - e) <= PERIOD_RTOL * abs(e)), name
    assert p.mu == 2.0
    star = ref.gait(model, p, "cycle").steps[0]
    T = np.mean([s.T for s in late])
    S = np.mean([s.S for s in late])
    for got, want in ((T, star.T), (S, star.S), (S / T, star.V)):
        assert abs(got / want - 1) <= TABLE_I_MU2_RTOL, (got, want)
