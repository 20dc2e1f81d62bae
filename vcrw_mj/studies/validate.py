"""Cross-validation of the MuJoCo engine against the exact reference (``vcrw validate``).

Both engines walk the same walker with the same parameters; the table lists each
engine's step period T, step length S and speed V, their relative errors, and
pass/fail against a stated tolerance: TABLE_I_TOL at Table I (slope 0.1), GRID_TOL on a
grid of b and slopes. A point where one engine walks and the other does not fails and
says so; a point where neither walks passes as agreement and says that too.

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

MODELS = ("vcrw1", "vcrw2")
#: Relative tolerance on T, S and V at Table I, slope 0.1 rad.
TABLE_I_TOL = 0.01
#: Relative tolerance on T, S and V on every grid point.
GRID_TOL = 0.02
#: The grid: b [m] x slope [rad] (Table I otherwise).
GRID_B = (0.16, 0.20, 0.25, 0.30)
GRID_SLOPES = (0.06, 0.09, 0.10, 0.14, 0.20)
#: MuJoCo's walk before averaging [s]; the paper's 100 s (transients decay as the
#: largest Floquet multiplier, about 0.6 per step, so far less would do).
WARMUP_S = mj.GAIT_WARMUP_S
#: Friction coefficient both engines use here. The reference's gait assumes the feet
#: never slip (it only checks the ratio), so MuJoCo is compared at a friction high
#: enough not to slide; docs/contact_settings.md measures what mu = 2 costs.
VALIDATION_MU = 10.0


@dataclass
class Row:
    model: str
    p: Params
    tol: float
    ref: GaitResult
    mj: GaitResult

    def errors(self) -> dict[str, float] | None:
        if self.ref.failure is not None or self.mj.failure is not None:
            return None
        return {k: getattr(self.mj, a) / getattr(self.ref, a) - 1.0
                for k, a in (("T", "step_period"), ("S", "step_length"), ("V", "speed"))}

    @property
    def verdict(self) -> tuple[bool, str]:
        rw, mw = self.ref.failure is None, self.mj.failure is None
        if rw and mw:
            worst = max(abs(e) for e in self.errors().values())
            return worst <= self.tol, ("pass" if worst <= self.tol else "FAIL")
        if not rw and not mw:
            return True, (f"pass: no gait in either (reference {self.ref.failure.reason}, "
                          f"mujoco {self.mj.failure.reason})")
        who, other = ("reference", self.mj) if rw else ("mujoco", self.ref)
        return False, f"FAIL: only {who} walks (other: {other.failure.reason})"


def points(quick: bool = False) -> list[tuple[str, Params, float]]:
    """(model, params, tolerance) of the validation table."""
    out = []
    bs, slopes = ((0.16, 0.30), (0.10,)) if quick else (GRID_B, GRID_SLOPES)
    for model in MODELS:
        base = make_params(model).with_values(mu=VALIDATION_MU)
        out.append((model, base.with_values(slope=0.1), TABLE_I_TOL))
        for b in bs:
            for s in slopes:
                if b == base.b and s == 0.1:
                    continue
                out.append((model, base.with_values(b=b, slope=s), GRID_TOL))
    return out


def compare(pts, contact: ContactSettings | None = None, warmup: float = WARMUP_S,
            nthread: int | None = None) -> list[Row]:
    from reference_solver import engine as ref
    rows = []
    for model in MODELS:
        mine = [(p, tol) for m, p, tol in pts if m == model]
        if not mine:
            continue
        mjr = mj.gait_batch(model, [p for p, _ in mine], nthread=nthread, contact=contact,
                            warmup=warmup)
        for (p, tol), g in zip(mine, mjr):
            rows.append(Row(model, p, tol, ref.gait(model, p, "cycle"), g))
    return rows


def _num(x, fmt="{:.5f}"):
    return "-" if x is None else fmt.format(x)


def format_table(rows: list[Row], contact: ContactSettings) -> str:
    lines = [f"MuJoCo (contact settings {contact.version}, dt = {contact.timestep:g} s) "
             f"against the reference (limit cycle); mu = {VALIDATION_MU:g}",
             f"{'model':6} {'b':>5} {'slope':>6} {'T ref':>8} {'T mj':>8} {'err':>7} "
             f"{'S ref':>8} {'S mj':>8} {'err':>7} {'V ref':>8} {'V mj':>8} {'err':>7} "
             f"{'tol':>5}  verdict"]
    for r in rows:
        e = r.errors() or {}
        cells = []
        for k, a in (("T", "step_period"), ("S", "step_length"), ("V", "speed")):
            cells += [_num(getattr(r.ref, a)), _num(getattr(r.mj, a)),
                      _num(e.get(k), "{:+.2%}") if k in e else "-"]
        lines.append(f"{r.model:6} {r.p.b:5.2f} {r.p.slope:6.3f} " +
                     " ".join(f"{c:>8}" if i % 3 != 2 else f"{c:>7}" for i, c in enumerate(cells)) +
                     f" {r.tol:5.0%}  {r.verdict[1]}")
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
                          vcrw3_validate.format_rows(self.rows3),
                          terrain_validate.format_section(self.rows_terrain)])


def run(quick: bool = False) -> Report:
    """Every row of the validation table (``quick``: Table I and two b at slope 0.1)."""
    from . import terrain_validate        # hook: rough ground, both engines
    from . import vcrw3_validate          # hook: VCRW3's rows (T, S, V, SR; 3 %)
    wall = time.perf_counter()
    rows = compare(points(quick))
    wall = time.perf_counter() - wall
    return Report(rows, vcrw3_validate.rows(), DEFAULT, wall,
                  terrain_validate.section(quick))
