"""``vcrw family``: the model family compared (docs/family.md).

rw8 (the rigid wheel), VCRW1, VCRW2 and tw4 (the tensegrity walker), with the same
limbs and, where they have them, the same springs, against the slope. For each model the
exact limit cycle is followed along the slope (reference_solver.continuation), which
also locates the lowest slope of its walking band: the least specific resistance at
which it walks passively is sin of that slope (a passive walker's power is its weight
times its speed times sin phi). At each slope with a cycle, one period is walked again
with its samples to read what the impact does: the fraction of kinetic energy it takes,
the floor's impulse on the landing foot (the walker's change of momentum: the rear foot
takes none), and the largest spring tension of the cycle.

Writes DIR/family.csv (one row per model and slope), DIR/family_edges.csv (the band's
edges), DIR/family.png (and .pdf) and, through the drop study, DIR/drop.csv and
DIR/drop.png.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from reference_solver.params import FAMILY, Params, make_params, parse_list

from .tables import write_csv

#: The slopes of the comparison (rad): from below every model's lower edge to the
#: steep end where the stiff walkers' lift-offs stop being consistent.
DEFAULT_SLOPES = "0.002:0.25:32"
#: Sample interval of the re-walked period (the spring peaks) [s].
IMPACT_SAMPLE_DT = 2e-4
COLUMNS = ("model", "slope", "status", "failure_reason", "T", "S", "V", "floquet_max",
           "ke_lost_fraction", "impulse", "impulse_normal", "peak_spring_force", "k", "c",
           "b")


@dataclass
class ImpactNumbers:
    """What one touchdown of a cycle does (SI units)."""

    ke_lost_fraction: float   # share of the kinetic energy the impact takes [-]
    impulse: float            # |floor's impulse on the landing foot| [N s]
    impulse_normal: float     # its component normal to the floor [N s]
    peak_spring_force: float  # largest spring tension over the period [N]


def impact_numbers(model: str, p: Params, cycle) -> ImpactNumbers:
    """Walk one period of ``cycle`` again with samples and read its last touchdown."""
    from reference_solver.cycle import CYCLE_ATOL, CYCLE_RTOL, walk_from_section
    from reference_solver.dynamics import build_system, spring_series
    from reference_solver.hybrid import Options

    sys = build_system(model, p)
    opts = Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL, sample_dt=IMPACT_SAMPLE_DT)
    r = walk_from_section(sys, p, cycle.z, cycle.period, opts, record=True)
    s = r.samples
    t_td = r.touchdowns[-1].t
    at = np.flatnonzero(s["t"] == t_td)       # the touchdown: before, then after
    before, after = s["qd"][at[0]], s["qd"][at[-1]]
    mass = 1.0 / sys.minv
    ke = lambda v: 0.5 * float(np.sum(mass * v * v))  # noqa: E731
    dv = (after - before) * mass
    impulse = np.array([dv[0::3].sum(), dv[1::3].sum()])
    _, f = spring_series(sys, s["q"], s["qd"])
    return ImpactNumbers(ke_lost_fraction=1.0 - ke(after) / ke(before),
                         impulse=float(np.hypot(*impulse)), impulse_normal=float(impulse[1]),
                         peak_spring_force=float(f.max()))


def compare(slopes: list[float], models=FAMILY, preset: str | None = None,
            progress=None) -> tuple[list[dict], list[dict]]:
    """Rows (one per model and slope) and the band's edges of every model."""
    from reference_solver.continuation import follow_cycles

    rows, edges = [], []
    for model in models:
        base = make_params(model, preset)
        cycles, results, found = follow_cycles(model, base, "slope", list(slopes))
        for v, c, g in zip(slopes, cycles, results):
            row = {"model": model, "slope": v, "status": g.status,
                   "failure_reason": g.failure.reason if g.failure else "",
                   "T": g.step_period, "S": g.step_length, "V": g.speed,
                   "floquet_max": g.floquet_max, **_spring_params(model, base)}
            if c.converged:
                row.update(vars(impact_numbers(model, base.with_values(slope=v), c)))
            rows.append(row)
        edges += [{"model": model, **e.to_json()} for e in found]
        if progress is not None:
            progress(model)
    return rows, edges


def _spring_params(model: str, p: Params) -> dict:
    d = p.as_dict(model)
    return {n: d.get(n, "") for n in ("k", "c", "b")}


