"""Cross-validation of the MuJoCo engine against the exact reference (``vcrw validate``).

Both engines walk the same walker with the same parameters under the same friction
law: Coulomb friction at the same mu, since MuJoCo's contact is Coulomb (the exact
model's no-slip reading would hold a foot that MuJoCo lets slide). Each row is one
point at one mu (MUS: the user default 2 and 10): Table I at slope 0.1, a grid of b
and slopes, OFF_GRID points where k, c, a, L0 (and b, slope) differ from Table I, and
the model family's rows (rw8, tw4) with their own tolerances (family_validate).

The verdict of a row compares the step period T, step length S, speed V and the
energy each impact takes (relative tolerance TABLE_I_TOL at Table I, GRID_TOL
elsewhere), and the largest Floquet multiplier (absolute FLOQUET_TOL; MuJoCo's from
its own return map, vcrw_mj.engine.floquet, for every walker of floquet.MODELS). T
and V are what the springs and dampers move most (about 0.53 % per % of k or c), the
impact's energy what the masses move (0.6 % per % of m); S moves by 0.02 % or less.
A point where one engine walks and the other does not fails and says so; a point where neither walks passes as agreement
and says that too. The other phase-level descriptors (double-support duration, peak
normal force, slide distance) are printed beside, MuJoCo against exact, for reading
where an error comes from; the soft contact defines them differently enough
(docs/contact_settings.md) that they are not part of the verdict.

The reference finds the limit cycle (method "cycle"); MuJoCo walks WARMUP_S from the
default start and averages the GAIT_STEPS steps after, as the paper did.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from reference_solver.params import Params, make_params
from reference_solver.records import GaitResult

from vcrw_mj import engine as mj
from vcrw_mj.engine.contact import DEFAULT, ContactSettings
from vcrw_mj.engine.floquet import MODELS as FLOQUET_MODELS

MODELS = ("vcrw1", "vcrw2")
#: Relative tolerance on T, S and V at Table I, slope 0.1 rad.
TABLE_I_TOL = 0.005
#: Relative tolerance on T, S and V on every other point.
GRID_TOL = 0.01
#: Absolute tolerance on the largest Floquet multiplier's modulus.
FLOQUET_TOL = 0.05
#: The grid: b [m] x slope [rad] (Table I otherwise).
GRID_B = (0.16, 0.20, 0.25, 0.30)
GRID_SLOPES = (0.06, 0.09, 0.10, 0.14, 0.20)
#: Off the grid: three points per walker where the springs, dampers, limb inertia and
#: natural length differ from Table I (all walk in both engines at both mu).
OFF_GRID = (
    dict(slope=0.11, k=260.0, c=12.0, b=0.27, a=0.13),
    dict(slope=0.12, k=160.0, c=8.0, L0=0.12, b=0.22),
    dict(slope=0.08, k=230.0, c=9.0, a=0.17, L0=0.09, b=0.24),
)
#: The friction law of both engines, and the coefficients compared.
FRICTION = "coulomb"
MUS = (2.0, 10.0)
#: MuJoCo's walk before averaging [s]; the paper's 100 s (transients decay as the
#: largest Floquet multiplier, about 0.6 per step, so far less would do).
WARMUP_S = mj.GAIT_WARMUP_S
#: The verdict's quantities: (name, GaitResult attribute).
QUANTITIES = (("T", "step_period"), ("S", "step_length"), ("V", "speed"))
#: The phase-level descriptors: (name, unit, scale for printing, value of a step).
PHASES = (
    ("DLS", "ms", 1e3, lambda s: s.dls_fraction * s.T),
    ("impact loss", "mJ", 1e3, lambda s: s.impact_energy_loss),
    ("peak Fn", "N", 1.0, lambda s: s.peak_normal_force),
    ("slide", "um", 1e6, lambda s: s.slide_distance),
)


@dataclass(frozen=True)
class Point:
    """One row's walker and parameters (mu included), and its tolerance on T, S, V."""

    model: str
    where: str          # "Table I", "grid" or "off-grid"
    p: Params
    tol: float


