"""Where the MuJoCo engine's time goes, and its batches (JSON on stdout).

1. The cost of one MuJoCo step of VCRW2 (bare ``mj_step`` in C, ``nstep``) for RK4
   and implicitfast at the default's finest and coarsest timesteps.
2. A 20 s walk through the package (the compiled event-aware loop, paper
   coordinates, event tracking) split into its parts, CPU time per simulated
   second: the compiled loop alone (samples recorded, nothing tracked), the whole
   walk, and what the bare steps of the same step sizes would cost; the same for
   mj-contact-2 (uniform 1 ms) through the loop and through mujoco.rollout in 1 s
   chunks (the engine's previous path).
3. gait_batch of 16 parameter sets on 2 threads against the same 16 on 1 thread.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from reference_solver.geometry import default_start
from reference_solver.params import Params
from vcrw_mj import engine
from vcrw_mj.engine import model as vm
from vcrw_mj.engine.contact import CONTACT_V2, DEFAULT
from vcrw_mj.engine.events import Tracker, impact_window
from vcrw_mj.engine.names import Layout
from vcrw_mj.engine.rollout import STATE_SPEC, initial_state, run_many
from vcrw_mj.engine.stepper import Ladder, advance

MODEL = "vcrw2"
WALK_S = 20.0        # simulated seconds per measurement
REPEATS = 3          # best of (the box is shared)


def _best(call) -> float:
    best = np.inf
    for _ in range(REPEATS):
        t = time.process_time()
        call()
        best = min(best, time.process_time() - t)
    return best


def step_cost(p, c, dt, integrator) -> float:
    """CPU seconds per bare mj_step."""
    m = vm.build(MODEL, p, c)
    m.opt.timestep = dt
    m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    d = mujoco.MjData(m)
    n = int(round(2.0 / dt))

    def run():
        vm.set_paper_state(MODEL, m, d, *default_start(MODEL, p))
        mujoco.mj_step(m, d, nstep=n)
    return _best(run) / n


def walk_parts(p, c) -> dict:
    m = vm.build(MODEL, p, c)
    lay = Layout.of(MODEL, m)
    s0 = initial_state(MODEL, m, *default_start(MODEL, p))
    rows = int(np.ceil(1.0 / c.timestep)) + 2
    out, sens = np.empty((rows, 1 + m.nq + m.nv)), np.empty((rows, m.nsensordata))
    counts = {}

    def loop_only():
        lad = Ladder(m, c)
        mujoco.mj_setState(m, lad.data, s0, STATE_SPEC)
        dts = []
        while lad.data.time < WALK_S - 1e-9:
            n = advance(lad, lay, min(WALK_S, lad.data.time + 1.0), out, sens)
            dts.append(np.diff(np.r_[out[:n, 0], lad.data.time]))
        counts["dt"] = np.concatenate(dts)

    def whole():
        tr = Tracker(p, keep_events=False, impact_window=impact_window(c))
        run_many(MODEL, [m], [p], [s0], [tr.feed], t_max=WALK_S, contact=c, nthread=1)
        counts["steps"] = len(tr.steps)

    t_loop, t_whole = _best(loop_only), _best(whole)
    dt = counts["dt"]
    bare = sum(np.sum(np.isclose(dt, h)) * step_cost(p, c, h, c.integrator)
               for h in c.timesteps)
    return {"mujoco_steps_per_simulated_s": len(dt) / WALK_S,
            "bare_mj_step_ms_per_simulated_s": bare / WALK_S * 1e3,
            "compiled_loop_ms_per_simulated_s": t_loop / WALK_S * 1e3,
            "whole_walk_ms_per_simulated_s": t_whole / WALK_S * 1e3,
            "tracking_and_python_share": 1 - t_loop / t_whole,
            "loop_over_bare": t_loop / bare,
            "gait_steps_in_walk": counts["steps"]}


def rollout_path(p, c) -> float:
    """CPU ms per simulated second of mujoco.rollout in 1 s chunks, samples tracked."""
    m = vm.build(MODEL, p, c)
    s0 = initial_state(MODEL, m, *default_start(MODEL, p))
    lay = Layout.of(MODEL, m)
    nstep = int(round(1.0 / c.timestep))

    def run():
        from vcrw_mj.engine.rollout import Block
        tr = Tracker(p, keep_events=False, impact_window=impact_window(c))
        state = s0
        with mj_rollout.Rollout(nthread=1) as roller:
            for _ in range(int(WALK_S)):
                st, se = roller.rollout(m, mujoco.MjData(m), state, nstep=nstep)
                pre = np.vstack([state[None], st[0, :-1]])
                tr.feed(Block(MODEL, lay, 0.0, m.nq, m.nv, pre, se[0]))
                state = st[0, -1]
    return _best(run) / WALK_S * 1e3


def main() -> int:
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.
                            RawDescriptionHelpFormatter).parse_args()   # no options
    p = Params()
    engine.gait_batch(MODEL, [p], nthread=1, warmup=1.0)       # compiled code loaded
    out = {"model": MODEL, "walk_simulated_s": WALK_S, "contact_settings": DEFAULT.version,
           "mj_step_us": {f"{integ} {dt * 1e3:g} ms": step_cost(p, DEFAULT, dt, integ) * 1e6
                          for integ in ("rk4", "implicitfast")
                          for dt in (DEFAULT.timestep, DEFAULT.timestep_max)}}
    out["walk_default"] = walk_parts(p, DEFAULT)
    out["walk_mj_contact_2"] = walk_parts(p, CONTACT_V2)
    out["walk_mj_contact_2_through_mujoco_rollout_ms_per_simulated_s"] = rollout_path(p, CONTACT_V2)
    grid = [p.with_values(b=b, slope=s) for b in np.linspace(0.2, 0.3, 4)
            for s in (0.08, 0.09, 0.1, 0.11)]
    kw = dict(warmup=10.0, nsteps=5)
    t = time.perf_counter()
    seq = engine.gait_batch(MODEL, grid, nthread=1, **kw)
    t_seq = time.perf_counter() - t
    t = time.perf_counter()
    par = engine.gait_batch(MODEL, grid, nthread=2, **kw)
    t_par = time.perf_counter() - t
    out.update({
        "batch_runs": len(grid), "batch_simulated_s_each": kw["warmup"],
        "batch_1_thread_s": t_seq, "batch_2_threads_s": t_par,
        "batch_speedup": t_seq / t_par,
        "batch_results_identical": all(a.step_period == b.step_period
                                       for a, b in zip(seq, par)),
        "batch_walking": sum(r.failure is None for r in par),
    })
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
