"""Cost of logging a run to MCAP against the rollout it logs (target: at most 20 %).

For each engine: a 10-s `simulate` of VCRW1 with the paper's parameters, then
`write_run` of its Run, interleaved REPEATS times so both see the same machine load;
the overhead is the median log time over the median rollout time (after a warm-up
run: the reference solver compiles with numba on first use), in wall-clock time and
in process CPU time (less sensitive to other load on a shared machine). Also the read-back
time, the file size, and the overhead without the Foxglove views (plot channels and
3D scene: write_run(..., plot_rate=0, scene_rate=0)). Prints one JSON object.
"""
from __future__ import annotations

import importlib
import json
import os
import statistics
import sys
import tempfile
import time

from reference_solver.params import make_params
from vcrw_mj.outputs.mcap_log import read_log, write_run

DURATION_S = 10.0
REPEATS = {"mujoco": 7, "reference": 3}
ENGINES = {"mujoco": "vcrw_mj.engine", "reference": "reference_solver.engine"}


def bench(engine: str, folder: str) -> dict:
    mod = importlib.import_module(ENGINES[engine])
    p = make_params("vcrw1")
    path = os.path.join(folder, f"{engine}.mcap")
    mod.simulate("vcrw1", p, 1.0)          # warm-up: JIT compilation, model caches
    sims, logs, reads, sims_cpu, logs_cpu, leans = [], [], [], [], [], []
    for _ in range(REPEATS[engine]):
        t, c = time.perf_counter(), time.process_time()
        run = mod.simulate("vcrw1", p, DURATION_S)
        sims.append(time.perf_counter() - t)
        sims_cpu.append(time.process_time() - c)
        t, c = time.perf_counter(), time.process_time()
        write_run(run, path)
        logs.append(time.perf_counter() - t)
        logs_cpu.append(time.process_time() - c)
        t = time.perf_counter()
        read_log(path)
        reads.append(time.perf_counter() - t)
        t = time.perf_counter()
        write_run(run, path + ".lean", plot_rate=0, scene_rate=0)
        leans.append(time.perf_counter() - t)
    sim, log = statistics.median(sims), statistics.median(logs)
    return {"engine": engine, "model": "vcrw1", "simulated_s": DURATION_S,
            "samples": len(run.trajectory.t), "repeats": len(sims),
            "rollout_s_median": round(sim, 4), "log_s_median": round(log, 4),
            "overhead_percent": round(100 * log / sim, 1),
            "overhead_percent_per_pair_max": round(max(100 * b / a for a, b in zip(sims, logs)), 1),
            "overhead_percent_cpu_time": round(
                100 * statistics.median(logs_cpu) / statistics.median(sims_cpu), 1),
            "overhead_percent_without_views": round(100 * statistics.median(leans) / sim, 1),
            "read_s_median": round(statistics.median(reads), 4),
            "file_mb": round(os.path.getsize(path) / 1e6, 2)}


def main() -> int:
    engines = sys.argv[1:] or list(ENGINES)
    with tempfile.TemporaryDirectory() as folder:
        results = [bench(e, folder) for e in engines]
    print(json.dumps({"benchmark": "logging", "target_overhead_percent": 20,
                      "cpu_count": os.cpu_count(), "load_average_1min": os.getloadavg()[0],
                      "results": results}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
