"""``vcrw drop``: the drop test over models, heights and engines, a table and a figure.

One drop is ``engine.drop(model, p, height, spin)`` in either engine
(reference_solver.drop_test, vcrw_mj.engine.drop_test); this study runs the grid,
writes one CSV row per drop (DropResult's fields, lists flattened) and draws the loads against the
height: the floor's impulse, the energy the impact dissipates, the peak spring tension
above the prestress, and MuJoCo's peak contact force with its contact time constant.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from reference_solver.errors import InputError
from reference_solver.params import FAMILY, make_params, parse_number

from vcrw_mj.registry import ENGINES, check_engine, engine_module

#: Heights of the study [m].
DEFAULT_HEIGHTS = (0.05, 0.1, 0.2, 0.3, 0.5)
COLUMNS = ("model", "engine", "height", "spin", "landing_foot", "t_impact",
           "impact_speed", "impulse_x", "impulse_z", "limb_impulse_1", "limb_impulse_2",
           "limb_impulse_3", "limb_impulse_4", "kinetic_energy", "energy_impact",
           "energy_damped", "peak_spring_force", "spring_force_release",
           "max_deformation", "peak_contact_force", "contact_timeconst", "window", "ended")


def check_drop(model: str, height: float, spin: float) -> None:
    """Bad input before any work: a model outside the family, a height that is not
    positive, a backward spin (it would land on the foot behind 1A first)."""
    if model not in FAMILY:
        raise InputError(f"the drop test takes {', '.join(FAMILY)}, not {model!r}")
    for name, v in (("--height", height), ("--spin", spin)):
        parse_number(str(v), name)
    if not height > 0:
        raise InputError(f"--height must be positive (the lowest foot above the floor "
                         f"at release) [m], got {height:g}")
    if not 0 <= spin <= 10:
        raise InputError(f"--spin must lie in [0, 10] rad/s (clockwise, forward), got "
                         f"{spin:g}")


def row(r) -> dict:
    d = r.to_json()
    d.pop("params")
    contact = d.pop("contact")
    d["impulse_x"], d["impulse_z"] = d.pop("impulse")
    for i, v in enumerate(d.pop("limb_impulse"), 1):
        d[f"limb_impulse_{i}"] = v
    d["contact_timeconst"] = None if contact is None else contact["timeconst"]
    return d


@dataclass
class DropStudy:
    results: list
    paths: list[str]


def run(out: str, models=FAMILY, heights=None, engines=ENGINES, spin: float = 0.0,
        params=None) -> DropStudy:
    """Every (model, height, engine) drop to ``out`` (CSV) and a figure beside it.
    ``params``: model -> Params (default: each model's default preset, level ground)."""
    from vcrw_mj.outputs.progress import progress

    from .tables import write_csv
    heights = list(DEFAULT_HEIGHTS if heights is None else heights)
    for e in engines:
        check_engine(e)
    for model in models:
        for h in heights:
            check_drop(model, h, spin)
    ps = {m: (params or {}).get(m) or make_params(m, slope=0.0) for m in models}
    jobs = [(m, h, e) for m in models for h in heights for e in engines]
    results = [engine_module(e).drop(m, ps[m], h, spin)
               for m, h, e in progress(jobs, desc="drop", unit="drop")]
    write_csv(out, [row(r) for r in results], COLUMNS)
    return DropStudy(results, [out] + plot(results, os.path.splitext(out)[0] + ".png"))


def plot(results, path_png: str) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (("impulse on the landing foot [N s]", lambda r: r.impulse[1]),
              ("kinetic energy taken by the impact [J]", lambda r: r.energy_impact),
              ("peak spring tension above the prestress [N]",
               lambda r: r.peak_spring_force - r.spring_force_release),
              ("MuJoCo: peak contact force [N]", lambda r: r.peak_contact_force))
    fig, axes = plt.subplots(1, 4, figsize=(16, 4), constrained_layout=True)
    styles = {"reference": "o-", "mujoco": "s--"}
    for ax, (label, get) in zip(axes, panels):
        for model in dict.fromkeys(r.model for r in results):
            for engine in dict.fromkeys(r.engine for r in results):
                pts = [(r.height, get(r)) for r in results
                       if r.model == model and r.engine == engine and get(r) is not None]
                if pts:
                    x, y = zip(*pts)
                    ax.plot(x, y, styles.get(engine, "o-"), ms=4, label=f"{model} {engine}")
        ax.set_xlabel("drop height [m]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    mj = [r for r in results if r.contact is not None]
    if mj:
        c = mj[0].contact
        axes[-1].set_title(f"contact time constant {c['timeconst'] * 1e3:g} ms, damping "
                           f"ratio {c['dampratio']:g} ({c['version']})", fontsize=9)
    axes[0].legend(fontsize=7)
    fig.suptitle("Dropped onto level ground from rest, landing on foot 1A")
    from .figures import save
    stem = os.path.splitext(path_png)[0]
    return save(fig, os.path.dirname(stem) or ".", os.path.basename(stem))
