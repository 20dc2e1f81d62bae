"""The MuJoCo engine: the same interface and records as reference_solver.engine.

``simulate`` walks from the default start and returns the samples and steps;
``gait`` walks GAIT_WARMUP_S and averages the GAIT_STEPS steps after, as the paper
did; ``gait_batch`` does that for many parameter sets at once on MuJoCo's threads.
Events and failures come from vcrw_mj.engine.events (MuJoCo reports neither by itself).
"""
from __future__ import annotations

import time

import numpy as np

from reference_solver.errors import InputError
from reference_solver.geometry import default_start, feet
from reference_solver.params import Params, ParameterError, check_model
from reference_solver.records import GaitResult, Run
from reference_solver.stream import Feed, Recorder, Tee, check_memory
from reference_solver.terrain import Profile, TerrainSpec, check_walked, ground, lift_onto

from . import floquet
from . import model as vm
from .contact import CLOSED_LOOP_DEFAULT, DEFAULT, ContactSettings, default_for
from .events import STEP_TIMEOUT_S, Tracker, impact_window
from .rollout import Block, initial_state, run_many

ENGINE = "mujoco"
#: Walk this long before averaging, as the paper's Figs. 3-4 [s].
GAIT_WARMUP_S = 100.0
#: Average this many steps after the warm-up.
GAIT_STEPS = 20
#: Steps whose periods agree within this relative tolerance repeat (period detection;
#: MuJoCo step periods scatter by about 1e-3 from step to step at dt = 5e-4 s).
PERIOD_RTOL = 5e-3


def _check(model: str) -> None:
    check_model(model)


def start_on(model: str, p: Params, terrain: Profile):
    """The default start (q, qd), standing on ``terrain``."""
    q, qd = default_start(model, p)
    return lift_onto(terrain, q, feet(q, p)), qd


def check_on_profile(tracker: Tracker, terrain: Profile) -> None:
    """A walk that ran off the end of its terrain profile is bad input, reported before
    anything is written."""
    check_walked(terrain, tracker.off_profile)


def simulate(model: str, p: Params, duration: float,
             contact: ContactSettings | None = None, liftoff: str | None = None, *,
             sink=None, keep_trajectory: bool = True,
             terrain: TerrainSpec | Profile | None = None) -> Run:
    """Walk from the default start for ``duration`` s, recording every sample.

    ``sink`` (reference_solver.stream) is handed the samples, events and steps block by
    block as the walk goes; ``keep_trajectory=False`` keeps no samples (Run.trajectory
    None), so a run streamed to a sink takes the same memory whatever its duration.
    ``liftoff``: VCRW3's controller phase reading (vcrw_mj.engine.vcrw3).
    ``terrain``: the ground (reference_solver.terrain; None: flat).
    """
    _check(model)
    if not duration > 0:
        raise ParameterError(f"duration must be positive, got {duration!r}")
    c = default_for(model) if contact is None else contact
    check_memory(model, duration, 1.0 / c.timestep if keep_trajectory else None)
    if model == "vcrw3":      # closed loop: its own stepping loop (vcrw_mj.engine.vcrw3)
        from . import vcrw3
        _flat_only(model, terrain)
        return vcrw3.simulate(p, duration, c, sink=sink, keep_trajectory=keep_trajectory,
                              **_reading(liftoff))
    wall = time.perf_counter()
    floor = ground(terrain, p.L, duration=duration)
    m = vm.build(model, p, c, floor, physics=True)
    q0, qd0 = start_on(model, p, floor)
    tracker = Tracker(p, impact_window=impact_window(c), model=model, floor=floor)
    rec = Recorder() if keep_trajectory else None
    feed = Feed(Tee(rec, sink)) if rec is not None or sink is not None else None
    covered = 0.0                        # time of the last sample kept [s]

    def consume(b: Block) -> bool:
        nonlocal covered
        keep = b.t <= duration + 0.5 * m.opt.timestep
        if not keep.all():
            b = b.take(keep)
        done = tracker.feed(b)
        # samples end at the failure (never dated before the block that reveals it,
        # so earlier blocks are whole)
        rows = slice(None) if tracker.failure is None else b.t <= tracker.failure.t
        t = b.t[rows]
        covered = float(t[-1]) if len(t) else covered
        if feed is not None:
            length, rate = b.spring_length[rows], b.spring_rate[rows]
            feed.chunk(t, b.q[rows], b.qd[rows], b.force[rows], length,
                       p.k * (length - p.L0) + p.c * rate, events=tracker.events,
                       steps=tracker.steps)
        return done

    run_many(model, [m], [p], [initial_state(model, m, q0, qd0)], [consume],
             t_max=duration + m.opt.timestep, contact=c, nthread=1, grounds=[floor])
    check_on_profile(tracker, floor)
    if feed is not None:
        feed.finish(tracker.events, tracker.steps, tracker.failure)
    traj = rec.trajectory(model, ENGINE, tracker.events) if rec is not None else None
    return Run(model=model, engine=ENGINE, params=p.as_dict(model), trajectory=traj,
               steps=tracker.steps, failure=tracker.failure, duration=covered,
               wall_time_s=time.perf_counter() - wall, contact=c.as_dict(),
               terrain=None if floor.flat else floor)


