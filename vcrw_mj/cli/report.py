"""Short readable tables for the terminal (the non-JSON output of the CLI)."""
from __future__ import annotations

from reference_solver.records import DropResult, GaitResult, Run


def _fmt(v, unit="", digits=5):
    return "-" if v is None else f"{v:.{digits}g}{(' ' + unit) if unit else ''}"


def gait_table(r: GaitResult) -> str:
    lines = [f"{r.model} on slope {r.params.get('slope'):g} rad, engine {r.engine}, "
             f"method {r.method}: {r.status}"]
    if r.failure is not None:
        f = r.failure
        lines.append(f"  failure: {f.reason} at t = {f.t:.4g} s, step {f.step}"
                     f"{' (' + f.detail + ')' if f.detail else ''}")
    if r.steps:
        lines += [f"  period        {r.period} step(s)",
                  f"  step period   {_fmt(r.step_period, 's')}",
                  f"  step length   {_fmt(r.step_length, 'm')}",
                  f"  speed         {_fmt(r.speed, 'm/s')}",
                  f"  DLS fraction  {_fmt(sum(s.dls_fraction * s.T for s in r.steps) / sum(s.T for s in r.steps))}"]
    if r.multipliers is not None:
        lines.append(f"  |Floquet| max {_fmt(r.floquet_max)} "
                     f"({'stable' if r.floquet_max < 1 else 'unstable'})")
    if r.sr is not None:
        lines.append(f"  SR            {_fmt(r.sr)}")
    for n in r.notes:
        lines.append(f"  note: {n}")
    lines.append(f"  wall time     {r.wall_time_s:.3g} s")
    return "\n".join(lines)


def run_table(run: Run) -> str:
    lines = [f"{run.model}, engine {run.engine}: {len(run.steps)} steps in "
             f"{run.duration:.4g} s simulated ({run.wall_time_s:.3g} s wall)"]
    if run.steps:
        last = run.steps[-1]
        lines.append(f"  last step: T = {last.T:.5g} s, S = {last.S:.5g} m, V = {last.V:.5g} m/s")
    if run.failure is not None:
        f = run.failure
        lines.append(f"  failure: {f.reason} at t = {f.t:.4g} s, step {f.step}"
                     f"{' (' + f.detail + ')' if f.detail else ''}")
    return "\n".join(lines)


def drop_table(r: DropResult) -> str:
    lines = [f"{r.model} dropped from {r.height:g} m (spin {r.spin:g} rad/s), engine "
             f"{r.engine}: foot {r.landing_foot} lands at t = {r.t_impact:.4g} s, "
             f"{r.impact_speed:.4g} m/s",
             f"  impulse (x, z)       {_fmt(r.impulse[0], digits=4)}, "
             f"{_fmt(r.impulse[1], 'N s')}",
             "  limb impulses        " + ", ".join(f"{v:.4g}" for v in r.limb_impulse)
             + " N s",
             f"  kinetic energy       {_fmt(r.kinetic_energy, 'J')}",
             f"  taken by the impact  {_fmt(r.energy_impact, 'J')}",
             f"  damped afterwards    {_fmt(r.energy_damped, 'J')}",
             f"  peak spring force    {_fmt(r.peak_spring_force, 'N')} "
             f"(prestress {_fmt(r.spring_force_release, 'N')})",
             f"  largest deformation  {_fmt(r.max_deformation, 'm')}"]
    if r.peak_contact_force is not None:
        c = r.contact
        lines.append(f"  peak contact force   {_fmt(r.peak_contact_force, 'N')} (contact "
                     f"time constant {c['timeconst']:g} s, damping ratio "
                     f"{c['dampratio']:g}, {c['version']})")
    lines.append(f"  window               {r.window:.4g} s: {r.ended}")
    return "\n".join(lines)
