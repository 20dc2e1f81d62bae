"""The MFPT from the step-to-step return map on random ground, as a Markov chain.

Byl and Tedrake's construction, on the exact solver. The state of the walker just
after a landing (reference_solver.trials.SectionState: both feet held, seen from the
rear foot, with the ground's height and slope under both feet and under any other
foot near the ground, tw4's trailing foot 4B) goes, through one step on new random
ground, to the next such state or to a failure. On rough ground whose correlation
length is short against a step (0.1 m against 0.23 m by default), the ground ahead
depends on the past only through the heights and slopes under the feet (the heights
above the mean slope: where the foot stands high, the ground ahead is likely lower),
so a step's outcome depends on the state alone and the states form a Markov chain
with one absorbing state, failure.

The chain is made finite in three parts, each its own tasks:

1. pilot: ``PILOT_TRIALS`` Monte Carlo walks from the default start (seeds
   ``PILOT_SEED`` + i, apart from the Monte Carlo trials') give the states the walker
   visits, the share of walks that fail before their first landing, and the states
   of their first landing;
2. the states are standardised and projected on their first ``COMPONENTS``
   principal directions, and cut into a grid of ``BINS`` cells of equal pilot counts,
   whose occupied cells are the bins;
3. transitions: from ``SAMPLES_PER_BIN`` pilot states of each bin (drawn with a seeded
   generator), one step each on new ground (the same sigma and corr, conditioned to
   pass through the ground under the state's feet, SectionState.feet and
   terrain.RoughSpec.conditioned), to a bin or to failure: the counts give the
   transition matrix Q among bins and the failure probability of each bin.

Then, with N the steps completed before failure: E[N | bin] = ((I - Q)^-1 1) - 1, and
from the default start MFPT = (1 - f0) pi1 . E[N | bin], f0 the pilot's share of walks
failing before their first landing and pi1 the bins of their first landings. The
eigenvalue method gives the metastable rate: with lambda the largest eigenvalue of Q,
a walker that has forgotten its start fails with probability 1 - lambda per step and
completes lambda / (1 - lambda) steps on average. The interval comes from
``BOOTSTRAP`` resamplings of each bin's transitions and of the pilot's start (its first
landings and early failures); it leaves out the pilot's own sampling of the states,
so it is narrower than the truth. Rows go to FILE.markov.csv as
tasks finish (resumable), the estimate to the summary with method "markov".
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field

import numpy as np

from reference_solver.errors import InputError
from reference_solver.params import Params
from reference_solver.terrain import RoughSpec

from . import runner
from . import sweep_store as store
from .mfpt_estimate import CONFIDENCE, Estimate, summary_row

#: Pilot walks per sigma, and their seeds' offset (apart from the Monte Carlo trials).
PILOT_TRIALS = 400
PILOT_SEED = 1_000_000
#: Principal directions binned, bins (a grid of BINS ** (1 / COMPONENTS) quantiles a
#: direction), transitions sampled per bin. Measured at sigma = 6 mm (VCRW2, 400
#: pilot walks, 6000 transitions, 1000 Monte Carlo trials at MFPT 16.2 steps): one
#: direction (it holds 76 % of the states' variance) gives 15.0-15.2 steps whatever the
#: number of bins, two (98 %) give 16.0-16.2 from 5 x 5 to 12 x 12 bins.
COMPONENTS = 2
BINS = 64
SAMPLES_PER_BIN = 100
#: Seeds of the transitions' grounds start here.
STEP_SEED = 2_000_000
#: Bootstrap resamplings for the interval.
BOOTSTRAP = 400
#: Pilot walks and transitions per task.
PILOT_BATCH, STEP_BATCH = 16, 50
#: Ground around a transition's feet [m]: behind the rear foot, ahead of the fore foot.
BEHIND, AHEAD = 1.0, 2.0

COLUMNS = ("model", "engine", "friction", "sigma", "corr", "kind", "seed", "bin", "sample", "source",
           "steps", "status", "failure_reason", "states")
TEXT = ("model", "engine", "friction", "kind", "status", "failure_reason", "states")


def _columns(model: str) -> list[str]:
    return [*COLUMNS, *store.param_names(model)]


# -- the work ------------------------------------------------------------------------
@dataclass(frozen=True)
class PilotTask:
    model: str
    p: Params
    sigma: float
    corr: float
    seeds: tuple
    max_steps: int


@dataclass(frozen=True)
class StepTask:
    model: str
    p: Params
    sigma: float
    corr: float
    items: tuple        # (bin, sample, source, seed, state as a list); source: the
    #                     state's index among the pilot's states of its sigma


def _row(task, **values) -> dict:
    return {"model": task.model, "engine": "reference", "friction": "no_slip",
            "sigma": task.sigma, "corr": task.corr, **{c: None for c in COLUMNS[5:]},
            **values,
            **task.p.as_dict(task.model)}


def execute(task) -> dict:
    from reference_solver.trials import trials
    cpu0 = time.process_time()
    rows = []
    if isinstance(task, PilotTask):
        sections: list = []
        specs = [RoughSpec(task.sigma, task.corr, s) for s in task.seeds]
        runs = trials(task.model, [task.p] * len(specs), specs, task.max_steps,
                      sections=sections)
        for seed, run, states in zip(task.seeds, runs, sections):
            states = states[:task.max_steps + 1]
            rows.append(_row(task, kind="pilot", seed=seed, steps=len(run.steps),
                             status="failed" if run.failure else "censored",
                             failure_reason=run.failure.reason if run.failure else None,
                             states=json.dumps([None if s is None else s.to_list()
                                                for s in states])))
    else:
        from reference_solver.trials import SectionState
        for b, sample, source, seed, vec in task.items:
            state = SectionState.from_list(vec)
            floor = RoughSpec(task.sigma, task.corr, seed).conditioned(
                -BEHIND, state.fore_x + AHEAD, state.feet())
            nxt, failure = _step(task, state, floor)
            rows.append(_row(task, kind="step", seed=seed, bin=b, sample=sample,
                             source=source,
                             status="failed" if failure else "next",
                             failure_reason=failure.reason if failure else None,
                             states=None if nxt is None else json.dumps(nxt.to_list())))
    return {"rows": rows, "cpu_s": time.process_time() - cpu0}


def _step(task: StepTask, state, floor):
    """reference_solver.trials.step_from, a numerical breakdown of the walk (singular
    constraints, say) being a failed transition of reason "numerical", as in the
    engine's walks, not the end of the study."""
    from reference_solver.records import Failure
    from reference_solver.trials import step_from
    try:
        return step_from(task.model, task.p, state, floor, task.sigma)
    except (FloatingPointError, np.linalg.LinAlgError, ZeroDivisionError) as e:
        return None, Failure("numerical", 0.0, 0, (), f"{type(e).__name__}: {e}")


