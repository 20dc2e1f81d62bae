"""Where the MuJoCo engine's time goes, and its batches (JSON on stdout).

Every figure is taken on the model the engine steps (``physics``: the walker file's
model without what only draws, vcrw_mj.engine.model.physics_only) and, interleaved
with it in the same rounds, on the full model (``full``: the file's, as a viewer
draws it), with their ratio ``physics_over_full``.

1. The cost of one MuJoCo step of VCRW2 (bare ``mj_step`` in C, ``nstep``) for RK4
   and implicitfast at the default's finest and coarsest timesteps.
2. A 20 s walk through the package (the compiled event-aware loop, paper
   coordinates, event tracking) split into its parts, CPU time per simulated
   second: the compiled loop alone (samples recorded, nothing tracked), the whole
   walk, and what the bare steps of the same step sizes would cost; the same for
   mj-contact-2 (uniform 1 ms) through the loop and through mujoco.rollout in 1 s
   chunks (the engine's previous path, physics model only).
3. The models themselves: geoms, bytes, and the wall time to compile one and to make
   a run's ladder of timestep copies (vcrw_mj.engine.stepper.Ladder), as every run
   and every MFPT trial does.
4. What MuJoCo's profiling timers cost: the whole walk as the engine runs it (the
   timers off while it steps, vcrw_mj.engine.stepper.untimed) against the same walk
   with them on (the clock MuJoCo's Python bindings install), interleaved.
5. gait_batch of 16 parameter sets on 2 threads against the same 16 on 1 thread.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from unittest import mock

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
from vcrw_mj.engine import stepper
from vcrw_mj.engine.stepper import Ladder, advance

MODEL = "vcrw2"
WALK_S = 20.0        # simulated seconds per measurement
REPEATS = 3          # best of (the box is shared)
#: The two models compared: the full one and the one the engine steps.
KINDS = ("full", "physics")


def _build(p, c, kind: str) -> mujoco.MjModel:
    """The walker's model, full (as drawn) or physics-only (as the engine steps it)."""
    return vm.build(MODEL, p, c, physics=kind == "physics")


def _best(calls: dict, clock=time.process_time) -> dict:
    """Best time of each call over REPEATS rounds, the calls taken in turn within
    each round, so that a load that comes and goes weighs on all of them alike."""
    best = dict.fromkeys(calls, np.inf)
    for _ in range(REPEATS):
        for key, call in calls.items():
            t = clock()
            call()
            best[key] = min(best[key], clock() - t)
    return best


def _compared(values: dict, scale: float = 1.0) -> dict:
    """Per kind value times ``scale``, and physics over full."""
    return {**{k: v * scale for k, v in values.items()},
            "physics_over_full": values["physics"] / values["full"]}


def step_cost(p, c, dt, integrator) -> dict:
    """CPU seconds per bare mj_step, per kind of model."""
    n = int(round(2.0 / dt))
    calls = {}
    for kind in KINDS:
        m = _build(p, c, kind)
        m.opt.timestep = dt
        m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
        calls[kind] = _stepping(m, p, n)
    return {k: v / n for k, v in _best(calls).items()}


def _stepping(m, p, n: int):
    """n bare mj_steps of m from the default start."""
    d = mujoco.MjData(m)

    def run():
        vm.set_paper_state(MODEL, m, d, *default_start(MODEL, p))
        mujoco.mj_step(m, d, nstep=n)
    return run


