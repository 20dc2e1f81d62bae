"""The map of a basin study: each start of the plane coloured by what became of it.

Green: converged to the gait; yellow: still walking, elsewhere; one colour per failure
reason. The cell of a start is centred on it (the grid need not be uniform).
"""
from __future__ import annotations

import numpy as np

#: Colours of the outcomes (failure reasons follow records.FAILURE_REASONS' order).
COLOURS = {"converged": "#2ca02c", "walking": "#f2c40f"}
FAILURE_COLOURS = ("#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#17becf",
                   "#1f77b4", "#ff7f0e", "#bcbd22", "#aec7e8", "#c49c94")


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres v (half way between neighbours)."""
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def outcome(row: dict) -> str:
    return row["status"] if row["status"] != "failed" else row["failure_reason"]


def plot_basin(rows: list[dict], paths: list[str], title: str = "",
               units: dict | None = None) -> list[str]:
    """Write the map of ``rows`` (one basin plane) to each of ``paths``; ``units`` of
    the axes by name."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    from reference_solver.records import FAILURE_REASONS

    from .sweep_plot import _plt, save
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if rows:
        xs = np.array(sorted({r["x"] for r in rows}))
        ys = np.array(sorted({r["y"] for r in rows}))
        kinds = ["converged", "walking", *FAILURE_REASONS]
        colours = [COLOURS["converged"], COLOURS["walking"], *FAILURE_COLOURS]
        grid = np.full((len(ys), len(xs)), np.nan)
        for r in rows:
            grid[np.searchsorted(ys, r["y"]), np.searchsorted(xs, r["x"])] = \
                kinds.index(outcome(r))
        ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(grid),
                      cmap=ListedColormap(colours), vmin=-0.5, vmax=len(kinds) - 0.5)
        seen = sorted({outcome(r) for r in rows}, key=kinds.index)
        ax.legend(handles=[Patch(color=colours[kinds.index(k)], label=k) for k in seen],
                  fontsize=8, loc="upper right", framealpha=0.8)
        units = units or {}
        for axis, name in ((ax.set_xlabel, rows[0]["x_name"]), (ax.set_ylabel, rows[0]["y_name"])):
            axis(f"{name} [{units[name]}]" if name in units else name)
    ax.set_title(title, fontsize=10)
    return save(fig, paths)
