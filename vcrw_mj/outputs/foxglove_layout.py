"""A Foxglove layout for VCRW logs: the walker in 3D beside plots of the step period,
the foot forces and the spring forces, and the event log.

Built with Foxglove's own layout classes (foxglove-sdk), from the topics and fields
the logs write (mcap_log), so the layout and the logs cannot drift apart; the file
users import is docs/foxglove_layout.json, written by
``python -m vcrw_mj.outputs.foxglove_layout docs/foxglove_layout.json``.
"""
from __future__ import annotations

import argparse
import sys

from reference_solver.geometry import SPOKES, SPRING_NAMES

from .foxglove_scene import LIMB_FRAMES
from .mcap_log import (TOPIC_BODIES, TOPIC_FORCES, TOPIC_LOG, TOPIC_SPRING_LINES,
                       TOPIC_SPRINGS, TOPIC_STEPS)

#: One colour per spoke / spring, in ring order (Foxglove's plot palette is too short).
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f")


def plot_paths() -> dict[str, list[tuple[str, str]]]:
    """(message path, label) of every plotted series, by plot title."""
    return {
        "step period T [s]": [(f"{TOPIC_STEPS}.T", "T")],
        "foot normal forces [N]": [(f"{TOPIC_FORCES}.fz[{k}]", spoke)
                                   for k, spoke in enumerate(SPOKES)],
        "spring tensions [N]": [(f"{TOPIC_SPRINGS}.force[{j}]", name)
                                for j, name in enumerate(SPRING_NAMES)],
    }


def layout():
    """The layout (a foxglove.layouts.Layout)."""
    from foxglove.layouts import (BaseRendererSceneUpdateTopicSettings, Layout, LogConfig,
                                  LogPanel, PlotConfig, PlotPanel, PlotSeries,
                                  SplitContainer, SplitItem, ThreeDeeCameraState,
                                  ThreeDeeConfig, ThreeDeePanel)

    scene = ThreeDeePanel(title="walker", config=ThreeDeeConfig(
        follow_tf=LIMB_FRAMES[0], follow_mode="follow-position",
        camera_state=ThreeDeeCameraState(distance=2.0, perspective=True, phi=80.0,
                                         theta_offset=0.0),
        topics={TOPIC_BODIES: BaseRendererSceneUpdateTopicSettings(visible=True),
                TOPIC_SPRING_LINES: BaseRendererSceneUpdateTopicSettings(visible=True)}))
    plots = [SplitItem(content=PlotPanel(title=title, config=PlotConfig(
        paths=[PlotSeries(value=path, label=label, color=COLOURS[i % len(COLOURS)],
                          enabled=True) for i, (path, label) in enumerate(series)],
        show_legend=True, legend_display="top", time_window_mode="automatic")))
        for title, series in plot_paths().items()]
    events = SplitItem(proportion=0.6, content=LogPanel(
        title="events", config=LogConfig(topic_to_render=TOPIC_LOG)))
    right = SplitContainer(direction="column", items=[*plots, events])
    return Layout(content=SplitContainer(direction="row", items=[
        SplitItem(proportion=1.2, content=scene), SplitItem(content=right)]))


def layout_json() -> str:
    return layout().to_json() + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vcrw_mj.outputs.foxglove_layout",
                                     description="Write the Foxglove layout of the logs.")
    parser.add_argument("path", metavar="FILE.json", help="where to write it")
    args = parser.parse_args(argv)
    try:
        with open(args.path, "w") as f:
            f.write(layout_json())
    except OSError as e:
        parser.exit(2, f"{parser.prog}: error: cannot write {args.path}: {e.strerror}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
