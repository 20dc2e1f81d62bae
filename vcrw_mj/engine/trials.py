"""Many short walks at once: MFPT trials on their grounds, basin points from their starts.

A trial walks from a start (the default start unless given) on its own ground until it
fails or completes ``max_steps`` steps, and returns a records.Run with its steps and
failure only (None: still walking after ``max_steps`` steps, a censored trial): no
samples and no profile, so that thousands of them stay small.
Each trial has its own compiled model (its ground is a height field), and one
run_many call advances them all on ``nthread`` threads (vcrw_mj.engine.rollout).
"""
from __future__ import annotations

import ctypes
import time

import numpy as np

from reference_solver.errors import InputError
from reference_solver.geometry import default_start, feet
from reference_solver.params import Params
from reference_solver.records import Run
from reference_solver.terrain import TerrainSpec, ground, lift_onto

from . import model as vm
from .contact import DEFAULT, ContactSettings
from .events import STEP_TIMEOUT_S, Tracker
from .rollout import Block, initial_state, run_many
from .runs import ENGINE, check_on_profile


def trials(model: str, params: list[Params], terrains: list[TerrainSpec | None],
           max_steps: int, starts: list | None = None, nthread: int = 1,
           contact: ContactSettings | None = None) -> list[Run]:
    """One walk per (params, terrain[, start]) until failure or ``max_steps`` steps.
    ``starts``: (q, qd) per trial in the paper's coordinates on flat ground (None: the
    default start of each trial's params); each is lifted onto its ground."""
    if model == "vcrw3":
        raise InputError("trials of vcrw3 are not supported in the MuJoCo engine (its "
                         "controller needs its own stepping loop)")
    wall = time.perf_counter()
    c = DEFAULT if contact is None else contact
    n = len(params)
    if starts is None:
        starts = [default_start(model, p) for p in params]
    grounds = [ground(t, p.L, steps=max_steps) for t, p in zip(terrains, params)]
    models = [vm.build(model, p, c, g, physics=True) for p, g in zip(params, grounds)]
    states = []
    for m, p, g, (q, qd) in zip(models, params, grounds, starts):
        states.append(initial_state(model, m, lift_onto(g, np.asarray(q, float),
                                                        feet(np.asarray(q, float), p)),
                                    np.asarray(qd, float)))
    trackers = [Tracker(p, keep_events=False, model=model, floor=g)
                for p, g in zip(params, grounds)]

    def consumer(tr: Tracker):
        def consume(b: Block) -> bool:
            return tr.feed(b) or len(tr.steps) >= max_steps
        return consume

    run_many(model, models, params, states, [consumer(tr) for tr in trackers],
             t_max=(max_steps + 1) * STEP_TIMEOUT_S, contact=c, nthread=nthread,
             grounds=grounds)
    del models, states
    return_freed_memory()
    wall = (time.perf_counter() - wall) / max(1, n)
    out = []
    for p, g, tr in zip(params, grounds, trackers):
        check_on_profile(tr, g)
        steps = tr.steps[:max_steps]
        failure = tr.failure if len(tr.steps) < max_steps else None
        out.append(Run(model, ENGINE, p.as_dict(model), None, steps, failure,
                       steps[-1].t0 + steps[-1].T if steps else tr.t_end, wall,
                       contact=c.as_dict()))
    return out


def return_freed_memory() -> None:
    """Hand the C heap's free pages back to the system (glibc's ``malloc_trim``).
    Every trial compiles its own model (its ground is a height field: 0.5 MB at 200
    steps, held four times by its run's ladder; 24 MB when the model still carried its
    textures), and glibc keeps what a finished batch frees: a study's worker grew batch
    after batch (580, 782, 872, 915 MB over four batches of 16 trials, with textures)
    where, trimmed, it stays at one batch's. Elsewhere than glibc this does nothing."""
    try:
        ctypes.CDLL(None).malloc_trim(0)
    except (OSError, AttributeError):
        pass
