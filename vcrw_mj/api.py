"""The Python API: one call per thing a user wants, in both engines.

>>> import vcrw_mj
>>> g = vcrw_mj.gait("vcrw2")                       # the exact limit cycle
>>> round(g.step_period, 4), g.floquet_max < 1
(0.4973, True)

Parameters go by the names of ``docs/model.md`` as keywords (``k=300, b=0.2``), on top
of a named preset (``preset=``, default: the model's default preset) and the slope.
Bad input raises ``InputError`` (``ParameterError`` for a parameter), the error that
the command line turns into one line and exit code 2. A walker that falls, slips or
stops is not an error: the result says so (``result.failure``).

The command line is built on these functions; nothing here imports MuJoCo, Dask or
matplotlib until a call needs them.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Union

from reference_solver.errors import InputError
from reference_solver.params import Params, check_friction, make_params
from reference_solver.records import GaitResult, Run

from .outputs.rates import LOG_RATE_HZ, check_rate
from .registry import DEFAULT_METHOD, check_engine, engine_module

if TYPE_CHECKING:   # heavy modules, imported only when a call needs them
    from reference_solver.records import DropResult
    from reference_solver.terrain import TerrainSpec

    from .engine.contact import ContactSettings
    from .studies.basin import BasinResult
    from .studies.drop import DropStudy
    from .studies.family import FamilyResult
    from .studies.mfpt import MfptResult
    from .studies.sweep import SweepResult
    from .studies.validate import Report

#: A LIST of swept values: numbers, or text ``a,b,c`` / ``START:STOP:N``.
ValueList = Union[str, Sequence[float]]


def params(model: str, preset: str | None = None, slope: float | None = None,
           **values: float) -> Params:
    """The validated parameters of ``model``: ``preset`` (None: the model's default),
    then ``slope`` [rad], then the named ``values``."""
    return make_params(model, preset=preset, slope=slope, **values)


def _contact(engine: str, contact, model: str) -> dict:
    """Engine keywords for MuJoCo contact settings: a ContactSettings, or a mapping of
    setting names (``{"timestep": 5e-4}``) applied to the walker's default settings
    (VCRW3's closed loop has its own, contact.default_for)."""
    if contact is None:
        return {}
    if engine != "mujoco":
        raise InputError("contact settings apply only to engine 'mujoco'")
    from .engine.contact import ContactSettings, from_values
    if isinstance(contact, Mapping):
        contact = from_values(contact, model)
    elif not isinstance(contact, ContactSettings):
        raise InputError("contact must be a ContactSettings or a mapping of setting names "
                         f"to values ({{'timestep': 5e-4}}), got {contact!r}")
    return {"contact": contact}


def _liftoff(model: str, engine: str, liftoff: str | None) -> dict:
    if liftoff is None:
        return {}
    if model != "vcrw3":
        raise InputError("--liftoff applies only to vcrw3 (docs/vcrw3.md)")
    return {"liftoff": liftoff}


def _friction(engine: str, friction: str | None) -> dict:
    if friction is None:
        return {}
    if engine != "reference":
        raise InputError("--friction applies only to --engine reference (MuJoCo's contact "
                         "is always Coulomb friction with mu)")
    return {"friction": check_friction(friction)}


def terrain_spec(terrain: "str | TerrainSpec | None") -> "TerrainSpec | None":
    """The ground as a spec: text ``rough:sigma=S,corr=C,seed=N`` or
    ``file:PROFILE.csv`` (docs/robustness.md), a spec, or None for the flat slope."""
    from reference_solver.terrain import FileSpec, RoughSpec, parse_terrain
    if terrain is None or isinstance(terrain, (RoughSpec, FileSpec)):
        return terrain
    if isinstance(terrain, str):
        return parse_terrain(terrain)
    raise InputError(f"terrain must be a spec text or None, got {terrain!r}")


def _terrain(terrain) -> dict:
    """Engine keywords for the ground (none for the flat slope, sigma = 0 included: the
    engines then take the flat floor's code, bit for bit)."""
    spec = terrain_spec(terrain)
    return {} if spec is None or spec.flat else {"terrain": spec}


def gait(model: str, engine: str = "reference", method: str | None = None,
         slope: float | None = None, preset: str | None = None, *,
         contact: "ContactSettings | Mapping | None" = None, liftoff: str | None = None,
         friction: str | None = None, terrain: "str | TerrainSpec | None" = None,
         **values: float) -> GaitResult:
    """The steady gait of ``model`` and its descriptors.

    ``method``: ``"cycle"`` (reference only, its default: Newton on the Poincare map,
    with Floquet multipliers) or ``"simulate"`` (MuJoCo's default: 100 s from the
    default start, then the mean of 20 steps, as the paper does). ``contact``: MuJoCo's
    contact settings; ``liftoff``: VCRW3's lift-off reading (in MuJoCo, the contact
    phase its controller uses); ``friction``: the exact model's friction law,
    ``"no_slip"`` (the default, the paper's reading) or ``"coulomb"`` (with the
    parameter mu; reference only). ``terrain``: uneven ground (``simulate`` only; see
    ``terrain_spec``).
    """
    check_engine(engine)
    p = params(model, preset, slope, **values)
    method = method or DEFAULT_METHOD[engine]
    if method not in ("cycle", "simulate"):
        raise InputError(f"unknown method {method!r}; known: cycle, simulate")
    if method == "cycle" and engine != "reference":
        raise InputError("--method cycle needs --engine reference (MuJoCo has no "
                         "Poincare map)")
    ground = _terrain(terrain)
    if ground and method == "cycle":
        raise InputError("--terrain needs --method simulate: on uneven ground no two "
                         "steps are alike, so there is no limit cycle to find")
    opts = {**_contact(engine, contact, model), **_liftoff(model, engine, liftoff),
            **_friction(engine, friction), **ground}
    return engine_module(engine).gait(model, p, method, **opts)


def check_duration(duration: float) -> None:
    """A simulated time must be a positive finite number of seconds."""
    number = isinstance(duration, (int, float)) and not isinstance(duration, bool)
    if not (number and 0 < duration < math.inf):
        shown = f"{duration:g}" if number else repr(duration)
        raise InputError(f"--duration must be a positive finite number of seconds, "
                         f"got {shown}")


def simulate(model: str, duration: float = 10.0, engine: str = "reference",
             slope: float | None = None, preset: str | None = None, *,
             contact: "ContactSettings | Mapping | None" = None,
             liftoff: str | None = None, friction: str | None = None,
             log: str | None = None, video: str | None = None,
             log_rate: float | None = LOG_RATE_HZ, keep_trajectory: bool = True,
             terrain: "str | TerrainSpec | None" = None, **values: float) -> Run:
    """Walk ``duration`` seconds from the default start; ``Run.trajectory`` holds the
    samples, ``Run.steps`` the steps, ``Run.failure`` why it ended early (or None).
    ``friction``: as for ``gait``; ``terrain``: uneven ground (see ``terrain_spec``).

    ``log`` (an .mcap path) and ``video`` (an .mp4 path) are written while the walk
    runs: the samples stream into them as the engine produces them. The log holds
    the dense samples at ``log_rate`` Hz (None: every sample, read back bit for bit)
    and Foxglove's views at their own rates (docs/logs.md). ``keep_trajectory=False``
    keeps no samples in memory (``Run.trajectory`` is None): with a log or a video,
    memory then stays the same whatever the duration. A finished Run can also be
    written afterwards with ``vcrw_mj.outputs.mcap_log.write_run`` and
    ``vcrw_mj.outputs.video.render_run``. A walk that goes past the end of a profile
    file is bad input: nothing is written."""
    check_engine(engine)
    check_duration(duration)
    check_rate(log_rate, "log_rate")
    p = params(model, preset, slope, **values)
    opts = {**_contact(engine, contact, model), **_liftoff(model, engine, liftoff),
            **_friction(engine, friction)}
    mod = engine_module(engine)
    spec = terrain_spec(terrain)
    if spec is not None and not spec.flat:   # the ground, built once: the run and its
        from reference_solver.terrain import ground        # log and video share it
        opts["terrain"] = ground(spec, p.L, duration=float(duration))
    if log is None and video is None:
        return mod.simulate(model, p, float(duration), keep_trajectory=keep_trajectory,
                            **opts)
    from .outputs.streams import Outputs
    settings = None
    if engine == "mujoco":           # the settings the run uses, for the log's metadata
        from .engine.contact import default_for
        settings = opts.get("contact") or default_for(model)
    out = Outputs(model, engine, p, float(duration), log=log, video=video,
                  log_rate=log_rate, contact=settings, terrain=opts.get("terrain"))
    try:
        run = mod.simulate(model, p, float(duration), sink=out.sink,
                           keep_trajectory=keep_trajectory, **opts)
    except InputError:    # bad input found by the walk (a profile too short): no files
        out.discard()
        raise
    except BaseException:
        out.abort()
        raise
    out.close(run)
    return run


def view(target: str, engine: str = "mujoco", slope: float | None = None,
         preset: str | None = None, *, contact: "ContactSettings | Mapping | None" = None,
         duration: float | None = None, **values: float) -> None:
    """MuJoCo's interactive viewer on a walker (``target`` a model name; VCRW3 under
    the paper's controller) or replaying a log of either engine (``target`` a .mcap
    file), at real time; space pauses. ``duration`` [s] closes it after that much
    simulated time; without it, it stays open until closed."""
    from .outputs import viewer
    if duration is not None:
        check_duration(duration)
    if str(target).lower().endswith(".mcap"):
        if slope is not None or preset is not None or contact or values:
            raise InputError("a log replays as it was recorded: --slope, --preset and "
                             "--set apply only to a model")
        return viewer.view_log(target, duration)
    if engine != "mujoco":
        raise InputError(f"the viewer runs MuJoCo, not engine {engine!r}; to watch the "
                         "reference engine, log a run (vcrw simulate ... --log FILE.mcap) "
                         "and view the log")
    p = params(target, preset, slope, **values)
    if isinstance(contact, Mapping):       # changes to the settings the walker runs with
        from .engine.contact import default_for
        contact = default_for(target).with_values(**contact)
    return viewer.view_walker(target, p, contact, duration)


def sweep(model: str, out: str, engine: str = "reference", *, b: ValueList | None = None,
          slope: ValueList | None = None,
          grid: "Mapping[str, ValueList] | Sequence[tuple[str, ValueList]]" = (),
          preset: str | None = None, jobs: int | None = None, executor: str = "local",
          scheduler: str | None = None, fixed: Mapping[str, float] | None = None,
          friction: str | None = None, **values: float) -> "SweepResult":
    """Gait descriptors over a grid (the paper's Figs. 3-4), written to ``out`` (CSV,
    with Parquet, edges and a plot beside it) as the points finish; a second call with
    the same arguments resumes. ``b`` and ``slope`` default to the paper's grid;
    ``grid`` sweeps any other parameter; ``fixed`` (or keywords) holds values at every
    point.
    ``executor``: ``"local"`` (``jobs`` processes) or ``"dask"`` (``scheduler``, else a
    local cluster); ``friction``: as for ``gait`` (reference only)."""
    from .studies import sweep as study
    check_engine(engine)
    _friction(engine, friction)
    _study_executor(executor)
    plan = study.build_plan(model, engine, preset=preset, fixed={**(fixed or {}), **values},
                            b=b, slope=slope, grid=grid, friction=friction, jobs=jobs)
    return study.run(plan, out, jobs=jobs, executor=executor, scheduler=scheduler)


def _study_executor(executor: str) -> None:
    if executor not in ("local", "dask"):
        raise InputError(f"unknown executor {executor!r}; known: local, dask")


def mfpt(model: str, out: str, engine: str = "reference", *, sigma: ValueList,
         corr: float | None = None, trials: int | None = None,
         max_steps: int | None = None, method: str = "monte_carlo", seed: int = 0,
         preset: str | None = None, slope: float | None = None, jobs: int | None = None,
         executor: str = "local", scheduler: str | None = None,
         **values: float) -> "MfptResult":
    """Mean first-passage time on rough ground (docs/robustness.md): at each ``sigma``
    [m] (a LIST), ``trials`` walks from the default start on rough ground of
    correlation length ``corr`` [m], each until it fails or completes ``max_steps``
    steps (``method`` "monte_carlo"), and/or the Markov chain of the exact step-to-step
    return map ("markov", reference only; "both"). Writes ``out`` (one row per sigma
    and method), the trials beside it as they finish, and a plot; a second call with
    the same arguments resumes."""
    from .studies import mfpt as study
    check_engine(engine)
    _study_executor(executor)
    p = params(model, preset, slope, **values)
    plan = study.build_plan(model, engine, p, sigma, corr,
                            study.DEFAULT_TRIALS if trials is None else trials,
                            study.DEFAULT_MAX_STEPS if max_steps is None else max_steps,
                            method, seed, jobs)
    return study.run(plan, out, jobs=jobs, executor=executor, scheduler=scheduler)


def basin(model: str, out: str, engine: str = "reference", *, plane: str = "start",
          x: ValueList | None = None, y: ValueList | None = None,
          steps: int | None = None, preset: str | None = None, slope: float | None = None,
          jobs: int | None = None, executor: str = "local", scheduler: str | None = None,
          **values: float) -> "BasinResult":
    """Basins of attraction (docs/robustness.md): a grid of starts in ``plane``
    ("start": theta1 x omega0; "springs": frame 2 turned by dtheta x spinning domega
    faster), each walked ``steps`` steps on flat ground and classified against the
    engine's own gait. Writes ``out`` (one row per start, resumable) and a map."""
    from .studies import basin as study
    check_engine(engine)
    _study_executor(executor)
    p = params(model, preset, slope, **values)
    plan = study.build_plan(model, engine, p, plane, x, y,
                            study.DEFAULT_STEPS if steps is None else steps, jobs)
    return study.run(plan, out, jobs=jobs, executor=executor, scheduler=scheduler)


def validate(quick: bool = False) -> "Report":
    """MuJoCo against the exact model on the validation table (``quick``: Table I and
    two values of b at slope 0.1). ``report.passed`` and ``report.text()``."""
    from .studies import validate as study
    return study.run(quick=quick)


def drop(model: str, height: float, engine: str = "reference", spin: float = 0.0,
         preset: str | None = None, *, contact: "ContactSettings | Mapping | None" = None,
         **values: float) -> "DropResult":
    """The drop test: ``model`` (rw8, vcrw1, vcrw2 or tw4) released ``height`` metres
    above level ground (its lowest foot), still or spinning forward at ``spin`` rad/s,
    and followed through its first impact (docs/family.md)."""
    from .studies.drop import check_drop
    check_engine(engine)
    check_drop(model, height, spin)
    if values.get("slope", 0.0) != 0.0:
        raise InputError("the drop test is onto level ground: it takes no slope")
    values.pop("slope", None)
    p = params(model, preset, 0.0, **values)
    return engine_module(engine).drop(model, p, float(height), float(spin),
                                      **_contact(engine, contact, model))


def drop_study(out: str, models: Sequence[str] | None = None,
               heights: ValueList | None = None, engines: Sequence[str] | None = None,
               spin: float = 0.0) -> "DropStudy":
    """The drop test over models x heights x engines: ``out`` (CSV) and a figure beside."""
    from reference_solver.params import FAMILY, parse_list

    from .outputs.paths import check_writable
    from .registry import ENGINES
    from .studies import drop as study
    hs = parse_list(heights, "--height") if isinstance(heights, str) else heights
    check_writable(out)
    return study.run(out, models=tuple(models or FAMILY), heights=hs,
                     engines=tuple(engines or ENGINES), spin=spin)


def family(out_dir: str, slopes: ValueList | None = None, heights: ValueList | None = None,
           preset: str | None = None) -> "FamilyResult":
    """rw8, VCRW1, VCRW2 and tw4 compared against the slope, and dropped: tables and
    figures in ``out_dir`` (docs/family.md)."""
    from reference_solver.params import parse_list

    from .outputs.paths import ensure_dir
    from .studies import family as study
    hs = parse_list(heights, "--height") if isinstance(heights, str) else heights
    ensure_dir(out_dir)
    return study.run(out_dir, slopes=slopes or study.DEFAULT_SLOPES, heights=hs,
                     preset=preset)
