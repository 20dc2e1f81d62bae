"""``vcrw demo``: the main job on the built-in defaults, everything in one folder.

Runs the five walkers (VCRW1, VCRW2, VCRW3, rw8, tw4) in both engines, writes an MCAP
log of each run, a video of each walker, the paper's figures, and prints the steady
gait of each walker in both engines side by side with their relative differences.
"""
from __future__ import annotations

import os
import time

from reference_solver.params import MODELS, make_params

from .figures import ENGINES, all_figures, engine_run

#: Length of each logged and filmed run [s].
DEMO_DURATION = 20.0
#: Length of the videos [s] (the first seconds of each MuJoCo run).
VIDEO_SECONDS = 10.0


def gait_rows(models=MODELS) -> list[dict]:
    """Steady gait per model and engine, each engine by its own default method."""
    from reference_solver.engine import gait as reference_gait

    from vcrw_mj.engine import gait as mujoco_gait
    rows = []
    for model in models:
        p = make_params(model)
        rows.append({"model": model, "reference": reference_gait(model, p, "cycle"),
                     "mujoco": mujoco_gait(model, p, "simulate")})
    return rows


def _rel(a, b) -> str:
    return "-" if a is None or b is None else f"{100 * (b - a) / a:+.2f} %"


def table(rows: list[dict]) -> str:
    head = (f"{'model':6} {'quantity':12} {'reference':>11} {'mujoco':>11} {'mujoco-ref':>11}")
    lines = [head, "-" * len(head)]
    for r in rows:
        ref, mj = r["reference"], r["mujoco"]
        for label, attr, unit in (("T [s]", "step_period", ""), ("S [m]", "step_length", ""),
                                  ("V [m/s]", "speed", ""), ("SR [-]", "sr", "")):
            a, b = getattr(ref, attr), getattr(mj, attr)
            if a is None and b is None:
                continue
            fa = "-" if a is None else f"{a:.5g}"
            fb = "-" if b is None else f"{b:.5g}"
            lines.append(f"{r['model']:6} {label:12} {fa:>11} {fb:>11} {_rel(a, b):>11}")
        for eng, res in (("reference", ref), ("mujoco", mj)):
            if res.failure is not None:
                lines.append(f"{r['model']:6} {eng} failed: {res.failure.reason} at "
                             f"t = {res.failure.t:.3g} s")
    return "\n".join(lines)


def run(out: str = "out/demo") -> list[str]:
    """The whole demo into folder ``out``; prints the gait table and where everything
    went, and returns the paths written."""
    from vcrw_mj.outputs.mcap_log import write_run
    from vcrw_mj.outputs.paths import ensure_dir
    from vcrw_mj.outputs.progress import progress
    from vcrw_mj.outputs.video import render_run

    ensure_dir(out)
    t0 = time.perf_counter()
    runs, written = {}, []
    jobs = [(m, e) for m in MODELS for e in ENGINES]
    for model, engine in progress(jobs, desc="runs, logs, videos", unit="run", delay=0):
        p = make_params(model)
        run = runs[model, engine] = engine_run(model, engine, p, DEMO_DURATION)
        log = os.path.join(out, f"{model}_{engine}.mcap")
        write_run(run, log)
        written.append(log)
        if engine == "mujoco":
            video = os.path.join(out, f"{model}.mp4")
            render_run(_first_seconds(run, VIDEO_SECONDS), video)
            written.append(video)
    fig_dir = os.path.join(out, "figures")
    written += all_figures(fig_dir, runs=runs)
    rows = gait_rows()
    summary = table(rows)
    with open(os.path.join(out, "gaits.txt"), "w") as f:
        f.write(summary + "\n")
    print("Steady gaits, exact rigid impact (reference) against MuJoCo soft contact:")
    print(summary)
    print(f"\nWrote {len(written) + 1} files in {time.perf_counter() - t0:.0f} s:")
    print(f"  logs (open in Foxglove): {out}/*.mcap")
    print(f"  videos:                  {out}/*.mp4")
    print(f"  figures (PNG, PDF):      {fig_dir}/")
    print(f"  this table:              {out}/gaits.txt")
    return written + [os.path.join(out, "gaits.txt")]


def _first_seconds(run, seconds: float):
    """The run cut to its first ``seconds`` (for a short video)."""
    from dataclasses import replace
    tr = run.trajectory
    keep = tr.t <= seconds
    cut = replace(tr, **{name: getattr(tr, name)[keep] for name in
                         ("t", "q", "qd", "foot_force", "spring_length", "spring_force")},
                  u=None if tr.u is None else tr.u[keep],
                  events=[e for e in tr.events if e.t <= seconds])
    return replace(run, trajectory=cut, duration=min(run.duration, seconds))
