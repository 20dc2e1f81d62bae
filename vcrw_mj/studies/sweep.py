"""``vcrw sweep``: gait descriptors over a grid of parameters (the paper's Figs. 3-4).

The grid is the product of the swept lists: b (default DEFAULT_B_GRID, for the walkers
with springs), slope (default
DEFAULT_SLOPE_RANGE for the passive walkers) and any parameter of Params given with
``--grid NAME=LIST``. Its *axis* is the parameter the curves are drawn against: slope
when it has several values, else the longest list.

The two engines are used the way each is best at:
- reference: one task per curve (all axis values at fixed other values), followed by
  continuation of the limit cycle, which also locates where the gait stops existing or
  loses stability (the edges, written to FILE.edges.csv);
- mujoco: the paper's method, 100 s from the default start and the mean of the 20 steps
  after, in small batches through ``gait_batch`` (MuJoCo's rollout), one per core.

The exact model's friction law (``friction``: no slip or Coulomb, reference only) is
the same at every point and goes into every row; MuJoCo's contact is Coulomb.

Rows go to the CSV as each task returns; re-running the same command skips the points
already there. Parquet (rows and edges) is rebuilt from the CSV on resume and at the end,
the three-panel plot (FILE.png, FILE.pdf) at the end.
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

from reference_solver.errors import InputError, interrupted
from reference_solver.params import (DEFAULT_B_GRID, DEFAULT_SLOPE_RANGE, FRICTION_LAWS,
                                     PASSIVE_MODELS, SPECS, ParameterError, Params,
                                     check_friction, make_params, parse_list,
                                     parse_number, unknown_parameter)

from . import runner
from . import sweep_store as store

#: The method each engine's sweep uses (docs/cli.md ``--method``).
METHODS = {"reference": "cycle", "mujoco": "simulate"}
#: MuJoCo points per task (one gait_batch call on one thread). Tasks run on a pool of
#: --jobs processes: on 2 cores that measured 1.8x over one core, against 1.5x for
#: one process whose gait_batch runs 2 MuJoCo threads (its event tracking is Python,
#: serial between rollout chunks). Small batches stream rows often.
MUJOCO_BATCH = 2
#: CPU seconds a point costs, for refusing a sweep too large before any work: the
#: reference's continuation and MuJoCo's 100-s gait, as benchmarks/bench_sweep.py
#: measured them on the 2-core development machine (17.6 s and 231.5 s on 2 cores for
#: 256 points).
SECONDS_PER_POINT = {"reference": 0.14, "mujoco": 1.8}


# -- the grid ------------------------------------------------------------------------
@dataclass(frozen=True)
class Plan:
    model: str
    engine: str
    preset: str | None
    fixed: dict            # --set values
    axes: dict             # swept name -> list of values, in grid order
    axis: str              # the curves' abscissa (and the continuation parameter)
    friction: str = FRICTION_LAWS[0]   # the exact model's friction law

    @property
    def method(self) -> str:
        return METHODS[self.engine]

    @property
    def friction_law(self) -> str:
        """The friction law of the rows: the exact model's, or MuJoCo's Coulomb."""
        return self.friction if self.engine == "reference" else "coulomb"

    def params(self, **values: float) -> Params:
        return make_params(self.model, self.preset, **self.fixed, **values)

    def fixed_values(self) -> dict:
        """Every parameter that is the same at all points of this sweep."""
        return {k: v for k, v in self.params().as_dict(self.model).items()
                if k not in self.axes}

    def curves(self) -> list[Params]:
        """One Params per curve: the other swept values, the axis at its first value."""
        others = [n for n in self.axes if n != self.axis]
        first = {self.axis: self.axes[self.axis][0]}
        return [self.params(**first, **dict(zip(others, combo)))
                for combo in itertools.product(*(self.axes[n] for n in others))]

    def points(self) -> list[Params]:
        return [p.with_values(**{self.axis: v})
                for p in self.curves() for v in self.axes[self.axis]]

    def key(self, p: Params) -> tuple:
        return store.point_key(self.model, self.engine, p.as_dict(self.model))


def _count(spec) -> int:
    """How many values a LIST holds, without building it (``START:STOP:N`` with a huge
    N is refused by its size, not built); malformed text counts 1 and is refused when
    it is parsed."""
    if not isinstance(spec, str):
        return len(spec)
    parts = spec.strip().split(":")
    if len(parts) == 3:
        try:
            return max(1, int(parts[2]))
        except ValueError:
            return 1
    return spec.count(",") + 1


def _values(spec, what: str) -> list[float]:
    """A LIST given as text (``a,b,c`` or ``START:STOP:N``) or as numbers."""
    if isinstance(spec, str):
        return parse_list(spec, what)
    values = [parse_number(str(v), what) for v in spec]
    if not values:
        raise ParameterError(f"{what}: the list is empty")
    return values


def build_plan(model: str, engine: str = "reference", *, preset: str | None = None,
               fixed: dict | None = None, b=None, slope=None, grid=(),
               friction: str | None = None, jobs: int | None = None) -> Plan:
    """The grid; every point is validated before any work, and a grid too large for
    the ``jobs`` cores (runner.check_size) is refused before it is built.

    ``fixed``: values held at every point; ``b``, ``slope``: a LIST (text or numbers);
    ``grid``: (name, LIST) pairs for any other swept parameter, in order;
    ``friction``: the exact model's friction law (None: no slip).
    """
    if friction is not None and engine != "reference":
        raise InputError("--friction applies only to --engine reference (MuJoCo's contact "
                         "is always Coulomb friction with mu)")
    friction = check_friction(friction or FRICTION_LAWS[0])
    fixed = dict(fixed or {})
    pairs = list(grid.items() if isinstance(grid, dict) else grid)
    sizes = [_count(v) for _, v in pairs]
    sizes.append(_count(b) if b is not None else 1 if "b" in fixed else len(DEFAULT_B_GRID))
    if slope is not None:
        sizes.append(_count(slope))
    elif "slope" not in fixed and model in PASSIVE_MODELS:
        sizes.append(_count(DEFAULT_SLOPE_RANGE))
    runner.check_size(f"vcrw sweep {model} ({engine})", math.prod(sizes),
                      SECONDS_PER_POINT.get(engine, 1.0), runner.cores_for("local", jobs))
    axes: dict[str, list[float]] = {}

    def add(name: str, spec, what: str) -> None:
        if name not in SPECS:
            raise ParameterError(f"{what}: {unknown_parameter(name, model)}")
        if name in axes:
            raise ParameterError(f"{what}: {name} is swept twice")
        if name in fixed:
            raise ParameterError(f"{what}: {name} is both swept and fixed by --set")
        values = _values(spec, what)
        if len(set(values)) != len(values):
            raise ParameterError(f"{what}: {spec!r} repeats a value")
        axes[name] = values

    if b is not None:
        add("b", b, "--b")
    for name, spec in pairs:
        add(name, spec, f"--grid {name}")
    if slope is not None:
        add("slope", slope, "--slope")
    if "b" not in axes and "b" not in fixed and SPECS["b"].applies_to(model, "b"):
        axes = {"b": list(DEFAULT_B_GRID), **axes}
    if "slope" not in axes and "slope" not in fixed and model in PASSIVE_MODELS:
        axes["slope"] = parse_list(DEFAULT_SLOPE_RANGE, "default slope range")
    if not axes:
        raise ParameterError("nothing to sweep: give --b, --slope or --grid NAME=LIST")
    if len(axes.get("slope", ())) > 1:
        axis = "slope"
    else:
        axis = max(axes, key=lambda n: len(axes[n]))  # first of the longest lists
    plan = Plan(model, engine, preset, fixed, axes, axis, friction)
    plan.points()  # raises ParameterError at the first invalid point
    return plan


# -- the work, as small picklable tasks -----------------------------------------------
def _reference_curve(model: str, base: Params, axis: str, values: list[float],
                     friction: str = FRICTION_LAWS[0]):
    from reference_solver.continuation import follow
    from reference_solver.engine import options
    return follow(model, base, axis, list(values), opts=options(None, friction, cycle=True))


def _reference_points(model: str, base: Params, axis: str, values: list[float],
                      friction: str = FRICTION_LAWS[0]):
    """The points of a curve one by one (Newton from the default start each), for a
    curve whose continuation raised: its points are kept, its edges are not located."""
    from reference_solver.engine import gait
    return [gait(model, base.with_values(**{axis: v}), "cycle", friction=friction)
            for v in values]


def _mujoco_batch(model: str, params: list[Params], nthread: int):
    from vcrw_mj.engine import gait_batch
    return gait_batch(model, list(params), nthread=nthread)


#: The engine calls behind the tasks. A task carries its call (pickled by name), so a
#: replacement put here (a stand-in engine in the tests) reaches pool and Dask workers.
ENGINE_CALLS = {"reference": _reference_curve, "mujoco": _mujoco_batch,
                "reference_points": _reference_points}
#: Edge kind recording that a curve's continuation raised (its edges are unknown).
CONTINUATION_ERROR = "continuation_error"


@dataclass(frozen=True)
class CurveTask:
    """Reference: continuation along ``axis`` from ``base`` over ``values``."""
    model: str
    base: Params
    axis: str
    values: tuple
    call: object = _reference_curve
    fallback: object = _reference_points
    friction: str = FRICTION_LAWS[0]


@dataclass(frozen=True)
class BatchTask:
    """MuJoCo: independent points, one rollout on ``nthread`` MuJoCo threads."""
    model: str
    points: tuple
    nthread: int
    call: object = _mujoco_batch


@dataclass(frozen=True)
class _ContinuationError:
    """An edge row's worth of "this curve's edges are unknown" (see execute)."""
    name: str
    detail: str
    value: None = None
    kind: str = CONTINUATION_ERROR
    side: str = ""


