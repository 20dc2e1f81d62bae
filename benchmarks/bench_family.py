"""Cost of the model family's new walkers against VCRW2, in each engine (one JSON object).

For rw8, tw4 and vcrw2 at their default parameters: process CPU time (best of N, the
machine may be shared) of
* reference: ``engine.simulate`` over 20 s (trajectory sampled) and ``cycle.find_cycle``;
* mujoco: ``engine.simulate`` over 20 s at the default contact settings;
* drop: one drop from 0.3 m in each engine;
and each model's ratio to VCRW2 measured in the same run (rw8's cycle has a one-number
section, tw4's seventeen numbers, VCRW2's nine: the map's Jacobian costs that many
walks of a step).

Usage: .venv/bin/python benchmarks/bench_family.py [--repeat N]
"""
from __future__ import annotations

import argparse
import json
import math
import time

MODELS = ("vcrw2", "rw8", "tw4")


def best_cpu(fn, n):
    best = math.inf
    for _ in range(n):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    n = ap.parse_args().repeat
    from reference_solver import engine as ref
    from reference_solver.cycle import find_cycle
    from reference_solver.params import make_params
    from vcrw_mj import engine as mj
    from vcrw_mj.engine.drop_test import drop as mj_drop

    out = {"repeat": n, "units": "process CPU seconds, best of repeat"}
    for model in MODELS:
        p = make_params(model)
        level = make_params(model, slope=0.0)
        calls = {
            "reference_sim_20s": lambda: ref.simulate(model, p, 20.0),
            "reference_cycle": lambda: find_cycle(model, p),
            "mujoco_sim_20s": lambda: mj.simulate(model, p, 20.0),
            "reference_drop": lambda: ref.drop(model, level, 0.3),
            "mujoco_drop": lambda: mj_drop(model, level, 0.3),
        }
        for fn in calls.values():        # warm-up: numba caches, MuJoCo's first build
            fn()
        out[model] = {k: best_cpu(fn, n) for k, fn in calls.items()}
    for model in MODELS[1:]:
        out[f"{model}_over_vcrw2"] = {k: out[model][k] / out["vcrw2"][k]
                                      for k in out[model]}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