def points(quick: bool = False) -> list[Point]:
    """The rows of the validation table (``quick``: Table I and two b at slope 0.1,
    at mu = 2 only)."""
    out = []
    bs, slopes = ((0.16, 0.30), (0.10,)) if quick else (GRID_B, GRID_SLOPES)
    for model in MODELS:
        for mu in MUS[:1] if quick else MUS:
            base = make_params(model).with_values(mu=mu)
            out.append(Point(model, "Table I", base.with_values(slope=0.1), TABLE_I_TOL))
            out += [Point(model, "grid", base.with_values(b=b, slope=s), GRID_TOL)
                    for b in bs for s in slopes if not (b == base.b and s == 0.1)]
            if not quick:
                out += [Point(model, "off-grid", base.with_values(**v), GRID_TOL)
                        for v in OFF_GRID]
    if not quick:
        from . import family_validate       # hook: the model family's rows (rw8, tw4)
        out += [Point(model, "family", p, tol)
                for model, p, tol in family_validate.points(MUS[0])]
    return out


def _mean(steps, value) -> float | None:
    vals = [value(s) for s in steps]
    return None if not vals or any(v is None for v in vals) else sum(vals) / len(vals)


@dataclass
class Row:
    point: Point
    ref: GaitResult
    mj: GaitResult

    @property
    def walking(self) -> bool:
        return self.ref.failure is None and self.mj.failure is None

    def errors(self) -> dict[str, float] | None:
        """Relative errors of T, S, V and the impact's energy; absolute difference of
        |Floquet| max."""
        if not self.walking:
            return None
        e = {k: getattr(self.mj, a) / getattr(self.ref, a) - 1.0 for k, a in QUANTITIES}
        mj_e, ref_e = self.phases()["impact loss"]
        if mj_e is not None and ref_e:
            e["impact loss"] = mj_e / ref_e - 1.0
        if self.mj.floquet_max is not None and self.ref.floquet_max is not None:
            e["Floquet"] = self.mj.floquet_max - self.ref.floquet_max
        return e

    def phases(self) -> dict[str, tuple[float | None, float | None]]:
        """(MuJoCo, exact) of each phase-level descriptor, mean over the steps."""
        return {name: (_mean(self.mj.steps, value), _mean(self.ref.steps, value))
                for name, _, _, value in PHASES}

    @property
    def verdict(self) -> tuple[bool, str]:
        rw, mw = self.ref.failure is None, self.mj.failure is None
        if rw and mw:
            e = self.errors()
            bad = [k for k in [q for q, _ in QUANTITIES] + ["impact loss"]
                   if k in e and abs(e[k]) > self.point.tol]
            if "impact loss" not in e:
                bad.append("impact loss (not measured)")
            if "Floquet" not in e:
                if self.point.model in FLOQUET_MODELS:
                    bad.append("Floquet (not estimated)")
            elif abs(e["Floquet"]) > FLOQUET_TOL:
                bad.append("Floquet")
            return not bad, ("pass" if not bad else "FAIL: " + ", ".join(bad))
        if not rw and not mw:
            return True, (f"pass: no gait in either (reference {self.ref.failure.reason}, "
                          f"mujoco {self.mj.failure.reason})")
        who, other = ("reference", self.mj) if rw else ("mujoco", self.ref)
        return False, f"FAIL: only {who} walks (other: {other.failure.reason})"


def compare(pts: list[Point], contact: ContactSettings | None = None,
            warmup: float = WARMUP_S, nthread: int | None = None,
            friction: str = FRICTION, progress=None) -> list[Row]:
    """Both engines on every point; MuJoCo's gaits in batches on ``nthread`` threads.
    ``progress(n)`` is called as rows finish."""
    from reference_solver import engine as ref
    rows = []
    for model in dict.fromkeys(pt.model for pt in pts):
        mine = [pt for pt in pts if pt.model == model]
        mjr = mj.gait_batch(model, [pt.p for pt in mine], nthread=nthread, contact=contact,
                            warmup=warmup, multipliers=True)
        for pt, g in zip(mine, mjr):
            rows.append(Row(pt, ref.gait(model, pt.p, "cycle", friction=friction), g))
            if progress is not None:
                progress(1)
    return rows


def _b(pt: Point) -> str:
    """The row's b [m], or '-' for a walker without springs (rw8)."""
    return f"{pt.p.b:5.2f}" if "b" in pt.p.as_dict(pt.model) else f"{'-':>5}"


def _num(x, fmt="{:.5f}"):
    return "-" if x is None else fmt.format(x)