# -- the chain ------------------------------------------------------------------------
@dataclass
class Bins:
    """The projection of states on their principal directions and the bin edges (a
    grid of quantiles of each direction); a cell of the grid that no pilot state falls
    in is merged with its nearest occupied neighbour, so the bins are the occupied
    cells, numbered in grid order, and every bin holds pilot states to start its
    transitions from."""

    mean: np.ndarray
    scale: np.ndarray
    axes: np.ndarray       # (COMPONENTS, n features)
    edges: list            # per component: inner edges
    remap: np.ndarray      # grid cell -> bin (the index of an occupied cell)

    @classmethod
    def from_features(cls, F: np.ndarray, bins: int, components: int) -> "Bins":
        mean = F.mean(axis=0)
        scale = F.std(axis=0)
        scale[scale == 0] = 1.0
        Z = (F - mean) / scale
        _, _, vt = np.linalg.svd(Z, full_matrices=False)
        axes = vt[:components]
        P = Z @ axes.T
        per = max(1, round(bins ** (1 / components)))
        edges = [np.quantile(P[:, c], np.linspace(0, 1, per + 1)[1:-1])
                 for c in range(components)]
        grid = cls(mean, scale, axes, edges, np.arange(per ** components))
        occupied = np.flatnonzero(np.bincount(grid.of(F), minlength=per ** components))
        cells = np.array(np.unravel_index(np.arange(per ** components),
                                          (per,) * components)).T
        near = np.abs(cells[:, None, :] - cells[occupied][None, :, :]).sum(axis=2)
        grid.remap = np.argmin(near, axis=1)
        return grid

    @property
    def count(self) -> int:
        """The number of bins (occupied cells; at most BINS)."""
        return int(self.remap.max()) + 1

    def of(self, F: np.ndarray) -> np.ndarray:
        """Bin index of each row of features F (states beyond the pilot's range go to
        the end bins)."""
        P = ((np.atleast_2d(F) - self.mean) / self.scale) @ self.axes.T
        idx = np.zeros(len(P), np.int64)
        for c, e in enumerate(self.edges):
            idx = idx * (len(e) + 1) + np.searchsorted(e, P[:, c])
        return self.remap[idx]