def _flat_only(model: str, terrain: TerrainSpec | None) -> None:
    if terrain is not None and not terrain.flat:
        raise InputError(f"uneven ground is not modelled for {model} in the MuJoCo engine "
                         "(its controller's stepping loop keeps the flat floor)")


def _reading(liftoff: str | None) -> dict:
    return {} if liftoff is None else {"liftoff": liftoff}


def gait(model: str, p: Params, method: str = "simulate",
         contact: ContactSettings | None = None, liftoff: str | None = None,
         terrain: TerrainSpec | None = None) -> GaitResult:
    """The steady gait: GAIT_STEPS steps after GAIT_WARMUP_S of walking, with the
    Floquet multipliers of MuJoCo's return map (every walker but VCRW3:
    floquet.MODELS; flat ground)."""
    if method != "simulate":
        raise ParameterError(f"method {method!r} is not supported by the MuJoCo engine "
                             "(it has no Poincare map); use 'simulate'")
    if check_model(model) == "vcrw3":
        from . import vcrw3
        _flat_only(model, terrain)
        return vcrw3.gait(p, method, CLOSED_LOOP_DEFAULT if contact is None else contact,
                          **_reading(liftoff))
    return gait_batch(model, [p], contact=contact, multipliers=True, terrain=terrain)[0]


def gait_batch(model: str, params_list: list[Params], nthread: int | None = None,
               contact: ContactSettings | None = None,
               warmup: float = GAIT_WARMUP_S, nsteps: int = GAIT_STEPS,
               multipliers: bool = False,
               terrain: TerrainSpec | None = None) -> list[GaitResult]:
    """``gait`` for many parameter sets (initial states follow each set's omega0,
    theta1), on ``nthread`` threads (default: all cores), all on the ground
    ``terrain``. ``multipliers``: also the Floquet multipliers from MuJoCo's return map
    (vcrw_mj.engine.floquet; a batch of perturbed walks per gait; flat ground only, as
    a return map needs the same ground under every step). VCRW3's controller needs the
    state at every step, so its runs go one by one, without multipliers."""
    _check(model)
    if model == "vcrw3":
        _flat_only(model, terrain)
        from . import vcrw3
        c = CLOSED_LOOP_DEFAULT if contact is None else contact
        return [vcrw3.gait(p, "simulate", c, settle=warmup, n_steps=nsteps)
                for p in params_list]
    if not params_list:
        return []
    wall = time.perf_counter()
    c = DEFAULT if contact is None else contact
    t_max = warmup + (nsteps + 1) * STEP_TIMEOUT_S
    grounds = [ground(terrain, p.L, duration=t_max) for p in params_list]
    models = [vm.build(model, p, c, g, physics=True) for p, g in zip(params_list, grounds)]
    states = [initial_state(model, m, *start_on(model, p, g))
              for m, p, g in zip(models, params_list, grounds)]
    recorders = [floquet.SectionRecorder(model, p, Tracker(
        p, keep_events=False, impact_window=impact_window(c), model=model, floor=g))
        for p, g in zip(params_list, grounds)]

    def consumer(rec: floquet.SectionRecorder):
        def consume(b: Block) -> bool:
            if rec(b):
                return True
            # the last step's impact energy needs its closing impact's window
            return (sum(s.t0 >= warmup for s in rec.tracker.steps) >= nsteps
                    and not rec.tracker.impacts)
        return consume

    run_many(model, models, params_list, states, [consumer(r) for r in recorders],
             t_max=t_max, contact=c, nthread=nthread, grounds=grounds)
    for r, g in zip(recorders, grounds):
        check_on_profile(r.tracker, g)
    wall = (time.perf_counter() - wall) / max(1, len(params_list))
    results = [gait_result(model, p, r.tracker, c, warmup, nsteps, wall)
               for p, r in zip(params_list, recorders)]
    if multipliers:
        for res, p, rec, g in zip(results, params_list, recorders, grounds):
            if g.flat:
                _multipliers(res, model, p, c, rec, warmup, nthread)
            elif res.failure is None:
                res.notes.append("Floquet multipliers not estimated: on uneven ground "
                                 "no two steps meet the same floor")
    return results