def format_table(rows: list[Row], contact: ContactSettings, friction: str = FRICTION) -> str:
    head = (f"MuJoCo (contact settings {contact.version}) against the exact model's limit "
            f"cycle; both with {friction} friction at the row's mu. Tolerances: T, S, V "
            f"and the energy per impact {TABLE_I_TOL:.1%} at Table I, {GRID_TOL:.0%} "
            f"elsewhere; |Floquet| max +-{FLOQUET_TOL:g}")
    cols = (f"{'model':6} {'where':9} {'b':>5} {'slope':>6} {'friction':>8} {'mu':>4} "
            + " ".join(f"{k + ' ref':>8} {k + ' mj':>8} {'err':>7}" for k, _ in QUANTITIES)
            + f" {'E err':>7} {'|F| ref':>7} {'|F| mj':>7} {'tol':>5}  verdict")
    lines = [head, cols]
    for r in rows:
        e = r.errors() or {}
        cells = []
        for k, a in QUANTITIES:
            cells += [f"{_num(getattr(r.ref, a)):>8}", f"{_num(getattr(r.mj, a)):>8}",
                      f"{_num(e.get(k), '{:+.2%}'):>7}"]
        pt = r.point
        lines.append(f"{pt.model:6} {pt.where:9} {_b(pt)} {pt.p.slope:6.3f} "
                     f"{friction:>8} {pt.p.mu:4g} " + " ".join(cells)
                     + f" {_num(e.get('impact loss'), '{:+.2%}'):>7}"
                     + f" {_num(r.ref.floquet_max, '{:.3f}'):>7}"
                     f" {_num(r.mj.floquet_max, '{:.3f}'):>7} {pt.tol:5.1%}  {r.verdict[1]}")
    return "\n".join(lines)


def format_phases(rows: list[Row]) -> str:
    """The phase-level descriptors, MuJoCo against exact (mean over the steps)."""
    lines = ["Phase-level descriptors, MuJoCo / exact (relative difference): "
             + ", ".join(f"{n} [{u}]" for n, u, _, _ in PHASES),
             f"{'model':6} {'where':9} {'b':>5} {'slope':>6} {'mu':>4} "
             + " ".join(f"{n:>26}" for n, _, _, _ in PHASES)]
    for r in rows:
        if not r.walking:
            continue
        cells = []
        for (name, _, scale, _), (m, x) in zip(PHASES, r.phases().values()):
            if m is None or x is None:
                cells.append(f"{'-':>26}")
                continue
            rel = f"({m / x - 1:+.1%})" if x else "(-)"
            cells.append(f"{m * scale:9.4g} / {x * scale:<9.4g}{rel:>7}")
        pt = r.point
        lines.append(f"{pt.model:6} {pt.where:9} {_b(pt)} {pt.p.slope:6.3f} "
                     f"{pt.p.mu:4g} " + " ".join(cells))
    return "\n".join(lines)


@dataclass
class Report:
    """The validation table: the passive rows and VCRW3's rows."""

    rows: list[Row]
    rows3: list
    contact: ContactSettings
    wall_s: float
    rows_terrain: list = field(default_factory=list)   # terrain_validate's rows

    @property
    def passed(self) -> bool:
        return (all(r.verdict[0] for r in self.rows) and all(r.passed for r in self.rows3)
                and all(r.passed for r in self.rows_terrain if r.checked))

    def text(self) -> str:
        from . import terrain_validate, vcrw3_validate
        n_ok = sum(r.verdict[0] for r in self.rows)
        return "\n".join([format_table(self.rows, self.contact),
                          f"{n_ok}/{len(self.rows)} rows pass ({self.wall_s:.0f} s wall)",
                          "", format_phases(self.rows), "",
                          vcrw3_validate.format_rows(self.rows3), "",
                          terrain_validate.format_section(self.rows_terrain)])


def run(quick: bool = False) -> Report:
    """Every row of the validation table (``quick``: Table I and two b at slope 0.1,
    mu = 2; two rough-ground profiles per walker), with a progress bar."""
    from vcrw_mj.outputs.progress import progress

    from . import terrain_validate        # hook: rough ground, both engines
    from . import vcrw3_validate          # hook: VCRW3's rows (T, S, V, SR; 3 %)
    wall = time.perf_counter()
    pts = points(quick)
    with progress(total=len(pts), desc="validate", unit="row") as pb:
        rows = compare(pts, progress=pb.update)
    rows3 = vcrw3_validate.rows()
    rows_terrain = terrain_validate.section(quick)
    return Report(rows, rows3, DEFAULT, time.perf_counter() - wall, rows_terrain)
