"""Throughput of the MuJoCo engine (JSON on stdout).

1. A passive walk through the package (chunked mujoco.rollout, paper coordinates,
   event tracking) against a bare mj_step loop on the same model and timestep, in the
   same process: the package should keep at least 90 % of the bare throughput.
2. gait_batch of 16 parameter sets on 2 threads against the same 16 on 1 thread.
"""
from __future__ import annotations

import json
import sys
import time

import mujoco
import numpy as np

from reference_solver.geometry import default_start
from reference_solver.params import Params
from vcrw_mj import engine
from vcrw_mj.engine import model as vm
from vcrw_mj.engine.contact import CONTACT_V1, DEFAULT
from vcrw_mj.engine.events import Tracker
from vcrw_mj.engine.rollout import initial_state, run_many

MODEL = "vcrw2"
WALK_S = 20.0        # simulated seconds per throughput measurement
REPEATS = 5          # best of, bare and package interleaved (the box is shared)


def _bare(m, d, q0, qd0, nstep: int, python_loop: bool) -> float:
    vm.set_paper_state(MODEL, m, d, q0, qd0)
    d.time = 0.0
    t = time.perf_counter()
    if python_loop:
        for _ in range(nstep):
            mujoco.mj_step(m, d)
    else:
        mujoco.mj_step(m, d, nstep=nstep)
    return nstep / (time.perf_counter() - t)


def _package(m, p, q0, qd0, nstep: int) -> tuple[float, int]:
    tr = Tracker(p, keep_events=False)
    s0 = initial_state(MODEL, m, q0, qd0)
    t = time.perf_counter()
    run_many(MODEL, [m], [p], [s0], [tr.feed],
             t_max=nstep * m.opt.timestep, nthread=1)
    return nstep / (time.perf_counter() - t), len(tr.steps)


def main() -> int:
    p = Params()
    m = vm.build(MODEL, p)
    d = mujoco.MjData(m)
    q0, qd0 = default_start(MODEL, p)
    nstep = int(round(WALK_S / m.opt.timestep))
    bare_c, bare_py, runs = [], [], []
    for _ in range(REPEATS):
        bare_c.append(_bare(m, d, q0, qd0, nstep, False))
        runs.append(_package(m, p, q0, qd0, nstep))
        bare_py.append(_bare(m, d, q0, qd0, nstep, True))
    # the box is shared: ratios are taken within a repeat (measured back to back), and
    # the median over repeats is the figure; best-of throughputs are shown beside it
    ratio_c = [r[0] / b for r, b in zip(runs, bare_c)]
    ratio_py = [r[0] / b for r, b in zip(runs, bare_py)]
    bare_c, bare_py, pkg = max(bare_c), max(bare_py), max(r[0] for r in runs)
    # simulated seconds per wall second through the package, default against v1
    speed = {}
    for c in (DEFAULT, CONTACT_V1):
        mc = vm.build(MODEL, p, c)
        n = int(round(WALK_S / mc.opt.timestep))
        speed[c.version] = max(_package(mc, p, q0, qd0, n)[0] for _ in range(REPEATS)) * mc.opt.timestep
    grid = [p.with_values(b=b, slope=s) for b in np.linspace(0.2, 0.3, 4)
            for s in (0.08, 0.09, 0.1, 0.11)]
    kw = dict(warmup=10.0, nsteps=5)
    t = time.perf_counter()
    seq = engine.gait_batch(MODEL, grid, nthread=1, **kw)
    t_seq = time.perf_counter() - t
    t = time.perf_counter()
    par = engine.gait_batch(MODEL, grid, nthread=2, **kw)
    t_par = time.perf_counter() - t
    same = all((a.step_period == b.step_period) for a, b in zip(seq, par))
    out = {
        "model": MODEL, "timestep_s": m.opt.timestep, "walk_simulated_s": WALK_S,
        "bare_mj_step_nstep_steps_per_s": bare_c,
        "bare_python_mj_step_loop_steps_per_s": bare_py,
        "package_walk_steps_per_s": pkg,
        "package_vs_bare_nstep_median": float(np.median(ratio_c)),
        "package_vs_bare_nstep_per_repeat": ratio_c,
        "package_vs_bare_python_loop_median": float(np.median(ratio_py)),
        "gait_steps_in_walk": runs[0][1],
        "contact_settings": DEFAULT.version,
        "simulated_s_per_wall_s": speed,
        "batch_runs": len(grid), "batch_simulated_s_each": kw["warmup"],
        "batch_1_thread_s": t_seq, "batch_2_threads_s": t_par,
        "batch_speedup": t_seq / t_par,
        "batch_results_identical": same,
        "batch_walking": sum(r.failure is None for r in par),
    }
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
