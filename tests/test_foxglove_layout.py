"""docs/foxglove_layout.json is what the code generates, and every series it plots
and every frame it follows exists in a real log of either engine."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from reference_solver.params import make_params

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / "docs" / "foxglove_layout.json"


def test_committed_layout_is_the_generated_one():
    from vcrw_mj.outputs.foxglove_layout import layout_json
    assert LAYOUT.read_text() == layout_json(), \
        "regenerate: python -m vcrw_mj.outputs.foxglove_layout docs/foxglove_layout.json"


def _panels(node):
    if node.get("type") == "panel":
        yield node
    for item in node.get("items", []):
        yield from _panels(item["content"])


def _messages(path: Path) -> dict[str, list[dict]]:
    from mcap.reader import make_reader
    out: dict[str, list[dict]] = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.message_encoding == "json":
                out.setdefault(channel.topic, []).append(json.loads(message.data))
            else:          # protobuf (foxglove.*): kept as bytes
                out.setdefault(channel.topic, []).append(message.data)
    return out


def _value(msg: dict, field: str):
    m = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", field)
    v = msg[m.group(1)]
    return v if m.group(2) is None else v[int(m.group(2))]


@pytest.mark.parametrize("engine", ["reference", "mujoco"])
def test_every_plotted_series_and_followed_frame_is_in_a_log(engine, tmp_path):
    from vcrw_mj.outputs.mcap_log import write_run
    from vcrw_mj.registry import engine_module
    run = engine_module(engine).simulate("vcrw2", make_params("vcrw2"), 2.0)
    log = tmp_path / "run.mcap"
    write_run(run, str(log))
    msgs = _messages(log)
    panels = list(_panels(json.loads(LAYOUT.read_text())["content"]))
    kinds = {p["panelType"] for p in panels}
    assert {"ThreeDee", "Plot"} <= kinds
    n_series = 0
    for p in panels:
        if p["panelType"] == "Plot":
            for series in p["config"]["paths"]:
                topic, _, field = series["value"].partition(".")
                assert msgs.get(topic), f"no messages on {topic}"
                assert isinstance(_value(msgs[topic][0], field), (int, float)), series
                n_series += 1
        if p["panelType"] == "ThreeDee":
            assert all(msgs.get(t) for t in p["config"]["topics"]), p["config"]["topics"]
            follow = p["config"]["followTf"].encode()
            assert any(follow in m for m in msgs["/tf"]), "followed frame not in /tf"
        if p["panelType"] == "Log":
            assert p["config"]["topicToRender"] in msgs
    assert n_series == 1 + 8 + 8
