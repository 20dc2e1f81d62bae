"""``vcrw basin``: which starts converge to the gait (basins of attraction).

A plane of starts, each walked on flat ground for ``steps`` steps (or until it fails):

* ``start``: the default start's theta1 [rad] (x) and omega0 [rad/s] (y), the
  parameters of MODEL's default start;
* ``springs``: the default start with cross frame 2 (limbs 2 and 4) turned by dtheta
  [rad] about its centre (x) and spinning domega [rad/s] faster than frame 1 (y): the
  springs stretched and moving, the walker otherwise as in the default start.

Each start is classified by its engine against that engine's own steady gait (the
reference: its limit cycle; MuJoCo: its 100-s gait): ``converged`` when the last step's
period and length are within ``TOLERANCE`` of the gait's, ``walking`` when it still
walks after ``steps`` steps but elsewhere (a slow transient or another gait), else
``failed`` with the failure's reason and step. The table (one row per start, written
as starts finish, resumable) and a map of the plane (FILE.png, FILE.pdf) are written.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field


from reference_solver.errors import InputError
from reference_solver.geometry import default_start
from reference_solver.params import SPECS, SPRINGLESS_MODELS, Params

from . import runner
from . import sweep_store as store

PLANES = {"start": ("theta1", "omega0"), "springs": ("dtheta", "domega")}
#: Default grids (START:STOP:N) of each plane's axes.
DEFAULT_GRID = {"theta1": "-0.35:0.35:15", "omega0": "0.25:4:16",
                "dtheta": "-0.35:0.35:15", "domega": "-4:4:17"}
UNITS = {"theta1": "rad", "omega0": "rad/s", "dtheta": "rad", "domega": "rad/s"}
#: Frame 2 may turn at most this far [rad]: beyond pi/8 one of its feet would start
#: below the floor (the next spoke is pi/4 away).
MAX_DTHETA = math.pi / 8
#: Steps walked per start.
DEFAULT_STEPS = 30
#: A start has converged when its last step's T and S are this close to the gait's.
TOLERANCE = 0.01
#: Starts per task (reference: one process; MuJoCo: one run of them together on threads).
BATCH = {"reference": 8, "mujoco": 8}

RESULTS = ("plane", "x_name", "x", "y_name", "y", "steps", "steps_walked", "status",
           "failure_reason", "failure_step", "T_last", "S_last", "T_gait", "S_gait",
           "deviation")
TEXT = ("model", "engine", "friction", "plane", "x_name", "y_name", "status",
        "failure_reason")
STATUSES = ("converged", "walking", "failed")


def columns(model: str) -> list[str]:
    return store.study_columns(model, RESULTS)


def spring_start(model: str, p: Params, dtheta: float, domega: float):
    """The default start with frame 2 turned by dtheta about its centre and spinning
    domega faster (paper coordinates)."""
    q, qd = default_start(model, p)
    for limb in (1, 3):            # limbs 2 and 4: cross frame 2
        q[3 * limb + 2] += dtheta
        qd[3 * limb + 2] += domega
    return q, qd


@dataclass(frozen=True)
class Plan:
    model: str
    engine: str
    p: Params
    plane: str
    xs: tuple
    ys: tuple
    steps: int

    @property
    def names(self) -> tuple[str, str]:
        return PLANES[self.plane]

    def start(self, x: float, y: float) -> tuple[Params, tuple]:
        """The params and (q, qd) of the start at (x, y)."""
        if self.plane == "start":
            p = self.p.with_values(theta1=x, omega0=y)
            return p, default_start(self.model, p)
        return self.p, spring_start(self.model, self.p, x, y)

    def fixed(self) -> dict:
        """What every row of this study shares (a file with others is refused)."""
        d = {k: v for k, v in self.p.as_dict(self.model).items()
             if self.plane != "start" or k not in ("theta1", "omega0")}
        return {**d, "steps": float(self.steps)}


def build_plan(model: str, engine: str, p: Params, plane: str = "start", x=None, y=None,
               steps: int = DEFAULT_STEPS, jobs: int | None = None) -> Plan:
    """The plane of starts, checked before any work."""
    from .sweep import _count, _values
    runner.check_trial_model("vcrw basin", model)
    if plane not in PLANES:
        raise InputError(f"unknown --plane {plane!r}; known: {', '.join(PLANES)}")
    if plane == "springs" and model in SPRINGLESS_MODELS:
        raise InputError(f"{model} has no springs: its limbs form one rigid wheel, so "
                         "there is no frame 2 to turn against frame 1 (--plane start)")
    if not (isinstance(steps, int) and steps >= 2):
        raise InputError(f"--steps must be an integer of at least 2, got {steps!r}")
    xn, yn = PLANES[plane]
    x = DEFAULT_GRID[xn] if x is None else x
    y = DEFAULT_GRID[yn] if y is None else y
    n = _count(x) * _count(y)
    runner.check_size(f"vcrw basin {model} ({engine})", n,
                      steps * runner.SECONDS_PER_STEP[engine], runner.cores_for("local", jobs),
                      unit="starts")
    xs, ys = _values(x, f"--x ({xn})"), _values(y, f"--y ({yn})")
    for name, vals in ((xn, xs), (yn, ys)):
        if len(set(vals)) != len(vals):
            raise InputError(f"the {name} values repeat a value")
        for v in vals:
            if name in SPECS:
                p.with_values(**{name: v})          # theta1, omega0 in their ranges
            elif name == "dtheta" and not abs(v) < MAX_DTHETA:
                raise InputError(f"dtheta={v:g} rad is outside (-pi/8, pi/8): a foot of "
                                 "frame 2 would start below the floor")
    return Plan(model, engine, p, plane, tuple(xs), tuple(ys), steps)


# -- the work ------------------------------------------------------------------------
def _reference_trials(model, params, starts, steps, nthread):
    from reference_solver.trials import trials
    return trials(model, params, [None] * len(params), steps, starts=starts)


def _mujoco_trials(model, params, starts, steps, nthread):
    from vcrw_mj.engine.trials import trials
    return trials(model, params, [None] * len(params), steps, starts=starts,
                  nthread=nthread)


def _reference_gait(model, p):
    from reference_solver.engine import gait
    return gait(model, p, "cycle")


def _mujoco_gait(model, p):
    from vcrw_mj.engine import gait
    return gait(model, p)


ENGINE_CALLS = {"reference": _reference_trials, "mujoco": _mujoco_trials}
GAIT_CALLS = {"reference": _reference_gait, "mujoco": _mujoco_gait}


@dataclass(frozen=True)
class Task:
    plan: Plan
    points: tuple            # (x, y) pairs
    gait: tuple              # (T, S) of the engine's gait, or (nan, nan)
    nthread: int = 1
    call: object = field(default=None, compare=False)


def classify(run, steps: int, gait: tuple) -> dict:
    """Status, last step and deviation of one walk from the gait (T, S)."""
    T, S = gait
    last = run.steps[-1] if run.steps else None
    out = {"steps_walked": len(run.steps), "T_last": last.T if last else None,
           "S_last": last.S if last else None, "T_gait": T, "S_gait": S,
           "failure_reason": None, "failure_step": None, "deviation": None}
    if run.failure is not None:
        out.update(status="failed", failure_reason=run.failure.reason,
                   failure_step=run.failure.step)
        return out
    dev = max(abs(last.T / T - 1), abs(last.S / S - 1)) if math.isfinite(T) else math.inf
    out.update(status="converged" if dev <= TOLERANCE else "walking", deviation=dev)
    return out


def execute(task: Task) -> dict:
    cpu0 = time.process_time()
    plan = task.plan
    made = [plan.start(x, y) for x, y in task.points]
    runs = task.call(plan.model, [p for p, _ in made], [s for _, s in made], plan.steps,
                     task.nthread)
    xn, yn = plan.names
    rows = []
    for (x, y), (p, _), run in zip(task.points, made, runs):
        row = {"model": plan.model, "engine": plan.engine, "friction": "no_slip",
               "plane": plan.plane,
               "x_name": xn, "x": x, "y_name": yn, "y": y, "steps": plan.steps,
               **p.as_dict(plan.model)}
        row.update(classify(run, plan.steps, task.gait))
        rows.append(row)
    return {"rows": rows, "cpu_s": time.process_time() - cpu0}


def steady_gait(plan: Plan) -> tuple[float, float]:
    """(T, S) of the engine's steady gait at the plan's parameters ((nan, nan) if none)."""
    g = GAIT_CALLS[plan.engine](plan.model, plan.p)
    if g.failure is not None or not g.steps:
        return (math.nan, math.nan)
    return (g.step_period, g.step_length)


# -- outputs and the command -----------------------------------------------------------
@dataclass(frozen=True)
class Outputs:
    csv: str
    png: str
    pdf: str


def outputs(out: str) -> Outputs:
    stem = runner.stem(out)
    return Outputs(out, stem + ".png", stem + ".pdf")


@dataclass
class BasinResult:
    plan: Plan
    paths: Outputs
    rows: list
    counts: dict           # status -> starts of this plane
    run_now: int
    wall_s: float
    cpu_s: float


def _key(row) -> tuple:
    return (row["plane"], float(row["x"]), float(row["y"]))


def run(plan: Plan, out: str, jobs: int | None = None, executor: str = "local",
        scheduler: str | None = None) -> BasinResult:
    """Walk every start of the plan into ``out`` (resuming an earlier run's table)."""
    from vcrw_mj.outputs.paths import check_writable

    paths = outputs(out)
    for path in (paths.csv, paths.png, paths.pdf):
        check_writable(path)
    table = store.Table(paths.csv, columns(plan.model), text_cols=TEXT)
    try:
        existing = table.read()
        store.check_compatible(existing, paths.csv, plan.model, plan.engine, plan.fixed())
    except store.StoreError as e:
        raise InputError(str(e)) from None
    if any(r["plane"] != plan.plane for r in existing):
        raise InputError(f"{paths.csv} holds another plane of starts: use another --out")
    done = {_key(r) for r in existing}
    todo = [(x, y) for x in plan.xs for y in plan.ys if (plan.plane, x, y) not in done]
    threads = runner.cores_for(executor, jobs) if plan.engine == "mujoco" \
        and executor == "local" else 1
    gait = steady_gait(plan) if todo else (math.nan, math.nan)
    size = BATCH[plan.engine] * threads
    tasks = [Task(plan, tuple(todo[i:i + size]), gait, threads, ENGINE_CALLS[plan.engine])
             for i in range(0, len(todo), size)]
    pool = runner.start(executor, jobs, scheduler)
    try:
        table.open()
    except BaseException:
        pool.close(cancel=True)
        raise

    def write(res) -> int:
        for row in res["rows"]:
            if _key(row) not in done:
                table.append(row)
                done.add(_key(row))
        return len(res["rows"])

    try:
        driven = runner.drive(pool, tasks, execute, write, total=len(todo), unit="start",
                              desc=f"basin {plan.model} {plan.engine}")
    finally:
        table.close()
    rows = [r for r in table.read() if r["plane"] == plan.plane
            and float(r["x"]) in plan.xs and float(r["y"]) in plan.ys]
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    from .basin_plot import plot_basin
    plot_basin(rows, [paths.png, paths.pdf], title=f"{plan.model}, {plan.engine}: "
               f"{plan.plane} plane, {plan.steps} steps", units=UNITS)
    return BasinResult(plan, paths, rows, counts, len(todo), driven.wall_s, driven.cpu_s)