def _error_text(e: BaseException) -> str:
    return f"{type(e).__name__}: {e}"


def _stop_if_interrupted(e: Exception) -> None:
    """A Ctrl-C inside compiled code arrives as another error: stop, do not record it."""
    if interrupted(e):
        raise KeyboardInterrupt from None


def execute(task) -> dict:
    """Run one task; returns its rows (and edges), with engine errors as rows, and
    the CPU time it took (so a sweep can say how well it used its cores)."""
    cpu0 = time.process_time()
    if isinstance(task, CurveTask):
        points = [task.base.with_values(**{task.axis: v}) for v in task.values]
        engine, edges = "reference", []
        try:
            results, found = task.call(task.model, task.base, task.axis, task.values,
                                       task.friction)
            edges = [store.edge_row(task.model, engine, task.base, e, task.friction)
                     for e in found]
            errors = [None] * len(points)
        except ImportError:
            raise  # no engine at all: the sweep stops, see main
        except Exception as e:  # a broken curve is recorded, not fatal to the sweep
            _stop_if_interrupted(e)
            edges = [store.edge_row(task.model, engine, task.base, _ContinuationError(
                task.axis, f"continuation raised {_error_text(e)}; points solved one by "
                           "one, edges not located"), task.friction)]
            results, errors = [], []
            for p in points:
                try:
                    results.append(task.fallback(task.model, task.base, task.axis,
                                                 [getattr(p, task.axis)], task.friction)[0])
                    errors.append(None)
                except ImportError:
                    raise
                except Exception as e2:
                    _stop_if_interrupted(e2)
                    results.append(None)
                    errors.append(_error_text(e2))
    else:
        points, engine, edges = list(task.points), "mujoco", []
        try:
            results = task.call(task.model, points, task.nthread)
            errors = [None] * len(points)
        except ImportError:
            raise
        except Exception as e:
            _stop_if_interrupted(e)
            results, errors = [None] * len(points), [_error_text(e)] * len(points)
    friction = task.friction if engine == "reference" else "coulomb"
    rows = [store.result_row(task.model, engine, METHODS[engine], p, r, err, friction)
            for p, r, err in zip(points, results, errors)]
    return {"rows": rows, "edges": edges, "cpu_s": time.process_time() - cpu0}


