"""Engine interface of the exact rigid-impact solver (docs/CONTRIBUTING_HELPERS.md).

    gait(model, p, method) -> GaitResult     method "cycle" | "simulate"
    simulate(model, p, duration) -> Run      Run.trajectory filled

"cycle" finds the limit cycle by Newton on the Poincare map (``cycle.find_cycle``)
and reports its steps (one per step of the period) and Floquet multipliers;
"simulate" walks ``PAPER_SETTLE_TIME`` from the default start and averages the
``PAPER_MEAN_STEPS`` steps that start after it, as the paper does. A walker that
fails gives a result with ``failure`` set, never an exception. VCRW3 is delegated
to reference_solver.vcrw3. ``friction`` picks the feet's friction law
(params.FRICTION_LAWS; None: the one of ``opts``, by default no slip).
"""
from __future__ import annotations

import time

import numpy as np

from .cycle import CYCLE_ATOL, CYCLE_RTOL, Cycle, find_cycle, reduced_names
from .drop_test import drop  # noqa: F401  (the engine interface: the drop test)
from .dynamics import build_system, spring_series
from .errors import InputError
from .geometry import default_start, feet
from .hybrid import STEP_TIMEOUT, Options, WalkResult, walk
from .params import Params, check_friction
from .records import FLOQUET_POINCARE_JACOBIAN as FLOQUET_METHOD
from .records import Failure, GaitResult, Run
from .stream import Feed, Recorder, Tee, check_memory
from .terrain import Profile, TerrainSpec, check_walked, ground, lift_onto

ENGINE = "reference"
#: The paper's averaging: 20 steps after 100 s of walking (Section III-B).
PAPER_SETTLE_TIME, PAPER_MEAN_STEPS = 100.0, 20


def _numerical(e: Exception) -> Failure:
    return Failure("numerical", 0.0, 0, (), f"{type(e).__name__}: {e}")


def _period_of(steps, tol=1e-7) -> int:
    """Smallest n in (1, 2, 4) with T_k = T_{k-n} for all steps (relative tol)."""
    Ts = np.array([s.T for s in steps])
    for n in (1, 2, 4):
        if len(Ts) > n and np.all(np.abs(Ts[n:] - Ts[:-n]) <= tol * Ts[n:]):
            return n
    return 0


def options(opts: Options | None, friction: str | None, cycle: bool = False) -> Options | None:
    """``opts`` with the friction law ``friction`` (None: unchanged); without ``opts``,
    the defaults of a simulation, or of the limit cycle's map when ``cycle``."""
    if friction is None:
        return opts
    check_friction(friction)
    base = opts or (Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL) if cycle else Options())
    return base.with_values(friction=friction)


def gait_from_cycle(model: str, p: Params, c: Cycle, wall_time_s: float,
                    opts: Options | None = None) -> GaitResult:
    """A GaitResult (method "cycle") from a ``cycle.Cycle`` found with ``opts``."""
    res = GaitResult(model, ENGINE, "cycle", p.as_dict(model), [], wall_time_s=wall_time_s)
    res.notes += c.notes
    res.period = c.period
    if not c.converged:
        res.failure = c.failure
        return res
    res.steps = c.steps
    if c.multipliers is not None:
        res.multipliers = [complex(m) for m in c.multipliers]
        res.floquet_method = FLOQUET_METHOD
    res.notes.append(
        f"fixed point of the {c.period}-step Poincare map, |P(z) - z| = {c.residual:.2g} "
        f"after {c.iterations} Newton iteration(s); z = ("
        + ", ".join(f"{n}={v:.6g}" for n, v in zip(reduced_names(model), c.z)) + ")")
    res.notes += friction_notes(p, c.steps, c.max_dip, opts)
    return res


def friction_notes(p: Params, steps, dip: float, opts: Options | None) -> list[str]:
    """What the friction law did: under no slip, how deep released feet dipped and
    whether an impact needed more friction than mu; under Coulomb, the slides."""
    law = (opts or Options()).friction
    if law == "coulomb":
        slid = max((s.slide_distance or 0.0 for s in steps), default=0.0)
        return [f"friction: coulomb, mu = {p.mu:g}; feet slid up to {slid * 1e3:.4g} mm per "
                "step"]
    notes = [f"released feet dipped up to {dip * 1e3:.3g} mm below the floor after "
             "lift-off (exact no-slip reading; see reference_solver.hybrid)"]
    worst = max((s.impact_friction_ratio or 0.0 for s in steps), default=0.0)
    if worst > p.mu:
        notes.append(f"the no-slip impacts need an impulse ratio |P_t/P_n| up to {worst:.4g}, "
                     f"above mu = {p.mu:g} (friction coulomb would let the foot slide)")
    return notes


def check_on_profile(r: WalkResult, floor: Profile) -> None:
    """A walk that landed beyond its terrain profile is bad input, reported before
    anything is written."""
    check_walked(floor, r.off_profile)


def _flat_only(model: str, terrain: TerrainSpec | None) -> None:
    if terrain is not None and not terrain.flat:
        raise InputError(f"uneven ground is not modelled for {model} in the reference "
                         "engine (its controller's phases assume the flat floor)")


def start_on(model: str, p: Params, floor: Profile):
    """The default start (q, qd) standing on ``floor``."""
    q, qd = default_start(model, p)
    return lift_onto(floor, q, feet(q, p)), qd


