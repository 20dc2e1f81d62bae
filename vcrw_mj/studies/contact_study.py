"""The measurements behind docs/contact_settings.md: MuJoCo's error against its cost
over contact settings (the fidelity-speed front) and as the timestep and the contact
time constant go to zero (convergence), against the exact model under the same
friction law (Coulomb) at the same mu.

    python -m vcrw_mj.studies.contact_study front --out DIR        # 7 min on a free machine
    python -m vcrw_mj.studies.contact_study convergence --out DIR  # about 10 min
    python -m vcrw_mj.studies.contact_study attribution --out DIR  # about 2 min

Each writes a Markdown table (``front.md``, ``convergence.md``, ``attribution.md``)
into DIR, the first two with a plot (PNG), and shows a progress bar on a terminal
while it runs. The cost of a setting is counted, not timed: MuJoCo steps per simulated
second (a deterministic number) and force evaluations per simulated second (RK4
takes four per step); the CPU time per simulated second is measured beside it, with
the walking steps per core-second it makes (the measure of the throughput benchmark,
benchmarks/bench_throughput.py), and the exact solver's for its 100 s walk in the same
run, as the reference line. The front says of every setting whether it keeps within
``vcrw validate``'s tolerances on its rows.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reference_solver.geometry import default_start
from reference_solver.params import Params, make_params

from vcrw_mj.engine import runs
from vcrw_mj.engine import model as vm
from vcrw_mj.engine.contact import CONTACT_V1, CONTACT_V2, DEFAULT, ContactSettings
from vcrw_mj.engine.events import Tracker, impact_window
from vcrw_mj.engine.rollout import initial_state, run_many
from vcrw_mj.outputs.progress import progress

from .validate import FRICTION, GRID_TOL, MODELS, OFF_GRID, TABLE_I_TOL

#: MuJoCo's walk before the 20 averaged steps [s]: with the largest Floquet multiplier
#: near 0.6 per step the start has decayed below 1e-9 by then.
WARMUP_S = 20.0
#: Force evaluations per step of each integrator.
STAGES = {"rk4": 4, "euler": 1, "implicitfast": 1, "implicit": 1}
#: Rounds of the front, each setting's CPU time the least of its rounds (its errors and
#: step counts do not change): a shared VM's speed drifts by a factor up to 2 within
#: minutes (2026-12-17: one run of the front took 7.6 min, the next 3.6 min).
ROUNDS = 2
#: The aim set for MuJoCo at its validated default: walking steps per core-second.
THROUGHPUT_AIM = 500.0
#: The uniform settings of the front: integrator x timestep, time constant two steps,
#: critically damped (mj-contact-2's family).
UNIFORM = [(integ, dt) for integ in ("rk4", "implicitfast", "euler")
           for dt in (2e-3, 1e-3, 5e-4, 2.5e-4)]
#: The event-aware settings of the front (the default's contact otherwise): finest
#: step, coarsest step, event_hold.
EVENT_AWARE = [(dt, top, hold) for dt in (5e-4, 2.5e-4, 1.25e-4) for top in (1e-3, 2e-3, 4e-3)
               for hold in (4e-3, 8e-3)]
#: First-order integrators stepped event-aware (the default otherwise): coarsest step.
EVENT_AWARE_FIRST_ORDER = [(integ, top) for integ in ("euler", "implicitfast")
                           for top in (1e-3, 2e-3)]
#: Convergence: uniform RK4 steps, time constant two steps, both damping ratios.
LEVELS = (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5)
DAMPRATIOS = (1.0, 2.0)


def rows(mu: float) -> list[tuple[str, str, Params]]:
    """(model, where, params) of the front: Table I and the off-grid points."""
    out = []
    for model in MODELS:
        base = make_params(model).with_values(mu=mu)
        out.append((model, "Table I", base))
        out += [(model, "off-grid", base.with_values(**v)) for v in OFF_GRID]
    return out


@dataclass
class Measure:
    """One setting on the rows: relative errors of T and V, and the cost."""

    contact: ContactSettings
    errors: list[tuple[str, str, float, float]]     # model, where, T error, V error
    steps_per_s: float          # MuJoCo steps per simulated second
    cpu_ms_per_s: float         # CPU time per simulated second [ms]
    walking_per_core_s: float   # walking steps per core-second [1/s]

    @property
    def evaluations_per_s(self) -> float:
        return self.steps_per_s * STAGES[self.contact.integrator]

    def worst(self, where: str) -> float:
        vals = [max(abs(t), abs(v)) for _, w, t, v in self.errors if w == where]
        return max(vals) if vals else float("nan")

    @property
    def within_validation(self) -> bool:
        """Whether every row keeps within vcrw validate's tolerance on T and V (a
        failed walk, a NaN error, does not)."""
        return bool(self.worst("Table I") <= TABLE_I_TOL
                    and self.worst("off-grid") <= GRID_TOL)


def _walk(model: str, p: Params, c: ContactSettings, warmup: float):
    """MuJoCo's gait at p, its number of MuJoCo steps, its CPU time [s], the
    simulated time [s] and the walking steps it took."""
    m = vm.build(model, p, c, physics=True)
    tracker = Tracker(p, keep_events=False, impact_window=impact_window(c))
    count = [0]

    def consume(b) -> bool:
        count[0] += len(b.t)
        return (tracker.feed(b)
                or sum(s.t0 >= warmup for s in tracker.steps) >= runs.GAIT_STEPS)

    cpu = time.process_time()
    run_many(model, [m], [p], [initial_state(model, m, *default_start(model, p))],
             [consume], t_max=warmup + 30.0, contact=c, nthread=1)
    cpu = time.process_time() - cpu
    g = runs.gait_result(model, p, tracker, c, warmup, runs.GAIT_STEPS, cpu)
    return g, count[0], cpu, tracker.t_end, len(tracker.steps)


def measure(c: ContactSettings, pts, refs: dict, warmup: float = WARMUP_S) -> Measure:
    errors, steps, cpu, sim, walking = [], 0, 0.0, 0.0, 0
    for model, where, p in pts:
        g, n, secs, t_end, taken = _walk(model, p, c, warmup)
        steps, cpu, sim, walking = steps + n, cpu + secs, sim + t_end, walking + taken
        r = refs[(model, p)]
        if g.failure is None and r.failure is None:
            errors.append((model, where, g.step_period / r.step_period - 1,
                           g.speed / r.speed - 1))
        else:
            errors.append((model, where, float("nan"), float("nan")))
    return Measure(c, errors, steps / sim, cpu / sim * 1e3, walking / cpu)


def references(pts, friction: str = FRICTION) -> dict:
    from reference_solver import engine as ref
    return {(model, p): ref.gait(model, p, "cycle", friction=friction)
            for model, _, p in pts}


def reference_cost(friction: str = FRICTION) -> tuple[float, float]:
    """The exact solver's 100 s walk (VCRW2, Table I, mu = 2, from the default start,
    the friction law of ``gait --method simulate``), after a warm-up walk: its CPU time
    per simulated second [ms] and its walking steps per core-second."""
    from reference_solver.dynamics import build_system
    from reference_solver.engine import options
    from reference_solver.hybrid import walk
    p = make_params("vcrw2")
    system, (q, qd) = build_system("vcrw2", p), default_start("vcrw2", p)
    opts = options(None, friction, cycle=False)
    run = lambda: walk(system, p, q, qd, contacts=[(0, 0.0)], lead=0,  # noqa: E731
                       t_end=100.0, opts=opts)
    run()
    cpu = time.process_time()
    r = run()
    cpu = time.process_time() - cpu
    return cpu / 100.0 * 1e3, len(r.steps) / cpu


def front_settings() -> list[tuple[str, ContactSettings]]:
    out = [("mj-contact-1", CONTACT_V1), ("mj-contact-2", CONTACT_V2)]
    for integ, dt in UNIFORM:
        out.append((f"uniform {integ}", CONTACT_V2.with_values(
            integrator=integ, timestep=dt, timeconst=2 * dt)))
    for dt, top, hold in EVENT_AWARE:
        out.append(("event-aware rk4", DEFAULT.with_values(
            timestep=dt, timeconst=2 * dt, timestep_max=top, event_hold=hold)))
    for integ, top in EVENT_AWARE_FIRST_ORDER:
        out.append((f"event-aware {integ}", DEFAULT.with_values(
            integrator=integ, timestep_max=top)))
    out.append(("default", DEFAULT))
    return out


def front(out: Path, mu: float = 2.0) -> str:
    pts = rows(mu)
    refs = references(pts)
    ref_ms, ref_walking = min(reference_cost() for _ in range(ROUNDS))
    _walk("vcrw2", make_params("vcrw2"), DEFAULT, 1.0)     # compiled code loaded first
    settings = front_settings()
    best: list[Measure | None] = [None] * len(settings)
    with progress(total=ROUNDS * len(settings), desc="front", unit="setting") as pb:
        for _ in range(ROUNDS):
            for i, (_, c) in enumerate(settings):
                r = measure(c, pts, refs)
                if best[i] is None or r.cpu_ms_per_s < best[i].cpu_ms_per_s:
                    best[i] = r
                pb.update()
    results = [(label, r) for (label, _), r in zip(settings, best)]
    lines = [f"MuJoCo against the exact model ({FRICTION} friction, mu = {mu:g}); worst "
             f"|error| of T and V. Exact solver's 100 s walk: {ref_ms:.2f} ms CPU per "
             f"simulated second, {ref_walking:.0f} walking steps per core-second. "
             f"Within validation: Table I within {TABLE_I_TOL:.1%} and off-grid within "
             f"{GRID_TOL:.0%} (vcrw validate's tolerances).", "",
             "| family | settings | steps / s | evaluations / s | CPU ms / s | "
             "walking steps / core-s | Table I | off-grid | within validation |",
             "|---|---|---|---|---|---|---|---|---|"]
    for label, r in results:
        lines.append(f"| {label} | {r.contact.version} | {r.steps_per_s:.0f} | "
                     f"{r.evaluations_per_s:.0f} | {r.cpu_ms_per_s:.1f} | "
                     f"{r.walking_per_core_s:.0f} | "
                     f"{r.worst('Table I'):.2%} | {r.worst('off-grid'):.2%} | "
                     f"{'yes' if r.within_validation else 'no'} |")
    passing = [r.walking_per_core_s for _, r in results if r.within_validation]
    lines += ["", f"Fastest setting within validation: {max(passing):.0f} walking steps "
              f"per core-second ({max(passing) / ref_walking:.2f} of the exact solver's; "
              f"the aim is {THROUGHPUT_AIM:.0f})." if passing
              else "No setting keeps within validation."]
    text = "\n".join(lines)
    (out / "front.md").write_text(text + "\n")
    points = [(label, r.contact.version, r.walking_per_core_s, r.worst("Table I"),
               r.worst("off-grid"), r.cpu_ms_per_s, r.within_validation)
              for label, r in results]
    (out / "front.json").write_text(json.dumps(
        {"exact_ms_per_s": ref_ms, "exact_walking_per_core_s": ref_walking,
         "points": points}))
    plot_front(points, ref_walking, out / "front.png")
    return text


def plot_front(points, ref_walking: float, path: Path) -> None:
    """The front from (family, version, walking steps per core-second, Table I error,
    off-grid error, ...): the points of front.json."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(10, 4.8))
    styles = {"uniform rk4": ("o-", "C0"), "uniform implicitfast": ("s-", "C2"),
              "uniform euler": ("^-", "C4"), "event-aware rk4": ("D", "C3"),
              "event-aware euler": ("v", "C5"), "event-aware implicitfast": ("P", "C6")}
    for family, (style, color) in styles.items():
        pts = sorted((x, y, z) for label, _, x, y, z, *_ in points if label == family)
        if pts:
            x, y, z = np.array(pts).T
            ax.plot(x, y, style, color=color, label=f"{family}: Table I", ms=5)
            ax.plot(x, z, style[0], color=color, mfc="none", ms=5,
                    label=f"{family}: off-grid")
    for label, version, x, y, *_ in points:
        if label == "default":
            ax.plot(x, y, "k*", ms=13)
            ax.annotate(f"{version} (default)", (x, y), textcoords="offset points",
                        xytext=(6, -12), fontsize=8)
    ax.axvline(ref_walking, color="grey", ls="--", lw=1, label="exact solver's 100 s walk")
    ax.axvline(THROUGHPUT_AIM, color="k", ls=":", lw=1, label=f"the aim ({THROUGHPUT_AIM:.0f})")
    ax.axhline(TABLE_I_TOL, color="C1", ls="-.", lw=1, label="tolerance at Table I")
    ax.axhline(GRID_TOL, color="C1", ls=":", lw=1, label="tolerance off the grid")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("walking steps per core-second (one thread)")
    ax.set_ylabel("worst |error| of T, V against the exact model")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def convergence(out: Path, mus=(2.0, 10.0)) -> str:
    pts = [(model, "Table I", make_params(model).with_values(mu=mu))
           for mu in mus for model in MODELS]
    refs = references(pts)
    table = {}
    levels = [(dr, dt) for dr in DAMPRATIOS for dt in LEVELS]
    for dr, dt in progress(levels, desc="convergence", unit="level"):
        c = CONTACT_V2.with_values(timestep=dt, timeconst=2 * dt, dampratio=dr)
        table[(dr, dt)] = measure(c, pts, refs).errors
    lines = [f"MuJoCo (uniform RK4, time constant two steps) against the exact model's "
             f"limit cycle ({FRICTION} friction), Table I: relative error of T", "",
             "| dampratio | timestep [ms] | " + " | ".join(
                 f"{m} mu = {p.mu:g}" for m, _, p in pts) + " |",
             "|---|---|" + "---|" * len(pts)]
    for (dr, dt), errs in table.items():
        lines.append(f"| {dr:g} | {dt * 1e3:g} | "
                     + " | ".join(f"{e[2]:+.3%}" for e in errs) + " |")
    lines.append("")
    lines.append("First-order extrapolation to zero from the two finest levels "
                 "(2 e(h) - e(2h)):")
    for dr in DAMPRATIOS:
        fine, coarse = table[(dr, LEVELS[-1])], table[(dr, LEVELS[-2])]
        lines.append(f"- dampratio {dr:g}: " + ", ".join(
            f"{m} mu = {p.mu:g} {2 * a[2] - b[2]:+.3%}"
            for (m, _, p), a, b in zip(pts, fine, coarse)))
    text = "\n".join(lines)
    (out / "convergence.md").write_text(text + "\n")
    _plot_convergence(table, pts, out / "convergence.png")
    return text