def _multipliers(res: GaitResult, model: str, p: Params, c: ContactSettings,
                 rec, warmup: float, nthread: int | None) -> None:
    """Fill res.multipliers from MuJoCo's return map about the averaged steps'
    section states (a period-1 gait only: the map is one step)."""
    if res.failure is not None:
        return
    if res.period != 1:
        res.notes.append(f"Floquet multipliers not estimated: the gait repeats after "
                         f"{res.period} steps, the return map is one step")
        return
    wall = time.perf_counter()
    z = np.mean([z for z, t in zip(rec.z, rec.t) if t >= warmup], axis=0)
    found = floquet.multipliers(model, p, c, z, nthread)
    if found is None:
        res.notes.append("Floquet multipliers not estimated: a perturbed walk failed")
    else:
        res.multipliers = [complex(m) for m in found[0]]
        res.floquet_method = floquet.METHOD
        res.notes.append(f"Floquet multipliers from MuJoCo's return map: least squares "
                         f"over {floquet.STEPS} steps of walks started +-{found[1]:g} "
                         "along each section coordinate")
    res.wall_time_s += time.perf_counter() - wall


def gait_result(model: str, p: Params, tr: Tracker, c: ContactSettings, warmup: float,
                nsteps: int, wall: float) -> GaitResult:
    """The GaitResult of a tracked walk: the ``nsteps`` steps after ``warmup``. A
    failed walk has no steps, and so no note of their mean (as the reference's)."""
    notes = [f"contact settings {c.version}"]
    steps = [s for s in tr.steps if s.t0 >= warmup][:nsteps]
    failure = tr.failure
    if failure is None and len(steps) < nsteps:
        from reference_solver.records import Failure
        failure = Failure("timeout", tr.t_end, len(tr.steps), (),
                          f"only {len(steps)} of {nsteps} steps after {warmup:g} s")
    if failure is None:
        notes.append(f"mean of {nsteps} steps after {warmup:g} s of walking")
    else:
        steps = []
    return GaitResult(model=model, engine=ENGINE, method="simulate",
                      params=p.as_dict(model), steps=steps, failure=failure,
                      period=detect_period([s.T for s in steps]), wall_time_s=wall,
                      notes=notes)


def detect_period(periods: list[float], rtol: float = PERIOD_RTOL) -> int:
    """Smallest n in 1, 2, 4 with T_i = T_{i+n} (relative tolerance) over the list."""
    T = np.asarray(periods)
    for n in (1, 2, 4):
        if len(T) > n and np.all(np.abs(T[n:] - T[:-n]) <= rtol * np.abs(T[n:])):
            return n
    return 1