def gait(model: str, p: Params, method: str = "cycle", opts: Options | None = None,
         liftoff: str | None = None, friction: str | None = None,
         terrain: TerrainSpec | Profile | None = None) -> GaitResult:
    """The steady gait of ``model`` at ``p`` by ``method`` ("cycle" or "simulate").
    ``liftoff`` picks VCRW3's lift-off reading (vcrw3.READINGS; None: its default);
    ``friction`` the friction law (params.FRICTION_LAWS; None: that of ``opts``);
    ``terrain``: uneven ground (reference_solver.terrain; "simulate" only)."""
    if method not in ("cycle", "simulate"):
        raise ValueError(f"unknown method {method!r}; known: cycle, simulate")
    if terrain is not None and not terrain.flat and method == "cycle":
        raise InputError("uneven ground needs method 'simulate' (no limit cycle there)")
    opts = options(opts, friction, cycle=method == "cycle")
    if model == "vcrw3":   # hook: VCRW3 lives in reference_solver/vcrw3.py
        from . import vcrw3
        _flat_only(model, terrain)
        return vcrw3.gait(p, method, opts, reading=liftoff or vcrw3.DEFAULT_READING)
    t0 = time.perf_counter()
    res = GaitResult(model, ENGINE, method, p.as_dict(model), [])
    try:
        if method == "cycle":
            res = gait_from_cycle(model, p, find_cycle(model, p, opts=opts), 0.0, opts)
        else:
            sys = build_system(model, p)
            t_end = PAPER_SETTLE_TIME + (PAPER_MEAN_STEPS + 2) * STEP_TIMEOUT
            floor = ground(terrain, p.L, duration=t_end)
            q, qd = start_on(model, p, floor)
            r = walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0, t_end=t_end,
                     stop_after=PAPER_MEAN_STEPS + 1, count_from=PAPER_SETTLE_TIME,
                     opts=opts, terrain=floor)
            check_on_profile(r, floor)
            if not floor.flat:
                res.notes.append(f"on the terrain {floor.spec}")
            res.steps = [s for s in r.steps if s.t0 >= PAPER_SETTLE_TIME][:PAPER_MEAN_STEPS]
            res.failure = r.failure
            if r.failure is None:
                res.period = _period_of(res.steps) or 1
                res.notes.append(f"mean of the {len(res.steps)} steps after "
                                 f"{PAPER_SETTLE_TIME:g} s from the default start")
                res.notes += friction_notes(p, res.steps, r.max_dip, opts)
    except (FloatingPointError, np.linalg.LinAlgError, ZeroDivisionError) as e:
        res.failure = _numerical(e)
    res.wall_time_s = time.perf_counter() - t0
    return res


def simulate(model: str, p: Params, duration: float, opts: Options | None = None,
             liftoff: str | None = None, friction: str | None = None, *, sink=None,
             keep_trajectory: bool = True,
             terrain: TerrainSpec | Profile | None = None) -> Run:
    """Walk ``duration`` seconds from the default start, sampling the trajectory;
    ``terrain``: uneven ground (reference_solver.terrain; None: the flat slope).

    Samples every ``Options.sample_dt`` (2 ms) plus the event instants (an impact
    appears twice at one time: before and after). foot_force[:, k] is the floor's
    force (lambda_x, lambda_z) on spoke k in ring order, zero off the floor.
    ``sink`` (reference_solver.stream) is handed the samples, events and steps as the
    walk goes; ``keep_trajectory=False`` keeps no samples (Run.trajectory None), so a
    run streamed to a sink takes the same memory whatever its duration.
    """
    opts = options(opts, friction) or Options()
    if model == "vcrw3":   # hook: VCRW3 lives in reference_solver/vcrw3.py
        from . import vcrw3
        _flat_only(model, terrain)
        return vcrw3.simulate(p, duration, reading=liftoff or vcrw3.DEFAULT_READING,
                              opts=opts, sink=sink, keep_trajectory=keep_trajectory)
    check_memory(model, duration, 1.0 / opts.sample_dt if keep_trajectory else None)
    t0 = time.perf_counter()
    floor = ground(terrain, p.L, duration=float(duration))
    q, qd = start_on(model, p, floor)
    rec = Recorder() if keep_trajectory else None
    feed = Feed(Tee(rec, sink))
    try:
        sys = build_system(model, p)

        def on_samples(t, q, qd, ff, events, steps, slide):
            feed.chunk(t, q, qd, ff, *spring_series(sys, q, qd), events=events, steps=steps)
        # no one to take the samples: the walk takes none (the same steps, sooner)
        r = walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0, t_end=float(duration),
                 opts=opts, on_samples=on_samples if feed.sink.sinks else None,
                 terrain=floor)
    except (FloatingPointError, np.linalg.LinAlgError, ZeroDivisionError) as e:
        failure = _numerical(e)
        feed.finish([], [], failure)
        return Run(model, ENGINE, p.as_dict(model), None, [], failure, 0.0,
                   time.perf_counter() - t0)
    check_on_profile(r, floor)
    feed.finish(r.events, r.steps, r.failure)
    traj = rec.trajectory(model, ENGINE, r.events) if rec is not None else None
    return Run(model, ENGINE, p.as_dict(model), traj, r.steps, r.failure, float(r.t),
               time.perf_counter() - t0, terrain=None if floor.flat else floor)
