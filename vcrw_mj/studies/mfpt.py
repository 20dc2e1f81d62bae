"""``vcrw mfpt``: how many steps a walker takes on rough ground before it fails.

The mean first-passage time (MFPT) is the mean number of steps a metastable walker
completes before a failure (Byl and Tedrake's measure of robustness). Two estimates:

* ``monte_carlo`` (both engines): at each sigma, ``trials`` walks from the default
  start, trial i on the rough profile of seed ``seed + i`` with correlation length
  ``corr`` (reference_solver.terrain), until the walker fails or has completed
  ``max_steps`` steps (a censored trial). Every sigma uses the same seeds, so the
  grounds differ between sigmas only by their scale (common random numbers: the curve
  against sigma is not blurred by a new draw of grounds at each point). The estimate
  is the maximum-likelihood one of a constant per-step failure probability p, which
  counts censored trials for the steps they did: with S the steps completed over all
  trials and F the failures, MFPT = S / F (the plain mean when no trial is censored),
  and its interval comes from the exact (Clopper-Pearson) interval of p = F / (S + F)
  at ``mfpt_estimate.CONFIDENCE``, MFPT = (1 - p) / p. No failure gives a lower
  bound only (``ci_high`` infinite).
* ``markov`` (reference engine): the Markov chain of the step-to-step return map on
  random ground (vcrw_mj.studies.markov), with its eigenvalue estimate.

Files: ``FILE.trials.csv`` holds one row per trial, written as trials land (a study
killed at any moment, SIGKILL included, resumes from it); ``FILE`` holds one row per
(sigma, method) and is rewritten whole whenever a sigma's trials are complete;
``FILE.png``/``.pdf`` plot MFPT against sigma.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from reference_solver.errors import InputError
from reference_solver.params import Params
from reference_solver.terrain import DEFAULT_CORR, RoughSpec

from . import runner
from . import sweep_store as store
from .mfpt_estimate import FRICTION, TEXT, censored_mfpt, summary_columns, summary_row

METHODS = ("monte_carlo", "markov", "both")
#: Defaults of the command line.
DEFAULT_TRIALS = 200
DEFAULT_MAX_STEPS = 200
#: Trials per task: a reference task runs in one process; a MuJoCo task is one
#: run of its trials together on the task's threads (vcrw_mj.engine.trials).
BATCH = {"reference": 16, "mujoco": 8}

TRIAL_RESULTS = ("sigma", "corr", "seed", "max_steps", "steps", "status",
                 "failure_reason", "failure_t", "wall_time_s")


def trial_columns(model: str) -> list[str]:
    return store.study_columns(model, TRIAL_RESULTS)


# -- the plan ------------------------------------------------------------------------
@dataclass(frozen=True)
class Plan:
    model: str
    engine: str
    p: Params
    sigmas: tuple
    corr: float
    trials: int
    max_steps: int
    method: str
    seed: int = 0

    def spec(self, sigma: float, i: int) -> RoughSpec:
        return RoughSpec(float(sigma), self.corr, self.seed + i)

    def fixed(self) -> dict:
        """What every trial row of this study shares (a file with others is refused)."""
        return {**self.p.as_dict(self.model), "corr": self.corr,
                "max_steps": float(self.max_steps)}

    @property
    def monte_carlo(self) -> bool:
        return self.method in ("monte_carlo", "both")

    @property
    def markov(self) -> bool:
        return self.method in ("markov", "both")


def build_plan(model: str, engine: str, p: Params, sigmas, corr: float | None = None,
               trials: int = DEFAULT_TRIALS, max_steps: int = DEFAULT_MAX_STEPS,
               method: str = "monte_carlo", seed: int = 0,
               jobs: int | None = None) -> Plan:
    """The study, checked before any work (sizes, sigmas, method against engine)."""
    from .sweep import _count, _values
    runner.check_trial_model("vcrw mfpt", model)
    if method not in METHODS:
        raise InputError(f"unknown --method {method!r}; known: {', '.join(METHODS)}")
    if method != "monte_carlo" and engine != "reference":
        raise InputError("--method markov needs --engine reference: the chain is built "
                         "from the exact step-to-step return map")
    for name, v in (("--trials", trials), ("--max-steps", max_steps)):
        if not (isinstance(v, int) and v >= 1):
            raise InputError(f"{name} must be a positive integer, got {v!r}")
    if not (isinstance(seed, int) and seed >= 0):
        raise InputError(f"--seed must be a non-negative integer, got {seed!r}")
    corr = DEFAULT_CORR if corr is None else float(corr)
    n_sigma = _count(sigmas)
    cores = runner.cores_for("local", jobs)
    if method != "markov":
        runner.check_size(f"vcrw mfpt {model} ({engine})", n_sigma * trials * max_steps,
                          runner.SECONDS_PER_STEP[engine], cores, unit="steps at most",
                          planned=False)
    values = _values(sigmas, "--sigma")
    if len(set(values)) != len(values):
        raise InputError(f"--sigma {sigmas!r} repeats a value")
    for s in values:
        RoughSpec(s, corr, seed)       # a negative sigma, a bad corr: refused here
    if method != "monte_carlo" and min(values) <= 0:
        raise InputError("--sigma: the Markov chain needs rough ground (every sigma > 0)")
    plan = Plan(model, engine, p, tuple(sorted(values)), corr, trials, max_steps, method,
                seed)
    if plan.markov:
        from . import markov
        markov.check_size(plan, cores)
    return plan


# -- the work, as small picklable tasks -----------------------------------------------
def _reference_trials(model, params, terrains, max_steps, nthread):
    from reference_solver.trials import trials
    return trials(model, params, terrains, max_steps)


def _mujoco_trials(model, params, terrains, max_steps, nthread):
    from vcrw_mj.engine.trials import trials
    return trials(model, params, terrains, max_steps, nthread=nthread)


#: The engine calls behind the tasks (a stand-in put here reaches pool and Dask workers).
ENGINE_CALLS = {"reference": _reference_trials, "mujoco": _mujoco_trials}


@dataclass(frozen=True)
class TrialTask:
    model: str
    engine: str
    p: Params
    sigma: float
    corr: float
    seeds: tuple
    max_steps: int
    nthread: int = 1
    call: object = field(default=None, compare=False)


def trial_row(task: TrialTask, seed: int, run) -> dict:
    failed = run.failure is not None
    return {"model": task.model, "engine": task.engine, "friction": FRICTION,
            "sigma": task.sigma,
            "corr": task.corr, "seed": seed, "max_steps": task.max_steps,
            "steps": len(run.steps), "status": "failed" if failed else "censored",
            "failure_reason": run.failure.reason if failed else None,
            "failure_t": run.failure.t if failed else None,
            "wall_time_s": run.wall_time_s, **task.p.as_dict(task.model)}


def execute(task: TrialTask) -> dict:
    cpu0 = time.process_time()
    specs = [RoughSpec(task.sigma, task.corr, s) for s in task.seeds]
    runs = task.call(task.model, [task.p] * len(specs), specs, task.max_steps,
                     task.nthread)
    rows = [trial_row(task, s, r) for s, r in zip(task.seeds, runs)]
    return {"rows": rows, "cpu_s": time.process_time() - cpu0}


def make_tasks(plan: Plan, done: set, executor: str, jobs: int) -> list[TrialTask]:
    """Batches of the trials not in ``done`` (keys (sigma, seed)). MuJoCo's batches run
    in this process on ``jobs`` threads (local), one thread each on Dask."""
    threads = jobs if plan.engine == "mujoco" and executor == "local" else 1
    size = BATCH[plan.engine] * threads
    tasks = []
    for sigma in plan.sigmas:
        todo = [plan.seed + i for i in range(plan.trials) if (sigma, plan.seed + i) not in done]
        for i in range(0, len(todo), size):
            tasks.append(TrialTask(plan.model, plan.engine, plan.p, sigma, plan.corr,
                                   tuple(todo[i:i + size]), plan.max_steps, threads,
                                   ENGINE_CALLS[plan.engine]))
    return tasks


# -- outputs and the command -----------------------------------------------------------
@dataclass(frozen=True)
class Outputs:
    summary: str
    trials: str
    markov: str
    png: str
    pdf: str


def outputs(out: str) -> Outputs:
    stem = runner.stem(out)
    return Outputs(out, stem + ".trials.csv", stem + ".markov.csv", stem + ".png",
                   stem + ".pdf")


def _key(row) -> tuple:
    return (float(row["sigma"]), int(row["seed"]))


def monte_carlo_rows(plan: Plan, trial_rows: list[dict]) -> list[dict]:
    """Summary rows of the sigmas whose trials are all in ``trial_rows``."""
    out = []
    for sigma in plan.sigmas:
        mine = {int(r["seed"]): r for r in trial_rows if float(r["sigma"]) == sigma
                and plan.seed <= int(r["seed"]) < plan.seed + plan.trials}
        if len(mine) < plan.trials:
            continue
        rs = list(mine.values())
        est = censored_mfpt([int(r["steps"]) for r in rs],
                            [r["status"] == "failed" for r in rs])
        reasons: dict[str, int] = {}
        for r in rs:
            if r["failure_reason"]:
                reasons[r["failure_reason"]] = reasons.get(r["failure_reason"], 0) + 1
        detail = "failures: " + (", ".join(f"{k} {v}" for k, v in sorted(reasons.items()))
                                 or "none")
        out.append(summary_row(plan, sigma, "monte_carlo", est, detail))
    return out


@dataclass
class MfptResult:
    plan: Plan
    paths: Outputs
    rows: list            # the summary table
    trials_run: int       # trials run now (the rest was there from before)
    wall_s: float
    cpu_s: float


def _tables(plan: Plan, paths: Outputs):
    trials_t = store.Table(paths.trials, trial_columns(plan.model), text_cols=TEXT)
    summary_t = store.Table(paths.summary, summary_columns(plan.model), text_cols=TEXT)
    return trials_t, summary_t


def _check_file(table, rows, plan: Plan) -> None:
    try:
        store.check_compatible(rows, table.path, plan.model, plan.engine, plan.fixed())
    except store.StoreError as e:
        raise InputError(str(e)) from None


def run(plan: Plan, out: str, jobs: int | None = None, executor: str = "local",
        scheduler: str | None = None) -> MfptResult:
    """Run the study into ``out`` (see the module docstring), resuming what an earlier
    run of the same study left there."""
    from vcrw_mj.outputs.paths import check_writable

    paths = outputs(out)
    for path in (paths.summary, paths.trials, paths.markov, paths.png, paths.pdf):
        check_writable(path)
    trials_t, summary_t = _tables(plan, paths)
    try:
        existing = trials_t.read()
        summary_t.read()      # rewritten from the trials, but a file of another kind
    except store.StoreError as e:   # at --out is someone's: refused, as sweep does
        raise InputError(str(e)) from None
    _check_file(trials_t, existing, plan)
    chain = None
    if plan.markov:
        from . import markov
        chain = markov.Chain(plan, paths.markov)
        chain.check_file()
    done = {_key(r) for r in existing}
    tasks = make_tasks(plan, done, executor, runner.cores_for(executor, jobs)) \
        if plan.monte_carlo else []
    pool = runner.start(executor, jobs, scheduler)   # before any file is touched
    rows = list(existing)
    summary = monte_carlo_rows(plan, rows) if plan.monte_carlo else []
    # trials still to come per sigma: its summary row is written when none is left
    # (counted, not found by reading all rows after every task)
    left = {s: sum((s, plan.seed + i) not in done for i in range(plan.trials))
            for s in plan.sigmas}

    def write(res) -> int:
        complete = False
        for row in res["rows"]:
            key = _key(row)
            if key not in done:
                trials_t.append(row)
                done.add(key)
                rows.append(row)
                left[key[0]] -= 1
                complete = complete or left[key[0]] == 0
        if complete:                         # a sigma is complete: its row now
            summary[:] = monte_carlo_rows(plan, rows)
            _rewrite(summary_t, summary, chain)
        return len(res["rows"])

    todo = sum(len(t.seeds) for t in tasks)
    try:
        trials_t.open()
        _rewrite(summary_t, summary, chain)
        driven = runner.drive(pool, tasks, execute, write, total=todo, unit="trial",
                              desc=f"mfpt {plan.model} {plan.engine}")
    finally:
        trials_t.close()
    wall, cpu = driven.wall_s, driven.cpu_s
    if chain is not None:
        w, c = chain.run(executor, jobs, scheduler)
        wall, cpu = wall + w, cpu + c
    _rewrite(summary_t, summary, chain)
    from .mfpt_plot import plot_mfpt
    final = summary_t.read()
    plot_mfpt([final], [paths.png, paths.pdf], title=f"{plan.model}, {plan.engine}")
    return MfptResult(plan, paths, final, todo, wall, cpu)


def _rewrite(summary_t, mc_rows: list[dict], chain) -> None:
    rows = list(mc_rows) + ([] if chain is None else chain.summary_rows())
    rows.sort(key=lambda r: (r["sigma"], r["method"]))
    summary_t.rewrite(rows)
