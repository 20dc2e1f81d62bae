"""Logs from both engines through the command line: same channels and schemas, and the
log reads back as the run the engine returns."""
from __future__ import annotations

import numpy as np
import pytest

from reference_solver.params import make_params

ENGINES = {"reference": "reference_solver.engine", "mujoco": "vcrw_mj.engine"}


def _channels(path):
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    return {c.topic: s.schemas[c.schema_id].name for c in s.channels.values()}


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    from vcrw_mj.cli import main
    out = {}
    folder = tmp_path_factory.mktemp("engines")
    for engine in ENGINES:
        log, video = folder / f"{engine}.mcap", folder / f"{engine}.mp4"
        rc = main(["simulate", "vcrw1", "--engine", engine, "--duration", "2",
                   "--log", str(log), "--log-rate", "full", "--video", str(video), "--json"])
        assert rc == 0
        out[engine] = (log, video)
    return out


@pytest.mark.parametrize("engine", ENGINES)
def test_cli_log_reads_back_as_the_engine_run(logs, engine):
    import importlib

    from vcrw_mj.outputs.mcap_log import read_log, read_metadata
    run = importlib.import_module(ENGINES[engine]).simulate("vcrw1", make_params("vcrw1"), 2.0)
    back = read_log(logs[engine][0])
    meta = read_metadata(logs[engine][0])
    assert back.engine == engine and meta["vcrw.run"]["engine"] == engine
    # MuJoCo's contact settings travel with its logs; the exact model has none.
    if engine == "mujoco":
        from vcrw_mj.engine.contact import DEFAULT
        assert meta["vcrw.contact"]["version"] == DEFAULT.version
    else:
        assert "vcrw.contact" not in meta
    for name in ("t", "q", "qd", "foot_force", "spring_length", "spring_force"):
        np.testing.assert_array_equal(getattr(back.trajectory, name),
                                      getattr(run.trajectory, name), err_msg=name)
    assert back.steps == run.steps and back.failure == run.failure
    assert back.trajectory.events == run.trajectory.events
    assert len(back.steps) >= 3


def test_both_engines_write_the_same_channels(logs):
    from test_video import read_video
    chans = {e: _channels(logs[e][0]) for e in ENGINES}
    assert chans["reference"] == chans["mujoco"]
    for engine in ENGINES:
        meta, frames = read_video(logs[engine][1])
        assert meta["codec"] == "h264" and len(frames) == 61


@pytest.mark.parametrize("engine", ENGINES)
def test_default_log_rate_keeps_the_first_sample_of_each_interval(tmp_path, engine):
    """At the default --log-rate the dense samples are the engine's own, bit for bit:
    the first sample of every 1/LOG_RATE_HZ interval; steps and events are all there."""
    import importlib

    from vcrw_mj.cli import main
    from vcrw_mj.outputs.mcap_log import LOG_RATE_HZ, read_log, read_metadata
    log = tmp_path / "run.mcap"
    assert main(["simulate", "vcrw2", "--engine", engine, "--duration", "3",
                 "--log", str(log)]) == 0
    run = importlib.import_module(ENGINES[engine]).simulate("vcrw2", make_params("vcrw2"), 3.0)
    back = read_log(log)
    tr = run.trajectory
    tick = np.floor(tr.t * LOG_RATE_HZ + 1e-9)
    first = np.concatenate(([True], tick[1:] > tick[:-1]))
    assert read_metadata(log)["vcrw.run"]["sample_rate"] == repr(LOG_RATE_HZ)
    assert len(back.trajectory.t) == int(3.0 * LOG_RATE_HZ) + 1
    for name in ("t", "q", "qd", "foot_force", "spring_length", "spring_force"):
        np.testing.assert_array_equal(getattr(back.trajectory, name),
                                      getattr(tr, name)[first], err_msg=name)
    assert back.steps == run.steps and back.trajectory.events == tr.events
