"""The paper's three-panel sweep plot: step period, step length and speed against the
sweep axis (slope), one curve per b (or per combination of the other swept values).

Walking points are joined by a line; a point that walks on an unstable cycle (largest
Floquet multiplier outside the unit circle) is drawn hollow; a point that failed is a
cross near the panel's lower edge (one row of crosses per curve), so the band where
the gait exists reads at a glance.
Edges are vertical lines in the curve's colour: located by the reference continuation
(dotted: existence, dash-dot: stability) or, for MuJoCo, bracketed by the grid (sparse
dots at the midpoint of the last walking and first failed value).
"""
from __future__ import annotations

from reference_solver.params import SPECS

from .sweep_store import param_names

PANELS = (("T", "step period", "s"), ("S", "step length", "m"), ("V", "speed", "m/s"))
#: Height of each curve's row of failure crosses, in axes fractions (one row a curve).
FAIL_ROW = 0.025
#: Edge kinds drawn, with their line style.
EDGE_STYLE = {"exists_until": ":", "stability": "-.", "bracket": (0, (1, 3))}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save(fig, paths: list[str]) -> list[str]:
    """Lay out ``fig``, write it to each of ``paths`` (format from the suffix), close it."""
    fig.tight_layout()
    for path in paths:
        fig.savefig(path)
    _plt().close(fig)
    return paths


def _same(a: tuple, b: tuple) -> bool:
    """Curve keys read back from two CSV files, equal up to their printed digits."""
    return len(a) == len(b) and all(abs(x - y) <= 1e-9 * max(1.0, abs(y))
                                    for x, y in zip(a, b))


def _curve_label(key: tuple, names: list[str]) -> str:
    return ", ".join(f"{n} = {v:g}" for n, v in zip(names, key)) or "all points"


def plot_sweep(rows: list[dict], edges: list[dict], axis: str, paths: list[str],
               title: str = "", overlay: list[dict] | None = None,
               overlay_label: str = "") -> list[str]:
    """Write the plot to each of ``paths`` (format from the suffix); returns them.
    ``overlay``: rows of a second sweep over some of the same curves (another engine),
    drawn as diamonds in their curve's colour, so the two can be compared point by
    point."""
    plt = _plt()
    model = rows[0]["model"] if rows else None
    names = param_names(model) if model else []
    # The curve a row belongs to: its values of the parameters that vary, axis excepted.
    varying = [n for n in names if n != axis and len({r[n] for r in rows}) > 1]
    curves: dict[tuple, list[dict]] = {}
    for r in rows:
        curves.setdefault(tuple(r[n] for n in varying), []).append(r)
    keys = sorted(curves)
    cmap = plt.get_cmap("viridis")
    colour = {k: cmap(i / max(len(keys) - 1, 1)) for i, k in enumerate(keys)}

    fig, axes = plt.subplots(3, 1, figsize=(6.0, 8.0), sharex=True, layout="constrained")
    for i, key in enumerate(keys):
        pts = sorted(curves[key], key=lambda r: r[axis])
        ok = [r for r in pts if r["status"] == "walking" and r["T"] is not None]
        bad = [r for r in pts if r not in ok]
        for ax, (col, _, _) in zip(axes, PANELS):
            ax.plot([r[axis] for r in ok], [r[col] for r in ok], "-", color=colour[key],
                    lw=1.2, label=_curve_label(key, varying) if col == "T" else None)
            stable = [r for r in ok if r["floquet_max"] is None or r["floquet_max"] < 1]
            unstable = [r for r in ok if r not in stable]
            ax.plot([r[axis] for r in stable], [r[col] for r in stable], "o",
                    color=colour[key], ms=3)
            ax.plot([r[axis] for r in unstable], [r[col] for r in unstable], "o",
                    mfc="none", color=colour[key], ms=4)
            if bad:  # an empty unclipped line has no extent and breaks the layout
                ax.plot([r[axis] for r in bad], [FAIL_ROW * (i + 1)] * len(bad), "x",
                        color=colour[key],
                        ms=5, clip_on=False, transform=ax.get_xaxis_transform())
    over = [r for r in overlay or [] if r["status"] == "walking" and r["T"] is not None]
    for key in keys:
        pts = [r for r in over if _same(tuple(r[n] for n in varying), key)]
        for ax, (col, _, _) in zip(axes, PANELS):
            ax.plot([r[axis] for r in pts], [r[col] for r in pts], "D", mfc="none",
                    color=colour[key], ms=5, mew=0.9)
    if over:
        axes[0].plot([], [], "D", mfc="none", color="0.3", ms=5, label=overlay_label)
    for e in edges:
        key = tuple(e[n] for n in varying)
        if e["axis"] != axis or key not in colour or e["kind"] not in EDGE_STYLE:
            continue
        for ax in axes:
            ax.axvline(e["value"], color=colour[key], lw=0.8,
                       ls=EDGE_STYLE[e["kind"]])
    for ax, (_, name, unit) in zip(axes, PANELS):
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(f"{axis} [{SPECS[axis].unit}]" if axis in SPECS else axis)
    if len(keys) > 1 or varying or over:
        axes[0].legend(fontsize=7, ncol=2)
    notes = "x: failed;  hollow: unstable;  vertical lines: edges of the gait's band"
    fig.suptitle(f"{title}\n{notes}" if title else notes, fontsize=9)
    for p in paths:
        fig.savefig(p, dpi=150)
    plt.close(fig)
    return paths