@dataclass
class ChainEstimate:
    mfpt: float            # from the default start [steps]
    low: float
    high: float
    metastable: float      # lambda / (1 - lambda) [steps]
    eigenvalue: float
    bins: int
    transitions: int
    failed: int            # transitions that ended in a failure
    reasons: dict = field(default_factory=dict)    # failure reason -> transitions


#: A bin's chance of failing at its next step below which it has none [-]: a row of
#: Q sums to one less its failures' share, which is at least one in its transitions.
_FAILS = 1e-9


def solve(Q: np.ndarray, f0: float, pi1: np.ndarray) -> tuple[float, float]:
    """(MFPT from the start, largest eigenvalue of Q) of a chain (see the docstring).
    Bins that the start cannot reach are left out. A reachable bin from which no
    failure can be reached (a bootstrap's draw of few transitions that never fail)
    keeps the walker for good: an infinite MFPT. I - Q is then singular, which
    numpy's solver may not see (it returns numbers of 1e16, of either sign)."""
    lam = float(np.max(np.abs(np.linalg.eigvals(Q)))) if len(Q) else 0.0
    reach = _closure(pi1 > 0, lambda r: (Q[r] > 0).any(axis=0))
    ends = _closure(1.0 - Q.sum(axis=1) > _FAILS, lambda e: (Q[:, e] > 0).any(axis=1))
    if (reach & ~ends).any():
        return math.inf, lam
    Qr = Q[np.ix_(reach, reach)]
    m = np.linalg.solve(np.eye(len(Qr)) - Qr, np.ones(len(Qr))) - 1.0
    return float((1 - f0) * pi1[reach] @ m), lam


def _closure(start: np.ndarray, step) -> np.ndarray:
    """The bins ``start`` grows to under ``step`` (the bins one transition from a set,
    forwards or backwards), until it grows no more."""
    have = start
    while True:
        more = have | step(have)
        if (more == have).all():
            return have
        have = more


def _interval(boots: list[float], confidence: float) -> tuple[float, float]:
    """The bootstrap's central ``confidence`` interval: quantiles between order
    statistics, or, where a draw is infinite (inf - inf in between), the order
    statistics themselves."""
    a = (1 - confidence) / 2
    how = ("linear", "linear") if np.isfinite(boots).all() else ("lower", "higher")
    return (float(np.quantile(boots, a, method=how[0])),
            float(np.quantile(boots, 1 - a, method=how[1])))


def estimate(pilot_rows: list[dict], step_rows: list[dict], model: str, p: Params,
             confidence: float, seed: int = 0, binned=None) -> ChainEstimate:
    """The chain's MFPT from complete pilot and transition rows of one sigma (``binned``:
    pilot_bins of the pilot rows, if the caller has it). The transitions are taken in
    (bin, sample) order, so the bootstrap's resamplings, and the interval, do not
    depend on the order the rows were written in (jobs, resumes)."""
    from reference_solver.trials import SectionState
    pb = binned or pilot_bins(pilot_rows, model, p)
    bins, firsts, f0 = pb.bins, pb.firsts, pb.early
    K = bins.count
    step_rows = sorted(step_rows, key=lambda r: (int(r["bin"]), int(r["sample"])))
    counts = np.zeros((K, K + 1))          # last column: failure
    outcomes: list[list[int]] = [[] for _ in range(K)]
    nxt = [r for r in step_rows if r["status"] == "next"]
    feats = np.array([SectionState.from_list(json.loads(r["states"])).features(model, p)
                      for r in nxt]) if nxt else np.zeros((0, 1))
    to = bins.of(feats) if nxt else np.zeros(0, np.int64)
    j = 0
    for r in step_rows:
        b = int(r["bin"])
        if r["status"] == "next":
            outcomes[b].append(int(to[j]))
            j += 1
        else:
            outcomes[b].append(K)
    for b, out in enumerate(outcomes):
        for o in out:
            counts[b, o] += 1

    def chain(c):
        tot = c.sum(axis=1, keepdims=True)
        tot[tot == 0] = 1
        return c[:, :K] / tot

    pi1 = np.bincount(firsts, minlength=K) / max(1, len(firsts))
    mfpt, lam = solve(chain(counts), f0, pi1)
    rng = np.random.default_rng(seed)
    boots = []
    n_pilot = len(firsts) + round(f0 * len(firsts) / max(1e-12, 1 - f0))
    for _ in range(BOOTSTRAP):
        c = np.zeros_like(counts)
        for b, out in enumerate(outcomes):
            if out:
                pick = rng.integers(0, len(out), len(out))
                np.add.at(c[b], np.asarray(out)[pick], 1)
        # the start too: the pilot's first landings and its early failures
        f0_b = rng.binomial(n_pilot, f0) / max(1, n_pilot)
        pi1_b = np.bincount(firsts[rng.integers(0, len(firsts), len(firsts))],
                            minlength=K) / max(1, len(firsts))
        boots.append(solve(chain(c), f0_b, pi1_b)[0])
    lo, hi = _interval(boots, confidence)
    reasons: dict[str, int] = {}
    for r in step_rows:
        if r["status"] != "next":
            reasons[r["failure_reason"]] = reasons.get(r["failure_reason"], 0) + 1
    return ChainEstimate(mfpt, lo, hi, lam / (1 - lam) if lam < 1 else math.inf, lam, K,
                         len(step_rows), int(counts[:, K].sum()), reasons)


