"""MFPT against sigma: one curve per (model, engine, method, slope), with its intervals.

Reads summary tables of ``vcrw mfpt`` (one or several, e.g. one per model). The MFPT
axis is logarithmic (robustness spans decades); an interval whose upper end is
infinite (no failure in the trials) is drawn as an upward arrow from its lower bound.
Monte Carlo is drawn with circles, the Markov chain with squares.

``python -m vcrw_mj.studies.mfpt_plot OUT.png TABLE.csv [TABLE.csv ...]`` draws the
tables of several studies together; with ``--against NAME`` (a parameter, e.g. k) it
draws MFPT against that parameter instead, one curve per (model, method, sigma);
``plot_against`` draws several such panels side by side.
"""
from __future__ import annotations

import math
import sys

MARKERS = {"monte_carlo": "o", "markov": "s"}
LINES = {"monte_carlo": "-", "markov": "--"}


def plot_mfpt(tables: list[list[dict]], paths: list[str], title: str = "") -> list[str]:
    """Write the plot of the summary rows of ``tables`` to each of ``paths``."""
    from .sweep_plot import _plt, save
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    curves: dict[tuple, list[dict]] = {}
    for rows in tables:
        for r in rows:
            curves.setdefault((r["model"], r["engine"], r["method"], r["slope"]),
                              []).append(r)
    # the slope is named only where the tables differ in it (e.g. speed-matched walkers)
    slopes = len({key[3] for key in curves}) > 1
    colours = {}
    for (model, engine, method, slope), rows in sorted(curves.items()):
        rows.sort(key=lambda r: r["sigma"])
        colour = colours.setdefault((model, engine, slope), f"C{len(colours) % 10}")
        x = [1e3 * r["sigma"] for r in rows]
        y = [r["mfpt_steps"] for r in rows]
        finite = [(xi, yi) for xi, yi in zip(x, y) if math.isfinite(yi)]
        label = (f"{model} {engine} ({method.replace('_', ' ')})"
                 + (f", slope {slope:g}" if slopes else ""))
        if finite:
            ax.plot(*zip(*finite), LINES.get(method, "-"), marker=MARKERS.get(method, "o"),
                    color=colour, label=label, ms=5)
        for xi, r in zip(x, rows):
            lo, hi = r["ci_low"], r["ci_high"]
            if math.isfinite(hi):
                ax.plot([xi, xi], [max(lo, 1e-1), hi], color=colour, lw=1, alpha=0.7)
            else:   # no failure: a lower bound, a marker with an arrow up
                lo = max(lo, 1e-1)
                ax.annotate("", xy=(xi, 3 * lo), xytext=(xi, lo),
                            arrowprops=dict(arrowstyle="->", color=colour))
                ax.plot([xi], [lo], marker="^", color=colour, ls="none",
                        label=label if not finite and xi == x[0] else None)
                ax.update_datalim([(xi, 3 * lo)])   # annotations do not widen the axes
    ax.set_yscale("log")
    ax.autoscale_view()
    ax.set_xlabel("terrain height std sigma [mm]")
    ax.set_ylabel("MFPT [steps]")
    corr = sorted({r["corr"] for rows in tables for r in rows})
    ax.set_title(title or "mean first-passage time on rough ground"
                 + (f" (corr = {', '.join(f'{c:g}' for c in corr)} m)" if corr else ""))
    ax.grid(True, which="both", alpha=0.3)
    if curves:
        ax.legend(fontsize=8)
    return save(fig, paths)


def plot_against(groups: dict[str, list[list[dict]]], paths: list[str],
                 title: str = "") -> list[str]:
    """MFPT against parameters: one panel per name of ``groups`` (name -> the summary
    tables of the studies that vary it), one curve per (model, method, sigma)."""
    from .sweep_plot import _plt, save
    plt = _plt()
    fig, axes = plt.subplots(1, len(groups), figsize=(4.2 * len(groups), 3.8),
                             squeeze=False, sharey=True)
    for ax, (name, tables) in zip(axes[0], groups.items()):
        curves: dict[tuple, list[dict]] = {}
        for rows in tables:
            for r in rows:
                curves.setdefault((r["model"], r["method"], r["sigma"]), []).append(r)
        for i, ((model, method, sigma), rows) in enumerate(sorted(curves.items())):
            rows.sort(key=lambda r: r[name])
            x = [r[name] for r in rows]
            colour = f"C{i % 10}"
            ax.plot(x, [r["mfpt_steps"] for r in rows], LINES.get(method, "-"),
                    marker=MARKERS.get(method, "o"), color=colour,
                    label=f"{model}, sigma = {1e3 * sigma:g} mm")
            for xi, r in zip(x, rows):
                hi = r["ci_high"] if math.isfinite(r["ci_high"]) else 3 * r["ci_low"]
                ax.plot([xi, xi], [max(r["ci_low"], 1e-1), hi], color=colour, lw=1,
                        alpha=0.7)
        ax.set_yscale("log")
        ax.set_xlabel(name)
        ax.grid(True, which="both", alpha=0.3)
        if curves:
            ax.legend(fontsize=7)
    axes[0][0].set_ylabel("MFPT [steps]")
    if title:
        fig.suptitle(title, fontsize=10)
    return save(fig, paths)


def main(argv: list[str] | None = None) -> int:
    from reference_solver.errors import InputError

    from . import sweep_store as store
    from .mfpt_estimate import TEXT, summary_columns
    args = sys.argv[1:] if argv is None else argv
    against = None
    if len(args) > 1 and args[0] == "--against":
        against, args = args[1], args[2:]
    if len(args) < 2:
        print("usage: python -m vcrw_mj.studies.mfpt_plot [--against NAME] OUT.png "
              "TABLE.csv [...]", file=sys.stderr)
        return 2
    tables = []
    try:
        for path in args[1:]:
            with open(path) as f:
                model = f.readline() and f.readline().split(",")[0]
            tables.append(store.Table(path, summary_columns(model), text_cols=TEXT).read())
    except (OSError, store.StoreError, InputError) as e:
        print(f"mfpt_plot: error: {e}", file=sys.stderr)
        return 2
    if against is not None:
        plot_against({against: tables}, [args[0]])
    else:
        plot_mfpt(tables, [args[0]])
    print(f"wrote {args[0]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
