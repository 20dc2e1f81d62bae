"""Cross-validation on rough ground: both engines walk the same seeded profiles.

    python -m vcrw_mj.studies.terrain_validate        # the section of vcrw validate
    python -m vcrw_mj.studies.terrain_validate --dx    # the height field's resolution

Each row is one walker on one profile (``rough:sigma=S,corr=CORR,seed=N`` for
``SEEDS``), walked ``DURATION_S`` from the default start in both engines. It passes when
the outcome is the same (both still walking at the end, or the same failure reason at
the same step) and the first ``COMPARED_STEPS`` step periods (fewer if the walk ends
sooner) agree within ``PERIOD_TOL``. The rows at ``SIGMA`` (where the walks last) are
checked; those at ``SIGMA_FAILING`` (where most end early) are shown beside them with
their outcome agreement: there a step that crawls over the top before a stall takes
up to twice as long as the others, and its period, an ill-conditioned function of the
energy left, magnifies the engines' 0.6 % difference to several percent (and a stall
within a few degrees of the vertical can go either way), so no tolerance is claimed.

``--dx`` measures what the height field's resolution does: MuJoCo on the same
profiles with the field sampled every 1, 2 (the default) and 4 mm, against 1 mm.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass

import numpy as np

from reference_solver.params import Params, make_params
from reference_solver.records import Run
from reference_solver.terrain import RoughSpec

MODELS = ("vcrw1", "vcrw2")
#: The profiles: ten seeds at a sigma where most walks last and some end early.
SEEDS = tuple(range(10))
SIGMA, CORR = 0.003, 0.1
SIGMA_FAILING = 0.006
#: Friction coefficient of both engines: the exact model holds its feet (no slip; its
#: Coulomb friction is flat-ground only, so these rows cannot use the flat rows'
#: Coulomb reading), and at mu = 10 MuJoCo's feet do not slide either.
MU = 10.0
#: Walk length [s], steps compared and the tolerance on each step's period.
DURATION_S = 20.0
COMPARED_STEPS = 10
PERIOD_TOL = 0.02
#: Height-field spacings compared by --dx [m] (the first is the finest, the reference).
DX_LEVELS = (1e-3, 2e-3, 4e-3)


def outcome(run: Run) -> str:
    """``walking`` or ``REASON at step N``."""
    if run.failure is None:
        return "walking"
    return f"{run.failure.reason} at step {run.failure.step}"


def period_error(a: Run, b: Run, n: int = COMPARED_STEPS) -> float | None:
    """Largest relative difference of b's step periods from a's over the first n
    steps both have (None: no step in common)."""
    k = min(n, len(a.steps), len(b.steps))
    if k == 0:
        return None
    Ta = np.array([s.T for s in a.steps[:k]])
    Tb = np.array([s.T for s in b.steps[:k]])
    return float(np.max(np.abs(Tb / Ta - 1)))


@dataclass
class Row:
    model: str
    p: Params
    spec: RoughSpec
    ref: Run
    mj: Run
    checked: bool = True       # False: shown with its outcome, no verdict

    @property
    def error(self) -> float | None:
        return period_error(self.ref, self.mj)

    @property
    def passed(self) -> bool:
        e = self.error
        return outcome(self.ref) == outcome(self.mj) and (e is None or e <= PERIOD_TOL)


def rows(models=MODELS, seeds=SEEDS, sigma: float = SIGMA, corr: float = CORR,
         duration: float = DURATION_S, checked: bool = True) -> list[Row]:
    from reference_solver import engine as ref
    from vcrw_mj import engine as mj
    out = []
    for model in models:
        p = make_params(model).with_values(mu=MU)
        for seed in seeds:
            spec = RoughSpec(sigma, corr, seed)
            out.append(Row(model, p, spec, ref.simulate(model, p, duration, terrain=spec),
                           mj.simulate(model, p, duration, terrain=spec), checked))
    return out


def format_rows(rs: list[Row]) -> str:
    lines = [f"On rough ground (sigma = {SIGMA * 1e3:g} mm, corr = {CORR:g} m, "
             f"{DURATION_S:g} s, mu = {MU:g}): same outcome, and step periods within "
             f"{PERIOD_TOL:.0%} over the first {COMPARED_STEPS} steps",
             f"{'model':6} {'seed':>4} {'reference':>24} {'mujoco':>24} {'T err':>7}  "
             "verdict"]
    for r in rs:
        e = r.error
        lines.append(f"{r.model:6} {r.spec.seed:4d} {outcome(r.ref):>24} "
                     f"{outcome(r.mj):>24} {'-' if e is None else f'{e:.2%}':>7}  "
                     f"{'pass' if r.passed else 'FAIL'}")
    lines.append(f"{sum(r.passed for r in rs)}/{len(rs)} rough-ground rows pass")
    return "\n".join(lines)


def format_section(rs: list[Row]) -> str:
    """The checked rows and the outcomes at SIGMA_FAILING, as vcrw validate prints them."""
    checked = [r for r in rs if r.checked]
    shown = [r for r in rs if not r.checked]
    lines = [format_rows(checked)]
    if shown:
        same = sum(outcome(r.ref) == outcome(r.mj) for r in shown)
        lines.append(f"At sigma = {SIGMA_FAILING * 1e3:g} mm (not checked, see "
                     f"vcrw_mj.studies.terrain_validate): same outcome in {same}/"
                     f"{len(shown)} walks; " + ", ".join(
                         f"{r.model} seed {r.spec.seed}: {outcome(r.ref)} / {outcome(r.mj)}"
                         for r in shown if outcome(r.ref) != outcome(r.mj)))
    return "\n".join(lines)


def section(quick: bool = False) -> list[Row]:
    """The rows of vcrw validate (quick: two seeds, 10 s, the checked sigma only)."""
    if quick:
        return rows(seeds=SEEDS[:2], duration=10.0)
    return rows() + rows(sigma=SIGMA_FAILING, checked=False)


def resolution(models=MODELS, seeds=SEEDS, sigma: float = SIGMA, corr: float = CORR,
               duration: float = DURATION_S, levels=DX_LEVELS) -> list[dict]:
    """MuJoCo on the same profiles at each height-field spacing: the outcome and the
    period error against the finest field."""
    from vcrw_mj.engine import runs as mj
    from vcrw_mj.engine.contact import DEFAULT
    out = []
    for model in models:
        p = make_params(model).with_values(mu=MU)
        for seed in seeds:
            spec = RoughSpec(sigma, corr, seed)
            walks = {dx: mj.simulate(model, p, duration, DEFAULT.with_values(hfield_dx=dx),
                                     terrain=spec) for dx in levels}
            finest = walks[levels[0]]
            for dx in levels:
                out.append({"model": model, "seed": seed, "dx": dx,
                            "outcome": outcome(walks[dx]),
                            "same_outcome": outcome(walks[dx]) == outcome(finest),
                            "period_error": period_error(finest, walks[dx])})
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vcrw_mj.studies.terrain_validate",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--dx", action="store_true",
                        help="the height field's resolution study instead of the section")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    if args.dx:
        res = resolution()
        print(f"{'model':6} {'seed':>4} {'dx [mm]':>7} {'outcome':>24} {'T err vs 1 mm':>14}")
        for r in res:
            e = r["period_error"]
            print(f"{r['model']:6} {r['seed']:4d} {r['dx'] * 1e3:7g} {r['outcome']:>24} "
                  f"{'-' if e is None else f'{e:.3%}':>14}")
        for dx in DX_LEVELS[1:]:
            mine = [r for r in res if r["dx"] == dx]
            errs = [r["period_error"] for r in mine if r["period_error"] is not None]
            print(f"dx = {dx * 1e3:g} mm: same outcome as 1 mm in "
                  f"{sum(r['same_outcome'] for r in mine)}/{len(mine)} walks, largest "
                  f"period difference {max(errs):.3%}" if errs else "")
        print(f"({time.perf_counter() - t0:.0f} s)")
        return 0
    rs = section()
    print(format_section(rs))
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0 if all(r.passed for r in rs if r.checked) else 1


if __name__ == "__main__":
    sys.exit(main())