@dataclass(frozen=True)
class PilotBins:
    """The pilot's bins: ``states`` every section state the pilot walks reached (seed
    order), ``which`` the bin of each, ``firsts`` the bins of the first landings,
    ``early`` the share of walks failing before a first landing."""
    bins: Bins
    firsts: np.ndarray
    early: float
    states: list
    which: np.ndarray


def pilot_bins(pilot_rows: list[dict], model: str, p: Params) -> PilotBins:
    from reference_solver.trials import SectionState
    states, firsts_at, early = [], [], 0
    for r in sorted(pilot_rows, key=lambda r: r["seed"]):
        walk = json.loads(r["states"])
        if not walk:
            early += 1
            continue
        if walk[0] is not None:
            firsts_at.append(len(states))
        states += [s for s in walk if s is not None]
    F = np.array([SectionState.from_list(s).features(model, p) for s in states])
    bins = Bins.from_features(F, BINS, COMPONENTS)
    which = bins.of(F)
    return PilotBins(bins, which[firsts_at], early / max(1, len(pilot_rows)), states,
                     which)


# -- as part of vcrw mfpt --------------------------------------------------------------
def check_size(plan, cores: int) -> None:
    steps = len(plan.sigmas) * (PILOT_TRIALS * plan.max_steps + BINS * SAMPLES_PER_BIN)
    runner.check_size(f"vcrw mfpt {plan.model} (markov)", steps,
                      runner.SECONDS_PER_STEP["reference"], cores, unit="steps at most",
                      planned=False)


