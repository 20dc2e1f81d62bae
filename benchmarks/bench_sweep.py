"""Wall time of ``vcrw sweep`` on the paper's grid, per engine and model, on 1 and on
all cores, and the speed-up between them. Prints one JSON object.

Each run is the real command in a fresh process with a fresh output file (so start-up,
JIT and pool start are included, as a user would see them). Targets (2-core machine):
reference, vcrw1 and vcrw2 together, under 60 s; MuJoCo under 240 s.

    python benchmarks/bench_sweep.py [--engines reference,mujoco] [--models vcrw1,vcrw2]
                                     [--jobs 1,2] [--slope 0.02:0.2:16] [--b LIST]
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time

from reference_solver.params import DEFAULT_B_GRID, DEFAULT_SLOPE_RANGE

TARGET_S = {"reference": 60.0, "mujoco": 240.0}


def run_sweep(engine: str, model: str, jobs: int, b: str, slope: str, folder: str,
              executor: str) -> dict:
    out = os.path.join(folder, f"{engine}_{model}_{executor}_j{jobs}.csv")
    vcrw = os.path.join(os.path.dirname(sys.executable), "vcrw")  # the installed command
    cmd = [vcrw, "sweep", model, "--engine", engine,
           "--b", b, "--slope", slope, "--jobs", str(jobs), "--executor", executor,
           "--out", out]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True,
                          env={**os.environ, "VCRW_PROGRESS": "0"})
    wall = time.perf_counter() - t0
    rows = list(csv.DictReader(open(out))) if os.path.exists(out) else []
    edges_path = out[:-4] + ".edges.csv"
    edges = list(csv.DictReader(open(edges_path))) if os.path.exists(edges_path) else []
    status = {}
    for r in rows:
        status[r["status"]] = status.get(r["status"], 0) + 1
    return {"engine": engine, "model": model, "jobs": jobs, "executor": executor,
            "rc": proc.returncode, "wall_s": round(wall, 2),
            # CPU time of the tasks themselves: wall * jobs / task_cpu_s is how well the
            # cores were used, whatever else the machine was doing
            "task_cpu_s": float(m.group(1)) if (m := re.search(r"([\d.]+) CPU-s",
                                                               proc.stdout)) else None,
            # other work on the machine slows a run: the load says how busy it was
            "load_avg_1min_after": round(os.getloadavg()[0], 2), "points": len(rows),
            "status_counts": status, "edges": len(edges),
            "stderr_tail": proc.stderr.strip().splitlines()[-1:] if proc.returncode else []}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engines", default="reference,mujoco")
    ap.add_argument("--models", default="vcrw1,vcrw2")
    ap.add_argument("--jobs", default=f"1,{len(os.sched_getaffinity(0))}")
    ap.add_argument("--b", default=",".join(f"{b:g}" for b in DEFAULT_B_GRID))
    ap.add_argument("--slope", default=DEFAULT_SLOPE_RANGE)
    ap.add_argument("--executor", default="local", choices=("local", "dask"))
    a = ap.parse_args()
    jobs = sorted({int(j) for j in a.jobs.split(",")})
    runs = []
    with tempfile.TemporaryDirectory() as folder:
        for engine in a.engines.split(","):
            for j in jobs:
                for model in a.models.split(","):
                    runs.append(run_sweep(engine, model, j, a.b, a.slope, folder, a.executor))
                    print(json.dumps(runs[-1]), file=sys.stderr)
    summary = {}
    for engine in a.engines.split(","):
        per_jobs = {j: sum(r["wall_s"] for r in runs if r["engine"] == engine
                           and r["jobs"] == j) for j in jobs}
        cpu = {j: round(sum(r["task_cpu_s"] or 0.0 for r in runs if r["engine"] == engine
                            and r["jobs"] == j), 2) for j in jobs}
        entry = {"models": a.models.split(","), "total_wall_s_by_jobs": per_jobs,
                 "total_task_cpu_s_by_jobs": cpu,
                 "target_s": TARGET_S[engine],
                 "meets_target_on_most_jobs": per_jobs[jobs[-1]] < TARGET_S[engine]}
        if len(jobs) > 1:
            entry[f"speedup_{jobs[-1]}_vs_{jobs[0]}"] = round(per_jobs[jobs[0]]
                                                             / per_jobs[jobs[-1]], 2)
        summary[engine] = entry
    print(json.dumps({"benchmark": "sweep", "machine": {
        "cores": len(os.sched_getaffinity(0)), "cpu": platform.processor() or platform.machine(),
        "python": platform.python_version()},
        "grid": {"b": a.b, "slope": a.slope}, "executor": a.executor,
        "runs": runs, "summary": summary}, indent=1))


if __name__ == "__main__":
    main()
