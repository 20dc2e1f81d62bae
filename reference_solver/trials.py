"""Many short walks of the exact solver: MFPT trials on their grounds, basin points
from their starts (the same call as vcrw_mj.engine.trials).

A trial walks from a start (the default start unless given) on its own ground until it
fails or completes ``max_steps`` steps, and returns a records.Run with its steps and
failure only (None: still walking after ``max_steps`` steps, a censored trial): no
samples and no profile, so that thousands of them stay small. The trials of one call
run one after another in this process; studies spread calls over processes.
"""
from __future__ import annotations

import time

import numpy as np

from .dynamics import build_system
from .engine import ENGINE, check_on_profile
from .geometry import default_start, feet
from .hybrid import STEP_TIMEOUT, Options, walk
from .params import Params
from .records import Run
from .terrain import TerrainSpec, ground, lift_onto


def trials(model: str, params: list[Params], terrains: list[TerrainSpec | None],
           max_steps: int, starts: list | None = None,
           opts: Options | None = None) -> list[Run]:
    """One walk per (params, terrain[, start]) until failure or ``max_steps`` steps.
    ``starts``: (q, qd) per trial in the paper's coordinates on flat ground, standing
    on foot 1A (None: the default start of each trial's params); each is lifted onto
    its ground."""
    out = []
    for i, (p, spec) in enumerate(zip(params, terrains)):
        wall = time.perf_counter()
        q, qd = default_start(model, p) if starts is None else starts[i]
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        floor = ground(spec, p.L, steps=max_steps)
        q = lift_onto(floor, q, feet(q, p))
        x0 = float(feet(q, p)[0, 0])
        r = walk(build_system(model, p), p, q, qd, contacts=[(0, x0)], lead=0,
                 t_end=(max_steps + 2) * STEP_TIMEOUT, stop_after=max_steps + 1,
                 opts=opts, terrain=floor)
        check_on_profile(r, floor)
        steps = r.steps[:max_steps]
        failure = r.failure if len(r.steps) < max_steps else None
        out.append(Run(model, ENGINE, p.as_dict(model), None, steps, failure, float(r.t),
                       time.perf_counter() - wall))
    return out
