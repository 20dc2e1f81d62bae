"""The paper's figures, regenerated from fresh runs (``vcrw figures --out DIR``).

Each ``fig_*`` function takes engine results (Runs, sweep rows) and writes PNG and PDF;
``main`` runs the engines and calls them. Reference (solid) and MuJoCo (dashed) are
overlaid where both are given, so a reader sees the two contact models side by side.
"""
from __future__ import annotations

import os

import numpy as np

from reference_solver.geometry import FRAMES, feet, upper_body_axis
from reference_solver.params import DEFAULT_B_GRID, DEFAULT_SLOPE_RANGE, parse_list
from reference_solver.records import Run

LIMB_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
ENGINE_STYLE = {"reference": dict(ls="-", lw=1.4), "mujoco": dict(ls="--", lw=1.0)}
#: A foot counts as loaded when its normal force exceeds this [N] (DLS shading).
LOADED_FORCE = 1e-6


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save(fig, out_dir: str, name: str) -> list[str]:
    """Write ``name``.png and ``name``.pdf into out_dir; returns the paths."""
    paths = [os.path.join(out_dir, f"{name}.{ext}") for ext in ("png", "pdf")]
    for p in paths:
        fig.savefig(p, dpi=150, bbox_inches="tight")
    _plt().close(fig)
    return paths


def dls_intervals(t: np.ndarray, normal: np.ndarray) -> list[tuple[float, float]]:
    """Time intervals in which two or more feet carry load (normal: (N, 8))."""
    dls = (normal > LOADED_FORCE).sum(axis=1) >= 2
    edges = np.flatnonzero(np.diff(dls.astype(int)))
    starts = list(t[edges[dls[edges + 1]] + 1]) if len(edges) else []
    ends = list(t[edges[~dls[edges + 1]] + 1]) if len(edges) else []
    if dls[0]:
        starts.insert(0, t[0])
    if dls[-1]:
        ends.append(t[-1])
    return list(zip(starts, ends))


def _window(run: Run, t_max: float):
    tr = run.trajectory
    keep = tr.t <= t_max
    return tr.t[keep], tr.q[keep], tr.foot_force[keep]


