"""Throughput of walking and of MFPT trials in both engines (prints one JSON object).

Figures are CPU times of this process (one core) unless named wall; on a shared
machine read the ratios, which are taken in one run.

* walk: walking steps simulated per core-second, VCRW1 and VCRW2 from the default
  start on flat ground for WALK_S s without recording samples (what an MFPT trial
  does): the exact solver's hybrid.walk at its default tolerance (``reference``,
  rtol 1e-10) and at the trials' (``reference_trials``, reference_solver.trials,
  rtol 1e-9), and MuJoCo's batched trials (vcrw_mj.engine.trials, one thread) at its
  validated default contact settings; best of REPEAT. ``reference_over_mujoco`` is
  the ratio of the trials' figures.
* where_time_goes: the exact solver's step, taken apart: the share of its time in the
  compiled phase integrator (the rest is Python between phases), integration steps
  and right-hand-side evaluations per walking step (in ``walk``), and the cost of one
  right-hand side as the integrator evaluates it (reduced coordinates,
  reference_solver/reduced.py), of the full multiplier solve it replaces and of the
  latter's parts (forces, constraint rows, Gram matrix J M^-1 J^T, Cholesky), and of
  the projection after each step, reduced and full.
* mfpt: ``vcrw mfpt`` points (VCRW2, sigma = SIGMA, corr 0.1, max 200 steps, --jobs 2)
  as the command runs them: trials per wall second in each engine, and for the
  reference a point of TRIALS_BIG trials against TRIALS_SMALL: wall time and the peak
  memory (resident set of the command and its workers, sampled every 0.1 s).

Usage: .venv/bin/python benchmarks/bench_throughput.py [--quick] [--exact-only]
  (--quick: QUICK_REPEAT repeats, 2000 trials for the big point; --exact-only: the exact
  solver's walk and where_time_goes only, no MuJoCo and no MFPT points)
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from importlib.metadata import version

import numpy as np

WALK_S = 100.0
#: Repeats of each walk, best taken: a shared VM's dips (a third off the speed in one
#: 100 s walk of thirty, 2026-12-17) must not make the figure.
REPEAT = 5
QUICK_REPEAT = 3
SIGMA = 0.006
TRIALS_SMALL, TRIALS_BIG = 1000, 10000
MUJOCO_TRIALS = 32


def cpu_model() -> str:
    """The processor's name, so that figures from different days can be told apart:
    the same code has run MuJoCo's step 2.7 times slower on one shared VM than on
    another (docs/robustness.md, "Throughput")."""
    try:
        with open("/proc/cpuinfo") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
    except OSError:
        names = []
    return names[0] if names else (platform.processor() or platform.machine())


def best_cpu(fn, n):
    best, out = math.inf, None
    for _ in range(n):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out


def reference_walk(model: str, n: int, opts=None):
    from reference_solver.dynamics import build_system
    from reference_solver.geometry import default_start
    from reference_solver.hybrid import walk
    from reference_solver.params import make_params
    p = make_params(model)
    sys_ = build_system(model, p)
    q, qd = default_start(model, p)
    run = lambda: walk(sys_, p, q, qd, contacts=[(0, 0.0)], lead=0, t_end=WALK_S,  # noqa
                       opts=opts)
    run()                                                   # compile / load the cache
    cpu, r = best_cpu(run, n)
    # where the time goes: the compiled integrator's share (its wall time per call)
    from reference_solver import integrator as ig
    inner = [0.0]
    original = ig.run_phase

    def timed(*a):
        t0 = time.perf_counter()
        out = original(*a)
        inner[0] += time.perf_counter() - t0
        return out
    ig.run_phase = timed
    try:
        t0 = time.perf_counter()
        run()
        total = time.perf_counter() - t0
    finally:
        ig.run_phase = original
    steps = len(r.steps)
    return {"steps": steps, "cpu_s": cpu, "steps_per_core_s": steps / cpu,
            "compiled_share": inner[0] / total,
            "integration_steps_per_step": r.n_steps_integrator / steps,
            "rhs_per_step": r.n_rhs / steps}


def rhs_parts(model: str, loops: int = 200_000) -> dict:
    """The cost of one right-hand side in double support and of its parts [us]: as the
    integrator evaluates it (``rhs``: reduced coordinates, per stage of a step's
    stage loop), the full multiplier solve it replaces (``rhs_full``: dynamics.accel_ws,
    still taken by VCRW3 and sliding feet) and the parts of the latter (forces,
    constraint rows, Gram matrix, Cholesky); the projection after a step, reduced and
    full."""
    from numba import njit

    from reference_solver import integrator as ig
    from reference_solver.dynamics import (_forces, _gram, _rows, accel_ws, build_system,
                                           n_rows, project, workspace)
    from reference_solver.geometry import default_start
    from reference_solver.linalg import cholesky_solve
    from reference_solver.params import make_params
    from reference_solver.reduced import phase_project, reduction
    p = make_params(model)
    s = build_system(model, p)
    q, qd = default_start(model, p)
    con = s.constraints([(0, 0.0), (1, 0.23)])
    n = n_rows(con)
    ws = workspace(s.nq, len(s.sysa[3]), n)
    red = reduction(s.sysa, con)

    @njit
    def part(N, which, q, qd, sysa, con, red, ws):
        minv = sysa[0]
        h, ln, tn, sn, cs = ws[0], ws[1], ws[2], ws[3], ws[4]
        m = n_rows(con)
        J, jd, ph, rhs, A = ws[5][:m], ws[6][:m], ws[7][:m], ws[8][:m], ws[9][:m, :m]
        nq = q.shape[0]
        qdd = np.empty(nq)
        lam = np.zeros(m)
        y = np.concatenate((q, qd))
        K = np.zeros((16, 2 * nq))
        ytmp = np.empty(2 * nq)
        qp, qdp = q.copy(), qd.copy()
        for b in range(sn.shape[0]):
            sn[b] = math.sin(q[3 * b + 2])
            cs[b] = math.cos(q[3 * b + 2])
        _rows(q, qd, sn, cs, con, J, jd, ph)
        _gram(J, minv, A)
        ig._rhs(y, nq, sysa, con, red, K[0], lam, ws)
        for i in range(N):
            if which == 0:
                ig._stages(1, 12, y, 1e-4, K, ytmp, nq, sysa, con, red, lam, ws)
            elif which == 1:
                accel_ws(q, qd, sysa, con, qdd, lam, ws)
            elif which == 2:
                _forces(q, qd, sn, cs, sysa, h, ln, tn)
            elif which == 3:
                _rows(q, qd, sn, cs, con, J, jd, ph)
            elif which == 4:
                _gram(J, minv, A)
            elif which == 5:
                for k in range(m):
                    rhs[k] = 1.0
                cholesky_solve(A, rhs, lam)
            elif which == 6:
                qp[0] = q[0] + 1e-12 * (i % 7)
                phase_project(qp, qdp, con, red, minv, ws)
            else:
                qp[0] = q[0] + 1e-12 * (i % 7)
                project(qp, qdp, con, minv)
        return 0

    out = {}
    names = ("rhs", "rhs_full", "forces", "rows", "gram", "cholesky", "project",
             "project_full")
    for w, name in enumerate(names):
        per = 11 if name == "rhs" else 1          # a step's stage loop: 11 evaluations
        part(10, w, q, qd, s.sysa, con, red, ws)
        t0 = time.process_time()
        part(loops // per, w, q, qd, s.sysa, con, red, ws)
        out[f"{name}_us"] = (time.process_time() - t0) / (loops // per) / per * 1e6
    return out


def mujoco_walk(model: str, n: int):
    from reference_solver.params import make_params
    from vcrw_mj.engine.trials import trials
    p = make_params(model)
    max_steps = int(WALK_S / 0.5)
    run = lambda: trials(model, [p], [None], max_steps, nthread=1)[0]  # noqa: E731
    run()
    cpu, r = best_cpu(run, n)
    return {"steps": len(r.steps), "cpu_s": cpu, "steps_per_core_s": len(r.steps) / cpu}


def _tree_rss(proc) -> int:
    import psutil
    try:
        ps = psutil.Process(proc.pid)
        return sum(p.memory_info().rss for p in [ps, *ps.children(recursive=True)])
    except psutil.NoSuchProcess:
        return 0


def mfpt_point(engine: str, trials: int, folder: str) -> dict:
    """``vcrw mfpt`` as a user runs it: wall time and peak memory of the process tree."""
    out = os.path.join(folder, f"{engine}-{trials}.csv")
    cmd = [sys.executable, "-m", "vcrw_mj", "mfpt", "vcrw2", "--engine", engine,
           "--sigma", str(SIGMA), "--trials", str(trials), "--max-steps", "200",
           "--jobs", "2", "--out", out]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "VCRW_PROGRESS": "0"})
    peak = 0
    while proc.poll() is None:
        peak = max(peak, _tree_rss(proc))
        time.sleep(0.1)
    wall = time.perf_counter() - t0
    stdout, stderr = proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {stderr}")
    with open(out) as f:
        lines = f.read().splitlines()
    cols = lines[0].split(",")
    row = dict(zip(cols, lines[1].split(",")))
    return {"trials": trials, "wall_s": wall, "trials_per_s": trials / wall,
            "peak_rss_mib": peak / 2**20, "mfpt_steps": float(row["mfpt_steps"]),
            "ci": [float(row["ci_low"]), float(row["ci_high"])]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--exact-only", action="store_true",
                    help="the exact solver's walk and where_time_goes sections only")
    args = ap.parse_args()
    n = QUICK_REPEAT if args.quick else REPEAT
    big = 2000 if args.quick else TRIALS_BIG
    res = {"walk_s": WALK_S, "cores": len(os.sched_getaffinity(0)), "cpu": cpu_model(),
           "mujoco_version": version("mujoco")}
    from reference_solver.trials import TRIAL_OPTIONS
    for model in ("vcrw1", "vcrw2"):
        ref = reference_walk(model, n)
        trial = reference_walk(model, n, TRIAL_OPTIONS)
        res[model] = {"reference": ref, "reference_trials": trial}
        if not args.exact_only:
            mj = mujoco_walk(model, n)
            res[model].update(mujoco=mj, reference_over_mujoco=trial["steps_per_core_s"]
                              / mj["steps_per_core_s"])
    res["where_time_goes"] = {m: rhs_parts(m) for m in ("vcrw1", "vcrw2")}
    if args.exact_only:
        print(json.dumps(res, indent=1))
        return
    with tempfile.TemporaryDirectory() as folder:
        res["mfpt"] = {
            "sigma": SIGMA,
            "mujoco": mfpt_point("mujoco", MUJOCO_TRIALS, folder),
            "reference_small": mfpt_point("reference", TRIALS_SMALL, folder),
            "reference_big": mfpt_point("reference", big, folder)}
    m = res["mfpt"]
    m["reference_over_mujoco_trials_per_s"] = (m["reference_small"]["trials_per_s"]
                                               / m["mujoco"]["trials_per_s"])
    m["memory_big_over_small"] = (m["reference_big"]["peak_rss_mib"]
                                  / m["reference_small"]["peak_rss_mib"])
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