@dataclass
class Chain:
    """The Markov chain part of an mfpt study: its table, tasks and summary rows."""

    plan: object
    path: str
    estimates: dict = field(default_factory=dict)    # sigma -> ChainEstimate

    def table(self):
        return store.Table(self.path, _columns(self.plan.model), text_cols=TEXT)

    def check_file(self) -> None:
        try:
            rows = self.table().read()
            store.check_compatible(rows, self.path, self.plan.model, "reference",
                                   {**self.plan.p.as_dict(self.plan.model),
                                    "corr": self.plan.corr})
        except store.StoreError as e:
            raise InputError(str(e)) from None

    def _pilot_tasks(self, rows) -> list:
        plan = self.plan
        done = {(r["sigma"], r["seed"]) for r in rows if r["kind"] == "pilot"}
        tasks = []
        for sigma in plan.sigmas:
            todo = [PILOT_SEED + i for i in range(PILOT_TRIALS)
                    if (sigma, PILOT_SEED + i) not in done]
            tasks += [PilotTask(plan.model, plan.p, sigma, plan.corr,
                                tuple(todo[i:i + PILOT_BATCH]), plan.max_steps)
                      for i in range(0, len(todo), PILOT_BATCH)]
        return tasks

    def _step_tasks(self, rows) -> list:
        """Transitions not yet in ``rows``, for each sigma whose pilot is complete."""
        plan = self.plan
        tasks = []
        for sigma in plan.sigmas:
            pilot = [r for r in rows if r["kind"] == "pilot" and r["sigma"] == sigma]
            if len(pilot) < PILOT_TRIALS:
                continue
            pb = pilot_bins(pilot, plan.model, plan.p)
            bins, states, which = pb.bins, pb.states, pb.which
            done = {(r["bin"], r["sample"]) for r in rows
                    if r["kind"] == "step" and r["sigma"] == sigma}
            rng = np.random.default_rng((PILOT_SEED, int(round(sigma * 1e9))))
            items = []
            for b in range(bins.count):
                members = np.flatnonzero(which == b)
                picks = rng.choice(members, SAMPLES_PER_BIN) if len(members) else []
                for k, m in enumerate(picks):
                    if (b, k) not in done:
                        seed = STEP_SEED + b * SAMPLES_PER_BIN + k
                        items.append((b, k, int(m), seed, states[int(m)]))
            tasks += [StepTask(plan.model, plan.p, sigma, plan.corr,
                               tuple(items[i:i + STEP_BATCH]))
                      for i in range(0, len(items), STEP_BATCH)]
        return tasks

    def run(self, executor: str, jobs, scheduler) -> tuple[float, float]:
        """Pilot, then transitions (resuming what the table holds); returns wall and
        CPU seconds."""
        table = self.table()
        rows = table.read()
        wall = cpu = 0.0
        for stage, make in (("pilot", self._pilot_tasks), ("steps", self._step_tasks)):
            tasks = make(rows)
            if not tasks:
                continue
            pool = runner.start(executor, jobs, scheduler)
            table.open()

            def write(res) -> int:
                for row in res["rows"]:
                    table.append(row)
                    rows.append(row)
                return len(res["rows"])

            try:
                total = sum(len(t.seeds) if isinstance(t, PilotTask) else len(t.items)
                            for t in tasks)
                d = runner.drive(pool, tasks, execute, write, total=total,
                                 unit="trial" if stage == "pilot" else "step",
                                 desc=f"markov {stage} {self.plan.model}")
            finally:
                table.close()
            wall, cpu = wall + d.wall_s, cpu + d.cpu_s
            rows = table.read()
        self._estimate(rows)
        return wall, cpu

    def _estimate(self, rows) -> None:
        """The estimate of each sigma, once its tasks have all run: a transition still
        missing then (or one of no bin) means the file does not match this chain."""
        for sigma in self.plan.sigmas:
            pilot = [r for r in rows if r["kind"] == "pilot" and r["sigma"] == sigma]
            steps = [r for r in rows if r["kind"] == "step" and r["sigma"] == sigma]
            if len(pilot) < PILOT_TRIALS:
                continue
            binned = pilot_bins(pilot, self.plan.model, self.plan.p)
            self._check_transitions(sigma, binned.bins.count, steps)
            self.estimates[sigma] = estimate(pilot, steps, self.plan.model, self.plan.p,
                                             CONFIDENCE, binned=binned)

    def _check_transitions(self, sigma: float, count: int, steps: list[dict]) -> None:
        want = {(b, k) for b in range(count) for k in range(SAMPLES_PER_BIN)}
        have = [(int(r["bin"]), int(r["sample"])) for r in steps]
        if set(have) == want and len(have) == len(want):
            return
        raise InputError(
            f"{self.path}: sigma {sigma:g} has {len(want & set(have))} of the chain's "
            f"{len(want)} transitions ({count} bins x {SAMPLES_PER_BIN}), "
            f"{len(set(have) - want)} of no bin and {len(have) - len(set(have))} "
            "repeated: it was not written by this version of the chain; remove it and "
            "run again")

    def summary_rows(self) -> list[dict]:
        out = []
        for sigma, e in sorted(self.estimates.items()):
            est = Estimate(e.mfpt, e.low, e.high, e.transitions, e.failed,
                           e.transitions - e.failed)
            out.append(summary_row(
                self.plan, sigma, "markov", est,
                f"{e.bins} bins, {e.transitions} transitions; largest eigenvalue "
                f"{e.eigenvalue:.6g}, metastable MFPT {e.metastable:.4g} steps; failures: "
                + (", ".join(f"{k} {v}" for k, v in sorted(e.reasons.items())) or "none")))
        return out
