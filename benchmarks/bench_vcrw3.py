"""Speed of VCRW3 in both engines (prints one JSON object).

Best of N wall and process CPU times, after a warm-up call (numba compiled/cached):

* ref_cycle_s: ``reference_solver.vcrw3.gait(p, "cycle")`` at the default preset
  (warm-up walk, Newton on the 4-step map, Floquet multipliers, the cycle's steps
  with energy);
* ref_sim_10s_s: ``reference_solver.vcrw3.simulate(p, 10)`` (samples every 0.2 ms);
* mj_sim_10s_s: ``vcrw_mj.engine.vcrw3.simulate(p, 10)`` (closed loop, three acceleration
  evaluations per step at 0.5 ms).

Usage: .venv/bin/python benchmarks/bench_vcrw3.py [--repeat N]
"""
from __future__ import annotations

import argparse
import json
import time

from reference_solver import vcrw3 as r3
from reference_solver.params import make_params
from vcrw_mj.engine import vcrw3 as m3
def best(fn, n):
    walls, cpus = [], []
    fn()
    for _ in range(n):
        w, c = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return min(walls), min(cpus)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    n = ap.parse_args().repeat
    p = make_params("vcrw3")
    out = {"preset": "paper_sr", "repeat": n}
    for key, fn in (("ref_cycle", lambda: r3.gait(p, "cycle")),
                    ("ref_sim_10s", lambda: r3.simulate(p, 10.0)),
                    ("mj_sim_10s", lambda: m3.simulate(p, 10.0))):
        out[f"{key}_s"], out[f"{key}_cpu_s"] = best(fn, n)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