def walk_parts(p, c) -> dict:
    """The walk's parts (module docstring, 2.) for each kind of model."""
    calls, counts = {}, {kind: {} for kind in KINDS}
    for kind in KINDS:
        loop, whole = _walk_calls(p, c, _build(p, c, kind), counts[kind])
        calls[("loop", kind)], calls[("whole", kind)] = loop, whole
    best = _best(calls)
    dt, steps = counts["physics"]["dt"], counts["physics"]["steps"]
    if not (np.array_equal(dt, counts["full"]["dt"]) and steps == counts["full"]["steps"]):
        raise AssertionError("the two models walked differently")
    step = {h: step_cost(p, c, h, c.integrator) for h in c.timesteps}
    out = {}
    for kind in KINDS:
        t_loop, t_whole = best[("loop", kind)], best[("whole", kind)]
        bare = sum(np.sum(np.isclose(dt, h)) * step[h][kind] for h in c.timesteps)
        out[kind] = {"bare_mj_step_ms_per_simulated_s": bare / WALK_S * 1e3,
                     "compiled_loop_ms_per_simulated_s": t_loop / WALK_S * 1e3,
                     "whole_walk_ms_per_simulated_s": t_whole / WALK_S * 1e3,
                     "whole_walk_us_per_mujoco_step": t_whole / len(dt) * 1e6,
                     "tracking_and_python_share": 1 - t_loop / t_whole,
                     "loop_over_bare": t_loop / bare}
    return {"mujoco_steps_per_simulated_s": len(dt) / WALK_S,
            "gait_steps_in_walk": steps, **out,
            "physics_over_full_whole_walk": (out["physics"]["whole_walk_ms_per_simulated_s"]
                                             / out["full"]["whole_walk_ms_per_simulated_s"])}


def _walk_calls(p, c, m, counts: dict):
    """The compiled loop alone and the whole walk on model m, as two calls; they
    record the step sizes and the gait steps in ``counts``."""
    lay = Layout.of(MODEL, m)
    s0 = initial_state(MODEL, m, *default_start(MODEL, p))
    rows = int(np.ceil(1.0 / c.timestep)) + 2
    out, sens = np.empty((rows, 1 + m.nq + m.nv)), np.empty((rows, m.nsensordata))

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
    return loop_only, whole


def timer_cost(p, c) -> dict:
    """CPU ms per simulated second of the whole walk (physics model) with MuJoCo's
    timers off, as the engine steps, and on; and their ratio."""
    _, whole = _walk_calls(p, c, _build(p, c, "physics"), {})

    def timed():
        with mock.patch.object(stepper, "untimed", contextlib.nullcontext):
            whole()
    best = _best({"timers_off": whole, "timers_on": timed})
    return {"whole_walk_ms_per_simulated_s": {k: v / WALK_S * 1e3 for k, v in best.items()},
            "off_over_on": best["timers_off"] / best["timers_on"]}


def models(p, c) -> dict:
    """Each kind's size, and the wall time to compile it and to make a run's ladder."""
    built = {kind: _build(p, c, kind) for kind in KINDS}
    compile_s = _best({kind: lambda kind=kind: _build(p, c, kind) for kind in KINDS},
                      time.perf_counter)
    ladder_s = _best({kind: lambda kind=kind: Ladder(built[kind], c) for kind in KINDS},
                     time.perf_counter)
    return {"geoms": {k: m.ngeom for k, m in built.items()},
            "model_bytes": {k: m.nbuffer for k, m in built.items()},
            "compile_ms": _compared(compile_s, 1e3), "ladder_ms": _compared(ladder_s, 1e3)}


def rollout_path(p, c) -> float:
    """CPU ms per simulated second of mujoco.rollout in 1 s chunks, samples tracked."""
    m = _build(p, c, "physics")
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
    return _best({0: run})[0] / WALK_S * 1e3


def main() -> int:
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.
                            RawDescriptionHelpFormatter).parse_args()   # no options
    p = Params()
    engine.gait_batch(MODEL, [p], nthread=1, warmup=1.0)       # compiled code loaded
    out = {"model": MODEL, "walk_simulated_s": WALK_S, "contact_settings": DEFAULT.version,
           "mj_step_us": {f"{integ} {dt * 1e3:g} ms":
                          _compared(step_cost(p, DEFAULT, dt, integ), 1e6)
                          for integ in ("rk4", "implicitfast")
                          for dt in (DEFAULT.timestep, DEFAULT.timestep_max)}}
    out["walk_default"] = walk_parts(p, DEFAULT)
    out["walk_mj_contact_2"] = walk_parts(p, CONTACT_V2)
    out["walk_mj_contact_2_through_mujoco_rollout_ms_per_simulated_s"] = rollout_path(p, CONTACT_V2)
    out["models"] = models(p, DEFAULT)
    out["mujoco_timers"] = timer_cost(p, DEFAULT)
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
