"""MuJoCo's 100 s gait against the exact solver's 100 s walk, and MuJoCo's error at the
default contact settings (JSON on stdout).

For VCRW1 and VCRW2 at Table I (mu = 2, Coulomb friction in the exact model):

1. the exact solver's ``gait --method simulate`` (100 s from the default start, the
   mean of the 20 steps after) and MuJoCo's ``gait`` (the same procedure, without its
   Floquet multipliers), timed in the same process, one thread each, interleaved;
   the ratio of the two is the figure (the box is shared: read ratios, not times);
2. MuJoCo's relative error of T and V against the exact limit cycle, at the default
   settings and at the previous default mj-contact-2.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from reference_solver import engine as ref
from reference_solver.params import make_params
from vcrw_mj import engine
from vcrw_mj.engine.contact import CONTACT_V2, DEFAULT

MODELS = ("vcrw1", "vcrw2")
FRICTION = "coulomb"
REPEATS = 3          # median of, exact and MuJoCo interleaved


def _timed(call):
    wall, cpu = time.perf_counter(), time.process_time()
    out = call()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def main() -> int:
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.
                            RawDescriptionHelpFormatter).parse_args()   # no options
    out = {"contact_settings": DEFAULT.version, "friction": FRICTION, "mu": 2.0}
    for model in MODELS:
        p = make_params(model)
        ref.gait(model, p, "simulate", friction=FRICTION)             # compiled code
        engine.gait_batch(model, [p], nthread=1, warmup=1.0)
        exact, mj = [], []
        for _ in range(REPEATS):
            exact.append(_timed(lambda: ref.gait(model, p, "simulate", friction=FRICTION)))
            mj.append(_timed(lambda: engine.gait_batch(model, [p], nthread=1)[0]))
        cycle = ref.gait(model, p, "cycle", friction=FRICTION)
        errors = {}
        for c, g in ((DEFAULT, mj[0][0]),
                     (CONTACT_V2, engine.gait_batch(model, [p], nthread=1,
                                                    contact=CONTACT_V2)[0])):
            errors[c.version] = {"T": g.step_period / cycle.step_period - 1,
                                 "V": g.speed / cycle.speed - 1}
        ratio_wall = [m[1] / e[1] for m, e in zip(mj, exact)]
        ratio_cpu = [m[2] / e[2] for m, e in zip(mj, exact)]
        out[model] = {
            "exact_100s_walk_wall_s": float(np.median([e[1] for e in exact])),
            "exact_100s_walk_cpu_s": float(np.median([e[2] for e in exact])),
            "mujoco_100s_gait_wall_s": float(np.median([m[1] for m in mj])),
            "mujoco_100s_gait_cpu_s": float(np.median([m[2] for m in mj])),
            "mujoco_over_exact_time_wall": float(np.median(ratio_wall)),
            "mujoco_over_exact_time_cpu": float(np.median(ratio_cpu)),
            "mujoco_over_exact_per_repeat_cpu": ratio_cpu,
            "error_against_exact_cycle": errors,
        }
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