def fig_time_series(runs: list[Run], out_dir: str, name: str, title: str,
                    t_max: float = 4.0) -> list[str]:
    """Figs. 3.01, 3.02, 4.01: x_i, theta_i and vertical ground reaction forces,
    double-support phases of the first run shaded light yellow as in the paper."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    n_bodies = runs[0].trajectory.q.shape[1] // 3
    for run in runs:
        t, q, ff = _window(run, t_max)
        style = ENGINE_STYLE[run.engine]
        for i in range(n_bodies):
            axes[0].plot(t, q[:, 3 * i], color=LIMB_COLOURS[i],
                         label=(f"x{i + 1}" if run is runs[0] else None), **style)
            axes[1].plot(t, q[:, 3 * i + 2], color=LIMB_COLOURS[i],
                         label=(f"theta{i + 1}" if run is runs[0] else None), **style)
        for i in range(4):  # vertical force on each limb: both of its feet
            fz = ff[:, i, 1] + ff[:, i + 4, 1]
            axes[2].plot(t, fz, color=LIMB_COLOURS[i],
                         label=(f"limb {i + 1}" if run is runs[0] else None), **style)
    # MuJoCo's soft impacts are force spikes of kN; the exact impacts are impulses
    # that never appear as samples. Scale the axis to the continuous support forces.
    fz_all = np.concatenate([_window(r, t_max)[2][:, :, 1].ravel() for r in runs])
    loaded = fz_all[fz_all > LOADED_FORCE]
    if loaded.size:
        axes[2].set_ylim(-0.05 * np.percentile(loaded, 90) * 2, np.percentile(loaded, 90) * 2)
    t0, _, ff0 = _window(runs[0], t_max)
    for a, b in dls_intervals(t0, ff0[:, :, 1]):
        for ax in axes:
            ax.axvspan(a, b, color="#fff3a0", zorder=0, lw=0)
    axes[0].set_ylabel("x_i [m]")
    axes[1].set_ylabel("theta_i [rad]")
    axes[2].set_ylabel("vertical GRF [N]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=5, loc="upper left")
    engines = " (solid), ".join(r.engine for r in runs)
    fig.suptitle(f"{title}: {engines}{' (dashed)' if len(runs) > 1 else ''}")
    return save(fig, out_dir, name)


def fig_steps(runs: list[Run], out_dir: str, name: str, title: str,
              total_mass: float, g: float) -> list[str]:
    """Fig. 4.02: step period, length, speed and specific resistance over steps."""
    plt = _plt()
    fig, axes = plt.subplots(4, 1, figsize=(6, 9), sharex=True)
    for run in runs:
        st = run.steps
        n = np.arange(1, len(st) + 1)
        style = dict(ENGINE_STYLE[run.engine], marker="o", ms=2.5, label=run.engine)
        axes[0].plot(n, [s.T for s in st], **style)
        axes[1].plot(n, [s.S for s in st], **style)
        axes[2].plot(n, [s.V for s in st], **style)
        sr = [s.energy_input / (total_mass * g * s.S) if s.energy_input is not None
              else np.nan for s in st]
        axes[3].plot(n, sr, **style)
    for ax, lab in zip(axes, ("step period [s]", "step length [m]", "speed [m/s]",
                              "specific resistance [-]")):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("step number")
    fig.suptitle(title)
    return save(fig, out_dir, name)


def fig_stick(run: Run, p, out_dir: str, name: str, title: str, t_max: float = 3.0,
              every: float = 0.1) -> list[str]:
    """Fig. 4.03: stick diagram of the first steps; frame centres as filled circles."""
    plt = _plt()
    tr = run.trajectory
    fig, ax = plt.subplots(figsize=(10, 3.2))
    times = np.arange(0.0, min(t_max, tr.t[-1]) + 1e-12, every)
    idx = np.searchsorted(tr.t, times)
    idx = idx[idx < len(tr.t)]
    for j in idx:
        q = tr.q[j]
        f = feet(q, p)
        for i in range(4):
            ax.plot([f[i, 0], f[i + 4, 0]], [f[i, 1], f[i + 4, 1]],
                    color=LIMB_COLOURS[i], lw=0.7, alpha=0.8)
        for frame in FRAMES:
            c = q[3 * frame[0]:3 * frame[0] + 2]
            ax.plot(c[0], c[1], "o", color="k", ms=3)
        if q.shape[0] == 15:
            hinge = q[0:2]
            top = hinge + p.L5 * upper_body_axis(q[14])
            ax.plot([hinge[0], top[0]], [hinge[1], top[1]], color=LIMB_COLOURS[4], lw=1.2)
    ax.axhline(0.0, color="0.3", lw=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(title)
    return save(fig, out_dir, name)

#: Simulated time of the runs behind the time-series figures [s]; the plots show the
#: first TIME_SERIES_WINDOW seconds, the step figure all steps.
RUN_DURATION = 20.0
TIME_SERIES_WINDOW = 4.0
ENGINES = ("reference", "mujoco")


def engine_run(model: str, engine: str, p, duration: float = RUN_DURATION) -> Run:
    from vcrw_mj.registry import engine_module
    return engine_module(engine).simulate(model, p, duration)


#: MuJoCo points drawn over the reference curves of Figs. 3.03/3.04: three of the
#: eight b and four of the sixteen slopes (the paper's 100 s method costs ~2 s a point).
OVERLAY_B = DEFAULT_B_GRID[::3]
OVERLAY_SLOPES = parse_list(DEFAULT_SLOPE_RANGE, "slopes")[5::3]


def slope_sweep_figure(model: str, out_dir: str, name: str) -> list[str]:
    """Figs. 3.03 / 3.04: the reference sweep of ``vcrw sweep`` over the default b grid
    and slope range (continuation, with existence edges), with MuJoCo's gaits on part
    of the grid drawn over it. The sweeps' own tables and plots stay in sweeps/."""
    from . import sweep
    from .sweep_plot import plot_sweep
    from .sweep_store import edges_table, rows_table

    sweep_dir = os.path.join(out_dir, "sweeps")
    os.makedirs(sweep_dir, exist_ok=True)
    ref, mj = (sweep.outputs(os.path.join(sweep_dir, f"{model}_{e}.csv")) for e in ENGINES)
    for engine, out, grid in (("reference", ref, {}),
                              ("mujoco", mj, {"b": OVERLAY_B, "slope": OVERLAY_SLOPES})):
        sweep.run(sweep.build_plan(model, engine, **grid), out.csv)
    paths = [os.path.join(out_dir, f"{name}.{ext}") for ext in ("png", "pdf")]
    return plot_sweep(rows_table(ref.csv, model).read(), edges_table(ref.edges, model).read(),
                      "slope", paths, title=f"{model.upper()}: reference (lines) and "
                      "MuJoCo (diamonds)", overlay=rows_table(mj.csv, model).read(),
                      overlay_label="MuJoCo, 100 s")


def all_figures(out_dir: str, runs: dict | None = None, sweeps: bool = True) -> list[str]:
    """Every figure of the paper; ``runs`` maps (model, engine) to Runs already made
    (the demo passes its own), missing ones are run here."""
    from reference_solver.params import make_params

    from vcrw_mj.outputs.progress import progress

    os.makedirs(out_dir, exist_ok=True)
    runs = dict(runs or {})
    needed = [(m, e) for m in ("vcrw1", "vcrw2", "vcrw3") for e in ENGINES
              if (m, e) not in runs]
    for m, e in progress(needed, desc="runs for figures", unit="run"):
        runs[m, e] = engine_run(m, e, make_params(m))
    paths = []
    for model, name in (("vcrw1", "fig3_01"), ("vcrw2", "fig3_02"), ("vcrw3", "fig4_01")):
        pair = [runs[model, e] for e in ENGINES]
        paths += fig_time_series(pair, out_dir, name, model.upper(),
                                 t_max=TIME_SERIES_WINDOW)
    p3 = make_params("vcrw3")
    paths += fig_steps([runs["vcrw3", e] for e in ENGINES], out_dir, "fig4_02",
                       "VCRW3 gait descriptors over steps", p3.total_mass("vcrw3"), p3.g)
    paths += fig_stick(runs["vcrw3", "reference"], p3, out_dir, "fig4_03",
                       "VCRW3 stick diagram (reference)")
    if sweeps:
        for model, name in (("vcrw1", "fig3_03"), ("vcrw2", "fig3_04")):
            paths += slope_sweep_figure(model, out_dir, name)
    return paths
