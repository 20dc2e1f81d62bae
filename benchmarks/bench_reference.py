"""Speed of the exact reference solver (prints one JSON object).

Wall times (``*_s``) and, because the machine may be shared, process CPU times
(``*_cpu_s``, the one core's share actually used) are both reported, best of N.

* sim_100s_s: wall time of ``engine.simulate(model, Table I, 100 s)``, trajectory
  sampled every 2 ms, after a warm-up call (numba compiled/cached);
* cycle_s: wall time of ``cycle.find_cycle`` (warm-up walk, Newton, central-difference
  Floquet multipliers) from the default start;
* scipy: the same compiled right-hand side as our integrator's (``reduced.evaluate``,
  the phase's reduced coordinates) integrated by ``scipy.integrate.solve_ivp``
  (DOP853, same tolerances, a touchdown event, dense output for the same 2 ms samples)
  over the first single-support phase, repeated, scaled up to 100 s, against our
  integrator over the same phase in the same run (CPU times, best of N);
* coulomb: the same 100 s walk and cycle under Coulomb friction (mu = 2), and their
  ratios to the no-slip ones measured in the same run.

Usage: .venv/bin/python benchmarks/bench_reference.py [--repeat N]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np
from scipy.integrate import solve_ivp

from reference_solver import engine
from reference_solver.cycle import find_cycle
from reference_solver.dynamics import build_system, n_rows, workspace
from reference_solver.geometry import default_start
from reference_solver.hybrid import ATOL, RTOL, SAMPLE_DT, walk
from reference_solver.params import make_params
from reference_solver.reduced import evaluate, reduction


def best_of(fn, n, clock=time.perf_counter):
    best = math.inf
    out = None
    for _ in range(n):
        t0 = clock()
        out = fn()
        best = min(best, clock() - t0)
    return best, out


def scipy_phase(model, p, t_phase):
    """solve_ivp over the first single support; returns (wall s, touchdown time s)."""
    sys = build_system(model, p)
    con = sys.constraints([(0, 0.0)])
    q, qd = default_start(model, p)
    nq = sys.nq
    n = n_rows(con)
    lam = np.empty(n)
    red, ws = reduction(sys.sysa, con), workspace(nq, len(sys.sysa[3]), n)

    def rhs(t, y):
        f = np.empty(2 * nq)
        evaluate(y, f, lam, sys.sysa, red, ws)
        return f

    def touchdown(t, y):       # foot 2A reaches the floor
        return y[4] - p.L * math.cos(y[5])
    touchdown.terminal, touchdown.direction = True, -1

    y0 = np.concatenate([q, qd])
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0, t_phase * 1.5), y0, method="DOP853", rtol=RTOL, atol=ATOL,
                    events=touchdown, t_eval=np.arange(0, t_phase, SAMPLE_DT))
    wall = time.perf_counter() - t0
    return wall, float(sol.t_events[0][0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="best of N timings")
    args = ap.parse_args()
    out = {"engine": "reference", "threads": 1, "repeat": args.repeat,
           "load_average_1min": os.getloadavg()[0], "cpus": os.cpu_count()}
    for model in ("vcrw1", "vcrw2"):
        p = make_params(model)
        engine.simulate(model, p, 1.0)                      # compile / load the cache
        find_cycle(model, p)
        t_sim, run = best_of(lambda: engine.simulate(model, p, 100.0), args.repeat)
        c_sim, _ = best_of(lambda: engine.simulate(model, p, 100.0), args.repeat,
                           time.process_time)
        t_cyc, cyc = best_of(lambda: find_cycle(model, p), args.repeat)
        c_cyc, _ = best_of(lambda: find_cycle(model, p), args.repeat, time.process_time)
        # the same first single-support phase with our integrator and with scipy
        sys = build_system(model, p)
        q, qd = default_start(model, p)
        t_ours, r = best_of(lambda: walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0,
                                         t_end=100.0, stop_after=1, record=True), 20,
                            time.process_time)
        t_phase = r.touchdowns[0].t
        t_sp, (_, t_ev) = best_of(lambda: scipy_phase(model, p, t_phase), args.repeat,
                                  time.process_time)
        engine.simulate(model, p, 1.0, friction="coulomb")
        c_sim_c, run_c = best_of(lambda: engine.simulate(model, p, 100.0, friction="coulomb"),
                                 args.repeat, time.process_time)
        opts_c = engine.options(None, "coulomb", cycle=True)
        c_cyc_c, cyc_c = best_of(lambda: find_cycle(model, p, opts=opts_c), args.repeat,
                                 time.process_time)
        out[model] = {
            "sim_100s_s": t_sim,
            "sim_100s_cpu_s": c_sim,
            "sim_steps": len(run.steps),
            "sim_samples": len(run.trajectory.t),
            "sim_failure": None if run.failure is None else run.failure.reason,
            "cycle_s": t_cyc,
            "cycle_cpu_s": c_cyc,
            "cycle_converged": cyc.converged,
            "cycle_period": cyc.period,
            "cycle_floquet_max": cyc.floquet_max,
            "first_phase_simulated_s": t_phase,
            "first_phase_ours_s": t_ours,
            "first_phase_scipy_s": t_sp,
            "scipy_touchdown_time_diff_s": abs(t_ev - t_phase),
            "scipy_100s_estimate_s": t_sp * 100.0 / t_phase,
            "scipy_over_ours_same_phase": t_sp / t_ours,
            "coulomb": {
                "sim_100s_cpu_s": c_sim_c,
                "sim_steps": len(run_c.steps),
                "sim_failure": None if run_c.failure is None else run_c.failure.reason,
                "cycle_cpu_s": c_cyc_c,
                "cycle_converged": cyc_c.converged,
                "sim_over_no_slip": c_sim_c / c_sim,
                "cycle_over_no_slip": c_cyc_c / c_cyc,
            },
        }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