def make_tasks(plan: Plan, done: set) -> list:
    """Tasks for the points not in ``done``. A reference curve with any point missing
    is followed again whole (continuation needs its neighbours); its rows already
    written are not written twice."""
    if plan.engine == "reference":
        tasks = []
        for base in plan.curves():
            values = plan.axes[plan.axis]
            pts = [base.with_values(**{plan.axis: v}) for v in values]
            if any(plan.key(p) not in done for p in pts):
                tasks.append(CurveTask(plan.model, base, plan.axis, tuple(values),
                                       ENGINE_CALLS["reference"],
                                       ENGINE_CALLS["reference_points"], plan.friction))
        return tasks
    todo = [p for p in plan.points() if plan.key(p) not in done]
    return [BatchTask(plan.model, tuple(todo[i:i + MUJOCO_BATCH]), 1, ENGINE_CALLS["mujoco"])
            for i in range(0, len(todo), MUJOCO_BATCH)]


# -- output paths and the command ----------------------------------------------------
@dataclass(frozen=True)
class Outputs:
    csv: str
    parquet: str
    edges: str
    edges_parquet: str
    png: str
    pdf: str


def outputs(out: str) -> Outputs:
    stem = runner.stem(out)
    return Outputs(out, stem + ".parquet", stem + ".edges.csv", stem + ".edges.parquet",
                   stem + ".png", stem + ".pdf")