def lower_edges(rows: list[dict], edges: list[dict]) -> dict[str, float | None]:
    """Each model's lowest walking slope: its band's lower edge where one was located,
    else the lowest slope of the grid with a cycle (None: no cycle at all)."""
    out = {}
    for model in dict.fromkeys(r["model"] for r in rows):
        low = [e["value"] for e in edges if e["model"] == model
               and e["kind"] == "exists_until" and e["side"] == "above"]
        walking = [r["slope"] for r in rows if r["model"] == model and r["status"] == "walking"]
        low = [v for v in low if walking and v <= min(walking) + 1e-12]
        out[model] = min(low) if low else (min(walking) if walking else None)
    return out


def plot(rows: list[dict], lows: dict, path_png: str) -> list[str]:
    """Descriptors against slope, one curve per model; the lower edges as markers."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (("T", "step period T [s]"), ("S", "step length S [m]"),
              ("V", "speed V [m/s]"), ("floquet_max", "max |Floquet multiplier|"),
              ("ke_lost_fraction", "kinetic energy lost per impact"),
              ("impulse", "impulse on the landing foot [N s]"),
              ("peak_spring_force", "peak spring force [N]"))
    fig, axes = plt.subplots(2, 4, figsize=(15, 7), constrained_layout=True)
    for ax, (key, label) in zip(axes.flat, panels):
        for model in lows:
            pts = [(r["slope"], r[key]) for r in rows if r["model"] == model
                   and r["status"] == "walking" and r.get(key) is not None]
            if pts:
                x, y = zip(*pts)
                ax.plot(x, y, "o-", ms=3, label=model)
        ax.set_xlabel("slope phi [rad]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    ax = axes.flat[-1]
    names = [m for m in lows if lows[m] is not None]
    ax.bar(names, [math.sin(lows[m]) for m in names], color="tab:gray")
    ax.set_ylabel("least specific resistance sin(phi_min)")
    axes.flat[0].legend()
    fig.suptitle("The model family on a slope (exact model, limit cycles)")
    from .figures import save
    stem = os.path.splitext(path_png)[0]
    return save(fig, os.path.dirname(stem) or ".", os.path.basename(stem))


@dataclass
class FamilyResult:
    rows: list[dict]
    edges: list[dict]
    lower_edges: dict
    paths: list[str]
    drop: object = None

    def summary(self) -> str:
        lines = [f"{'model':6} {'lowest slope':>13} {'sin(phi_min)':>13}  "
                 f"{'T, S, V at slope 0.1 (nearest)':>30}"]
        for model, low in self.lower_edges.items():
            near = min((r for r in self.rows if r["model"] == model),
                       key=lambda r: abs(r["slope"] - 0.1))
            tsv = ("-" if near["status"] != "walking" else
                   f"{near['T']:.4f} s {near['S']:.4f} m {near['V']:.4f} m/s")
            lows = "-" if low is None else f"{low:.5f}"
            sins = "-" if low is None else f"{math.sin(low):.5f}"
            lines.append(f"{model:6} {lows:>13} {sins:>13}  {tsv:>30}")
        return "\n".join(lines)


def run(out_dir: str, slopes=DEFAULT_SLOPES, heights=None, preset: str | None = None,
        drop: bool = True) -> FamilyResult:
    """The comparison written to ``out_dir`` (see the module docstring)."""
    from vcrw_mj.outputs.progress import progress

    from . import drop as drop_study
    values = parse_list(slopes, "--slope") if isinstance(slopes, str) else list(slopes)
    for v in values:
        for model in FAMILY:
            make_params(model, preset, slope=v)       # every point valid before work
    if drop:
        for model in FAMILY:
            for h in drop_study.DEFAULT_HEIGHTS if heights is None else heights:
                drop_study.check_drop(model, h, 0.0)   # the drops' heights too
    bar = progress(total=len(FAMILY), desc="family", unit="model")
    rows, edges = compare(sorted(values), preset=preset, progress=lambda m: bar.update(1))
    bar.close()
    lows = lower_edges(rows, edges)
    paths = [os.path.join(out_dir, "family.csv"), os.path.join(out_dir, "family_edges.csv")]
    write_csv(paths[0], rows, COLUMNS)
    write_csv(paths[1], edges, ("model", "name", "value", "kind", "side", "detail"))
    paths += plot(rows, lows, os.path.join(out_dir, "family.png"))
    res = FamilyResult(rows, edges, lows, paths)
    if drop:
        res.drop = drop_study.run(os.path.join(out_dir, "drop.csv"), heights=heights)
        res.paths += res.drop.paths
    return res
