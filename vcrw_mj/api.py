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
from reference_solver.params import Params, make_params
from reference_solver.records import GaitResult, Run

from .registry import DEFAULT_METHOD, check_engine, engine_module

if TYPE_CHECKING:   # heavy modules, imported only when a call needs them
    from reference_solver.records import DropResult

    from .engine.contact import ContactSettings
    from .studies.drop import DropStudy
    from .studies.family import FamilyResult
    from .studies.sweep import SweepResult
    from .studies.validate import Report

#: A LIST of swept values: numbers, or text ``a,b,c`` / ``START:STOP:N``.
ValueList = Union[str, Sequence[float]]


def params(model: str, preset: str | None = None, slope: float | None = None,
           **values: float) -> Params:
    """The validated parameters of ``model``: ``preset`` (None: the model's default),
    then ``slope`` [rad], then the named ``values``."""
    return make_params(model, preset=preset, slope=slope, **values)


def _contact(engine: str, contact) -> dict:
    """Engine keywords for MuJoCo contact settings: a ContactSettings, or a mapping of
    setting names (``{"timestep": 5e-4}``) applied to the default settings."""
    if contact is None:
        return {}
    if engine != "mujoco":
        raise InputError("contact settings apply only to engine 'mujoco'")
    if isinstance(contact, Mapping):
        from .engine.contact import DEFAULT
        contact = DEFAULT.with_values(**contact)
    return {"contact": contact}


def _liftoff(model: str, engine: str, liftoff: str | None) -> dict:
    if liftoff is None:
        return {}
    if engine != "reference" or model != "vcrw3":
        raise InputError("--liftoff applies only to vcrw3 with --engine reference "
                         "(docs/vcrw3.md)")
    return {"liftoff": liftoff}


def gait(model: str, engine: str = "reference", method: str | None = None,
         slope: float | None = None, preset: str | None = None, *,
         contact: "ContactSettings | Mapping | None" = None, liftoff: str | None = None,
         **values: float) -> GaitResult:
    """The steady gait of ``model`` and its descriptors.

    ``method``: ``"cycle"`` (reference only, its default: Newton on the Poincare map,
    with Floquet multipliers) or ``"simulate"`` (MuJoCo's default: 100 s from the
    default start, then the mean of 20 steps, as the paper does). ``contact``: MuJoCo's
    contact settings; ``liftoff``: VCRW3's lift-off reading (reference only).
    """
    check_engine(engine)
    p = params(model, preset, slope, **values)
    method = method or DEFAULT_METHOD[engine]
    if method not in ("cycle", "simulate"):
        raise InputError(f"unknown method {method!r}; known: cycle, simulate")
    if method == "cycle" and engine != "reference":
        raise InputError("--method cycle needs --engine reference (MuJoCo has no "
                         "Poincare map)")
    opts = {**_contact(engine, contact), **_liftoff(model, engine, liftoff)}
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
             liftoff: str | None = None, **values: float) -> Run:
    """Walk ``duration`` seconds from the default start; ``Run.trajectory`` holds the
    samples, ``Run.steps`` the steps, ``Run.failure`` why it ended early (or None).
    Write it out with ``vcrw_mj.outputs.mcap_log.write_run`` and
    ``vcrw_mj.outputs.video.render_run``."""
    check_engine(engine)
    check_duration(duration)
    p = params(model, preset, slope, **values)
    opts = {**_contact(engine, contact), **_liftoff(model, engine, liftoff)}
    return engine_module(engine).simulate(model, p, float(duration), **opts)


def sweep(model: str, out: str, engine: str = "reference", *, b: ValueList | None = None,
          slope: ValueList | None = None,
          grid: "Mapping[str, ValueList] | Sequence[tuple[str, ValueList]]" = (),
          preset: str | None = None, jobs: int | None = None, executor: str = "local",
          scheduler: str | None = None, fixed: Mapping[str, float] | None = None,
          **values: float) -> "SweepResult":
    """Gait descriptors over a grid (the paper's Figs. 3-4), written to ``out`` (CSV,
    with Parquet, edges and a plot beside it) as the points finish; a second call with
    the same arguments resumes. ``b`` and ``slope`` default to the paper's grid;
    ``grid`` sweeps any other parameter; ``fixed`` (or keywords) holds values at every
    point.
    ``executor``: ``"local"`` (``jobs`` processes) or ``"dask"`` (``scheduler``, else a
    local cluster)."""
    from .studies import sweep as study
    check_engine(engine)
    if executor not in ("local", "dask"):
        raise InputError(f"unknown executor {executor!r}; known: local, dask")
    plan = study.build_plan(model, engine, preset=preset, fixed={**(fixed or {}), **values},
                            b=b, slope=slope, grid=grid)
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
                                      **_contact(engine, contact))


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