def _plot_convergence(table, pts, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for dr, style in zip(DAMPRATIOS, ("o--", "s-")):
        for i, (model, _, p) in enumerate(pts):
            err = [abs(table[(dr, dt)][i][2]) for dt in LEVELS]
            ax.plot(np.array(LEVELS) * 1e3, err, style, ms=4,
                    label=f"dampratio {dr:g}, {model}, mu = {p.mu:g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("timestep [ms] (contact time constant: two timesteps)")
    ax.set_ylabel("|error of T| against the exact model")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def attribution(out: Path, mu: float = 2.0) -> str:
    """The default's error at Table I taken apart by changing one thing at a time."""
    uniform = DEFAULT.with_values(timestep_max=DEFAULT.timestep)
    critical = uniform.with_values(dampratio=1.0)
    steps = [
        ("the default", DEFAULT, mu),
        ("uniform steps at its finest step (no coarse steps)", uniform, mu),
        ("the same, critically damped impacts (dampratio 1)", critical, mu),
        ("uniform, foot radius 0.1 mm", uniform.with_values(foot_radius=1e-4), mu),
        ("uniform, mu = 100 (the slide near lift-off gone)", uniform, 100.0),
    ]
    pts = {m: [(model, "Table I", make_params(model).with_values(mu=m))
               for model in MODELS] for m in {s[2] for s in steps}}
    refs = {m: references(p) for m, p in pts.items()}
    lines = [f"The default's error on T at Table I ({FRICTION} friction), one change at a "
             "time", "", "| settings | " + " | ".join(MODELS) + " |",
             "|---|" + "---|" * len(MODELS)]
    for label, c, m in progress(steps, desc="attribution", unit="setting"):
        errs = measure(c, pts[m], refs[m]).errors
        lines.append(f"| {label} (mu = {m:g}) | "
                     + " | ".join(f"{e[2]:+.3%}" for e in errs) + " |")
    text = "\n".join(lines)
    (out / "attribution.md").write_text(text + "\n")
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vcrw_mj.studies.contact_study",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("study", choices=("front", "convergence", "attribution"))
    ap.add_argument("--out", default=".", help="folder for the table and the plot")
    ap.add_argument("--mu", type=float, default=2.0, help="friction coefficient (front)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    run = {"front": lambda: front(out, args.mu), "convergence": lambda: convergence(out),
           "attribution": lambda: attribution(out, args.mu)}[args.study]
    print(run())
    return 0


if __name__ == "__main__":
    sys.exit(main())