@dataclass(frozen=True)
class SweepResult:
    """What a finished sweep did and where it wrote it."""

    plan: Plan
    paths: Outputs
    rows: list            # every row of the table (this sweep's and earlier ones')
    edges: list
    points: int           # points of this sweep's grid
    walking: int          # of them, the ones that walk
    tasks: int            # tasks run now (the rest was there from before)
    wall_s: float
    cpu_s: float
    broken_curves: int    # reference curves whose continuation raised


def run(plan: Plan, out: str, jobs: int | None = None, executor: str = "local",
        scheduler: str | None = None) -> SweepResult:
    """Run the sweep ``plan`` into ``out`` (CSV; Parquet, edges and plot beside it),
    resuming what an earlier run of the same sweep left there."""
    from vcrw_mj.outputs.paths import check_writable

    if jobs is not None and jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {jobs}")
    paths = outputs(out)
    for path in (paths.csv, paths.parquet, paths.edges, paths.png, paths.pdf):
        check_writable(path)
    rows_t = store.rows_table(paths.csv, plan.model)
    edges_t = store.edges_table(paths.edges, plan.model)
    try:
        existing = rows_t.read()
        store.check_compatible(existing, paths.csv, plan.model, plan.engine,
                               plan.fixed_values(), plan.friction_law)
        if existing:
            edges_t.read()
    except store.StoreError as e:
        raise InputError(str(e)) from None

    points = plan.points()
    planned = {plan.key(p) for p in points}
    stray = next((r for r in existing
                  if store.point_key(plan.model, plan.engine, r) not in planned), None)
    if stray is not None:      # resuming is the same grid; another one is another sweep
        where = ", ".join(f"{n}={stray[n]:g}" for n in plan.axes)
        raise InputError(f"{paths.csv} holds another sweep (its point {where} is not on "
                         "this grid): use another --out, or its own grid to resume it")
    status = {store.point_key(plan.model, plan.engine, r): r["status"] for r in existing}
    done = set(status)
    failed = sum(1 for k, s in status.items() if k in planned and s != "walking")
    tasks = make_tasks(plan, done)
    pool = runner.start(executor, jobs, scheduler)   # before any file is touched
    try:
        if existing:
            store.write_parquet(rows_t, paths.parquet)
        rows_t.open()
        edges_t.open(fresh=not existing)
    except BaseException:
        pool.close(cancel=True)
        raise

    before = len(planned & done)
    counts = {"failed": failed}

    def write(res) -> int:
        for e in res["edges"]:
            edges_t.append(e)
        n = 0
        for row in res["rows"]:
            key = store.point_key(plan.model, plan.engine, row)
            if key in done:
                continue
            rows_t.append(row)
            done.add(key)
            counts["failed"] += row["status"] != "walking"
            n += 1
        return n

    try:
        driven = runner.drive(pool, tasks, execute, write, total=len(points) - before,
                              unit="pt", desc=f"{plan.model} {plan.engine}" + (
                                  f" ({before} done before)" if before else ""),
                              postfix=lambda: dict(counts))
    except ModuleNotFoundError as e:
        raise InputError(f"engine {plan.engine!r} is not available in this version "
                         f"(no module {e.name})") from None
    finally:
        rows_t.close()
        edges_t.close()
        store.write_parquet(rows_t, paths.parquet)
        store.write_parquet(edges_t, paths.edges_parquet)

    from .sweep_plot import plot_sweep
    rows = rows_t.read()
    if plan.engine == "mujoco":  # no continuation: the edges are the grid's brackets
        edges = store.bracket_edges(rows, plan.model, plan.axis)
    else:                        # a curve followed again on resume wrote its edges twice
        edges = store.unique_edges(edges_t.read())
    edges_t.rewrite(edges)
    store.write_parquet(edges_t, paths.edges_parquet)
    plot_sweep(rows, edges, plan.axis, [paths.png, paths.pdf],
               title=f"{plan.model}, {plan.engine} ({plan.method}, {plan.friction_law})")
    walking = sum(1 for r in rows if r["status"] == "walking"
                  and store.point_key(plan.model, plan.engine, r) in planned)
    broken = sum(1 for e in edges if e["kind"] == CONTINUATION_ERROR)
    return SweepResult(plan, paths, rows, edges, len(points), walking, driven.tasks,
                       driven.wall_s, driven.cpu_s, broken)
