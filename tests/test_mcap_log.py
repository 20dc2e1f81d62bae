"""MCAP logs: round trip, Foxglove schemas, metadata, killed writers, bad files.

Until the engines land these tests log a synthetic run (``synthetic_run``): a rigid
eight-spoke wheel rolling down the slope. The log format does not depend on where the
numbers come from, only on the Run record's layout.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

from reference_solver.geometry import SPOKES, default_start, feet, spring_lengths
from reference_solver.params import make_params
from reference_solver.records import Event, Failure, Run, Step, Trajectory


def synthetic_run(model: str = "vcrw1", duration: float = 2.0, dt: float = 1e-3,
                  engine: str = "reference", failure: bool = False) -> Run:
    """A rigid wheel rolling at omega0 from the default start (not a physical gait:
    the centre moves on a straight line), with forces and events derived from it."""
    p = make_params(model)
    q0, qd0 = default_start(model, p)
    t = np.arange(0.0, duration + dt / 2, dt)
    w = p.omega0
    q = np.repeat(q0[None], len(t), axis=0)
    qd = np.repeat(qd0[None], len(t), axis=0)
    for i in range(4):
        q[:, 3 * i] = q0[3 * i] + p.L * w * t
        q[:, 3 * i + 2] = q0[3 * i + 2] + w * t
    if model == "vcrw3":
        q[:, 12] = q[:, 0] + p.d5 * np.sin(q[:, 14])
    lengths = spring_lengths(q, p)
    force = p.k * (lengths - p.L0)
    ff = np.zeros((len(t), 8, 2))
    low = np.argmin(feet(q, p)[..., 1], axis=1)
    ff[np.arange(len(t)), low, 1] = 4 * p.m * p.g * math.cos(p.slope)
    ff[np.arange(len(t)), low, 0] = -4 * p.m * p.g * math.sin(p.slope)
    u = np.sin(t) if model == "vcrw3" else None
    step_T = (math.pi / 4) / w
    events, steps = [], []
    k, t0 = 1, step_T / 2
    while t0 < duration:
        events.append(Event(t=t0, kind="touchdown", spoke=SPOKES[k % 8]))
        events.append(Event(t=t0 + 0.01, kind="liftoff", spoke=SPOKES[(k - 1) % 8]))
        if t0 + step_T < duration:
            steps.append(Step(t0=t0, T=step_T, S=p.L * math.pi / 4, dls_fraction=0.01 * k,
                              peak_normal_force=40.0, peak_friction_ratio=0.1,
                              stance=SPOKES[k % 8], flags=["fore_lift"] if k == 2 else []))
        k, t0 = k + 1, t0 + step_T
    fail = None
    if failure:
        fail = Failure(reason="stopped", t=duration, step=len(steps), contact=("1A",),
                       detail="synthetic")
        events.append(Event(t=duration, kind="failure", detail="stopped"))
    traj = Trajectory(model=model, engine=engine, t=t, q=q, qd=qd, foot_force=ff,
                      spring_length=lengths, spring_force=force, u=u, events=events)
    return Run(model=model, engine=engine, params=p.as_dict(model), trajectory=traj,
               steps=steps, failure=fail, duration=duration, wall_time_s=0.5)


def assert_same_run(a: Run, b: Run) -> None:
    """Equal to the bit: the log prints 17 significant digits."""
    assert (a.model, a.engine, a.params) == (b.model, b.engine, b.params)
    ta, tb = a.trajectory, b.trajectory
    for name in ("t", "q", "qd", "foot_force", "spring_length", "spring_force"):
        np.testing.assert_array_equal(getattr(ta, name), getattr(tb, name), err_msg=name)
    if ta.u is None:
        assert tb.u is None
    else:
        np.testing.assert_array_equal(ta.u, tb.u)
    assert ta.events == tb.events
    assert a.steps == b.steps
    assert a.failure == b.failure
    assert a.duration == b.duration and a.wall_time_s == b.wall_time_s


@pytest.mark.parametrize("model,failure", [("vcrw1", False), ("vcrw3", True)])
def test_round_trip_is_exact(tmp_path, model, failure):
    from vcrw_mj.outputs.mcap_log import read_log, write_run
    run = synthetic_run(model, duration=1.0, failure=failure)
    path = tmp_path / "run.mcap"
    write_run(run, path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a complete log reads without warning
        back = read_log(path)
    assert_same_run(run, back)


def test_non_finite_values_round_trip(tmp_path):
    """Samples are stored as float64 bytes: NaN and inf come back as they went in;
    the plot channels (JSON) show them as null."""
    from mcap.reader import make_reader
    from vcrw_mj.outputs.mcap_log import TOPIC_SPRINGS, TOPIC_STATE, read_log, write_run
    run = synthetic_run(duration=0.2)
    tr = run.trajectory
    tr.q[0, 2] = np.nan
    tr.spring_force[0, 3] = -np.inf
    write_run(run, tmp_path / "nan.mcap")
    back = read_log(tmp_path / "nan.mcap").trajectory
    np.testing.assert_array_equal(back.q, tr.q)
    np.testing.assert_array_equal(back.spring_force, tr.spring_force)
    with open(tmp_path / "nan.mcap", "rb") as f:
        first = {}
        for _, channel, message in make_reader(f).iter_messages(topics=[TOPIC_STATE,
                                                                         TOPIC_SPRINGS]):
            first.setdefault(channel.topic, json.loads(message.data))
    assert first[TOPIC_STATE]["q"][2] is None
    assert first[TOPIC_SPRINGS]["force"][3] is None


def test_plot_channels_hold_decimated_samples(tmp_path):
    """Per-sample JSON for Foxglove's plot panel, at PLOT_RATE_HZ, 9 significant digits."""
    from mcap.reader import make_reader
    from vcrw_mj.outputs import mcap_log
    run = synthetic_run("vcrw3", duration=1.0)
    tr = run.trajectory
    mcap_log.write_run(run, tmp_path / "plot.mcap")
    msgs: dict[str, list] = {}
    with open(tmp_path / "plot.mcap", "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(
                topics=[mcap_log.TOPIC_STATE, mcap_log.TOPIC_FORCES, mcap_log.TOPIC_SPRINGS,
                        mcap_log.TOPIC_CONTROL]):
            msgs.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
    expected = int(1.0 * mcap_log.PLOT_RATE_HZ) + 1        # t = 0, 1/rate, ..., 1 s
    assert {k: len(v) for k, v in msgs.items()} == {
        mcap_log.TOPIC_STATE: expected, mcap_log.TOPIC_FORCES: expected,
        mcap_log.TOPIC_SPRINGS: expected, mcap_log.TOPIC_CONTROL: expected}
    rtol = 10.0 ** (1 - mcap_log.PLOT_DIGITS)
    for ns, m in msgs[mcap_log.TOPIC_STATE]:
        i = int(np.argmin(abs(tr.t - m["t"])))
        assert ns == round(tr.t[i] * 1e9)
        np.testing.assert_allclose(m["q"], tr.q[i], rtol=rtol, atol=1e-300)
        np.testing.assert_allclose(m["qd"], tr.qd[i], rtol=rtol)
    _, m = msgs[mcap_log.TOPIC_FORCES][17]
    i = int(np.argmin(abs(tr.t - m["t"])))
    np.testing.assert_allclose(m["fz"], tr.foot_force[i, :, 1], rtol=rtol)
    np.testing.assert_allclose(m["fx"], tr.foot_force[i, :, 0], rtol=rtol)
    _, m = msgs[mcap_log.TOPIC_CONTROL][17]
    assert m["u"] == pytest.approx(tr.u[i], rel=rtol)


# -- a protobuf wire decoder driven by the file's own schema (no protobuf package) -----

def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def _fields(buf: bytes):
    """(field number, wire type, raw value) triples of one protobuf message."""
    i = 0
    while i < len(buf):
        key, i = _varint(buf, i)
        num, wt = key >> 3, key & 7
        if wt == 0:
            v, i = _varint(buf, i)
        elif wt == 1:
            v, i = buf[i:i + 8], i + 8
        elif wt == 2:
            n, i = _varint(buf, i)
            v, i = buf[i:i + n], i + n
        elif wt == 5:
            v, i = buf[i:i + 4], i + 4
        else:
            raise ValueError(f"wire type {wt}")
        yield num, wt, v


def _descriptors(fds: bytes) -> dict[str, dict[int, tuple[str, int, str]]]:
    """Message name -> {field number: (name, type, type name)} from a FileDescriptorSet."""
    out = {}
    for num, _, file in _fields(fds):                       # FileDescriptorSet.file = 1
        package = "".join(v.decode() for n, _, v in _fields(file) if n == 2)

        def walk(msg: bytes, prefix: str):
            name = prefix + "." + next(v.decode() for n, _, v in _fields(msg) if n == 1)
            table = {}
            for n, _, v in _fields(msg):
                if n == 2:                                   # DescriptorProto.field
                    f = {k: val for k, _, val in _fields(v)}
                    table[f[3]] = (f[1].decode(), f[5], f.get(6, b"").decode().lstrip("."))
                elif n == 3:                                 # nested_type
                    walk(v, name)
            out[name] = table
        for n, _, v in _fields(file):
            if n == 4:                                       # message_type
                walk(v, package)
    return out


def decode(buf: bytes, name: str, desc) -> dict:
    import struct
    msg: dict = {}
    for num, wt, v in _fields(buf):
        fname, ftype, tname = desc[name][num]
        if ftype == 11:
            val = [decode(v, tname, desc)]
        elif ftype == 9:
            val = [v.decode()]
        elif ftype == 12:
            val = [bytes(v)]
        elif ftype == 1:
            val = list(struct.unpack(f"<{len(v) // 8}d", v))
        elif ftype == 2:
            val = list(struct.unpack(f"<{len(v) // 4}f", v))
        elif wt == 2:                                        # packed varints
            val, i = [], 0
            while i < len(v):
                x, i = _varint(v, i)
                val.append(x)
        else:
            val = [v]
        msg.setdefault(fname, []).extend(val)
    return msg


def test_foxglove_schemas_and_messages_decode(tmp_path):
    from mcap.reader import make_reader
    from vcrw_mj.outputs import mcap_log
    run = synthetic_run(duration=1.0, failure=True)
    path = tmp_path / "scene.mcap"
    mcap_log.write_run(run, path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        by_topic = {c.topic: (summary.schemas[c.schema_id], c) for c in summary.channels.values()}
        assert by_topic[mcap_log.TOPIC_TF][0].name == "foxglove.FrameTransforms"
        assert by_topic[mcap_log.TOPIC_BODIES][0].name == "foxglove.SceneUpdate"
        assert by_topic[mcap_log.TOPIC_SPRING_LINES][0].name == "foxglove.SceneUpdate"
        assert by_topic[mcap_log.TOPIC_LOG][0].name == "foxglove.Log"
        # Channels appear with their first message: VCRW1 has no control torque.
        assert mcap_log.TOPIC_CONTROL not in by_topic
        for topic, (name, _) in mcap_log.JSON_SCHEMAS.items():
            if topic == mcap_log.TOPIC_CONTROL:
                continue
            schema, channel = by_topic[topic]
            assert (schema.name, schema.encoding, channel.message_encoding) == \
                (name, "jsonschema", "json")
        desc = {}
        for schema, _ in by_topic.values():
            if schema.encoding == "protobuf":
                desc.update(_descriptors(schema.data))
        msgs = {}
        for schema, channel, message in reader.iter_messages(
                topics=[mcap_log.TOPIC_TF, mcap_log.TOPIC_BODIES, mcap_log.TOPIC_SPRING_LINES]):
            msgs.setdefault(channel.topic, []).append(
                (message.log_time, decode(message.data, schema.name, desc)))
    p = make_params("vcrw1")
    tr = run.trajectory
    # one pose per 1/SCENE_RATE_HZ over 1 s of samples, the first at t = 0; the
    # constant world -> slope transform once a second, with the bodies
    tfs = [(ns, {x["child_frame_id"][0]: x for x in m["transforms"]})
           for ns, m in msgs[mcap_log.TOPIC_TF]]
    static = [f for _, f in tfs if "slope" in f]
    poses = [(ns, f) for ns, f in tfs if "slope" not in f]
    assert len(poses) == int(mcap_log.SCENE_RATE_HZ) + 1 and len(static) == 2
    assert static[0]["slope"]["parent_frame_id"] == ["world"]
    qy, qw = static[0]["slope"]["rotation"][0]["y"][0], static[0]["slope"]["rotation"][0]["w"][0]
    assert 2 * math.atan2(qy, qw) == pytest.approx(p.slope, abs=1e-12)
    t_ns, frames = poses[10]
    i = int(np.argmin(abs(tr.t - t_ns / 1e9)))
    assert set(frames) == {"limb1", "limb2", "limb3", "limb4"}
    assert all(f["parent_frame_id"] == ["slope"] for f in frames.values())
    limb2 = frames["limb2"]
    assert limb2["translation"][0]["x"] == [tr.q[i, 3]]
    assert limb2["translation"][0]["z"] == [tr.q[i, 4]]
    qy, qw = limb2["rotation"][0]["y"][0], limb2["rotation"][0]["w"][0]
    assert 2 * math.atan2(qy, qw) == pytest.approx(tr.q[i, 5], abs=1e-12)
    _, bodies = msgs[mcap_log.TOPIC_BODIES][0]
    ents = {e["id"][0]: e for e in bodies["entities"]}
    assert set(ents) == {"limb1", "limb2", "limb3", "limb4", "floor"}
    assert ents["limb1"]["cylinders"][0]["size"][0]["z"] == [2 * p.L]
    assert len(ents["limb1"]["spheres"]) == 2 and "cubes" in ents["floor"]
    assert len(msgs[mcap_log.TOPIC_BODIES]) == 2          # at t = 0 and t = 1 s
    _, springs = msgs[mcap_log.TOPIC_SPRING_LINES][10]
    pts = springs["entities"][0]["lines"][0]["points"]
    xz = np.array([[pt.get("x", [0.0])[0], pt.get("z", [0.0])[0]] for pt in pts])
    assert springs["entities"][0]["lines"][0]["type"] == [1]      # LINE_LOOP
    seg = np.linalg.norm(xz - np.roll(xz, -1, axis=0), axis=1)
    np.testing.assert_allclose(seg, tr.spring_length[i], rtol=1e-12)


def test_metadata_present(tmp_path):
    import vcrw_mj
    from vcrw_mj.outputs.mcap_log import read_metadata, write_run
    run = synthetic_run("vcrw3", duration=0.3, engine="mujoco")
    run.contact = {"solref": [0.001, 1.0], "cone": "elliptic", "foot_radius": 1e-5}
    write_run(run, tmp_path / "m.mcap", metadata={"vcrw.host": {"note": "test"}})
    meta = read_metadata(tmp_path / "m.mcap")
    assert meta["vcrw.run"]["model"] == "vcrw3"
    assert meta["vcrw.run"]["engine"] == "mujoco"
    assert meta["vcrw.run"]["version"] == vcrw_mj.__version__
    assert {k: float(v) for k, v in meta["vcrw.params"].items()} == run.params
    assert meta["vcrw.contact"] == {"solref": "[0.001, 1.0]", "cone": "elliptic",
                                    "foot_radius": "1e-05"}
    assert meta["vcrw.host"] == {"note": "test"}
    assert meta["vcrw.end"]["samples"] == str(len(run.trajectory.t))
    assert meta["vcrw.end"]["status"] == "walking"


KILLED_WRITER = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from test_mcap_log import synthetic_run
    from vcrw_mj.outputs.log_process import BackgroundLog
    from vcrw_mj.outputs.mcap_log import LogWriter
    run = synthetic_run(duration={duration!r}, dt={dt!r})
    tr = run.trajectory
    w = LogWriter({path!r}, run.model, run.engine, run.params)
    if {background!r}:
        w = BackgroundLog(w)
    for i in range(0, len(tr.t), {block!r}):
        j = i + {block!r}
        w.samples(tr.t[i:j], tr.q[i:j], tr.qd[i:j], tr.foot_force[i:j],
                  tr.spring_length[i:j], tr.spring_force[i:j])
        print(j, flush=True)
        if j >= {kill_at!r}:
            sys.stdin.readline()     # wait, mid-log, for the kill (never answered)
    print("finished", flush=True)
""")


@pytest.mark.parametrize("background", [False, True], ids=["in_process", "child_process"])
def test_killed_writer_is_readable_up_to_last_chunk(tmp_path, background):
    """A real writer process, SIGKILLed while logging: the file reads back as an exact
    prefix of what it wrote, and loses no more than a few chunks' worth (with the log
    written by a child process, the child dies with it, and the rows in the ring on
    their way to it are lost too)."""
    from vcrw_mj.outputs.log_process import RING_BYTES, background_available
    from vcrw_mj.outputs.mcap_log import (BLOCK_SAMPLES, CHUNK_SIZE, LogError, PartialLogWarning,
                                  read_log)
    if background and not background_available():
        pytest.skip("no os.fork on this platform: logs are written in process")
    path = tmp_path / "killed.mcap"
    duration, dt, block = 30.0, 1e-3, 100
    code = KILLED_WRITER.format(tests=os.path.dirname(__file__), duration=duration, dt=dt,
                                path=str(path), block=block, kill_at=8000,
                                background=background)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stdin=subprocess.PIPE, text=True)
    written = 0
    while written < 8000:            # the writer stops at 8000 samples until killed
        line = proc.stdout.readline()
        assert line and line.strip() != "finished", "writer ended before it was killed"
        written = int(line)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stdin.close()
    proc.stdout.close()
    assert written >= 8000
    with pytest.warns(PartialLogWarning, match="ends early"):
        back = read_log(path)
    full = synthetic_run(duration=duration, dt=dt).trajectory
    n = len(back.trajectory.t)
    # lost: the block being filled, and the chunk being written (before compression,
    # 57 float64 values and the views' share, about 500 bytes a sample), and the rows
    # still in the ring (57 float64 values a sample)
    in_flight = RING_BYTES // (57 * 8) if background else 0
    assert written - BLOCK_SAMPLES - CHUNK_SIZE // 450 - BLOCK_SAMPLES - in_flight <= n \
        < len(full.t)
    for name in ("t", "q", "qd", "foot_force", "spring_length", "spring_force"):
        np.testing.assert_array_equal(getattr(back.trajectory, name), getattr(full, name)[:n])
    with pytest.raises(LogError, match="truncated"):
        read_log(path, allow_partial=False)


@pytest.fixture(scope="module")
def good_log(tmp_path_factory):
    from vcrw_mj.outputs.mcap_log import write_run
    path = tmp_path_factory.mktemp("logs") / "good.mcap"
    write_run(synthetic_run(duration=3.0), path)
    return path


def _variant(src, dst, edit):
    data = bytearray(src.read_bytes())
    dst.write_bytes(bytes(edit(data)))
    return dst


def _first_chunk_offset(path) -> int:
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        return min(c.chunk_start_offset for c in make_reader(f).get_summary().chunk_indexes)


@pytest.mark.parametrize("case,message", [
    ("missing", "cannot read log"),
    ("empty", "is empty"),
    ("text", "not an MCAP file"),
    ("header_only", "truncated before"),
    ("flipped_chunk_byte", "not a valid MCAP"),
])
def test_bad_files_raise_one_clear_error(tmp_path, good_log, case, message):
    from vcrw_mj.outputs.mcap_log import LogError, read_log
    path = tmp_path / f"{case}.mcap"
    if case == "empty":
        path.write_bytes(b"")
    elif case == "text":
        path.write_text("t,x\n0,1\n")
    elif case == "header_only":
        _variant(good_log, path, lambda d: d[:20])
    elif case == "flipped_chunk_byte":
        at = _first_chunk_offset(good_log) + 200         # inside the compressed data

        def flip(d):
            d[at] ^= 0xFF
            return d
        _variant(good_log, path, flip)
    with pytest.raises(LogError, match=message) as err:
        read_log(path)
    assert "\n" not in str(err.value)


def test_truncated_file_reads_a_prefix(tmp_path, good_log):
    from vcrw_mj.outputs.mcap_log import LogError, PartialLogWarning, read_log
    full = read_log(good_log).trajectory
    path = _variant(good_log, tmp_path / "cut.mcap", lambda d: d[:len(d) // 2])
    with pytest.warns(PartialLogWarning):
        part = read_log(path).trajectory
    n = len(part.t)
    assert 0 < n < len(full.t)
    np.testing.assert_array_equal(part.q, full.q[:n])
    with pytest.raises(LogError):
        read_log(path, allow_partial=False)


def test_mcap_that_is_not_a_vcrw_log(tmp_path):
    from mcap.writer import Writer
    from vcrw_mj.outputs.mcap_log import LogError, read_log
    path = tmp_path / "other.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    with pytest.raises(LogError, match="not a VCRW log"):
        read_log(path)


def test_json_schemas_cover_the_records():
    """The step and failure schemas name every field of the shared records."""
    from dataclasses import fields
    from vcrw_mj.outputs.mcap_log import JSON_SCHEMAS, TOPIC_FAILURE, TOPIC_STEPS
    assert set(JSON_SCHEMAS[TOPIC_STEPS][1]) == {f.name for f in fields(Step)}
    assert set(JSON_SCHEMAS[TOPIC_FAILURE][1]) == {f.name for f in fields(Failure)}


def test_views_can_be_left_out(tmp_path):
    """Without plot channels and 3D scene the log still reads back the same run."""
    from vcrw_mj.outputs import mcap_log
    run = synthetic_run(duration=1.5, failure=True)
    path = tmp_path / "lean.mcap"
    mcap_log.write_run(run, path, plot_rate=0, scene_rate=0)
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert topics == {mcap_log.TOPIC_SAMPLES, mcap_log.TOPIC_EVENTS, mcap_log.TOPIC_STEPS,
                      mcap_log.TOPIC_FAILURE, mcap_log.TOPIC_LOG}
    assert_same_run(run, mcap_log.read_log(path))


# -- format 2: compressed chunks, protobuf sample blocks, rates, windows -------------

OLD_LOG = os.path.join(os.path.dirname(__file__), "data", "log_format1_vcrw3.mcap")


def test_old_format_log_reads_back(tmp_path):
    """A log written by the first format (tests/data/README.md says how) still reads,
    whole and by window, to the run it was written from."""
    from vcrw_mj.outputs.mcap_log import read_log, read_metadata
    assert read_metadata(OLD_LOG)["vcrw.run"]["log_format"] == "1"
    run = synthetic_run("vcrw3", duration=1.6, dt=0.01, failure=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert_same_run(run, read_log(OLD_LOG))
        part = read_log(OLD_LOG, start=0.5, end=0.9).trajectory
    keep = (run.trajectory.t >= 0.5) & (run.trajectory.t <= 0.9)
    np.testing.assert_array_equal(part.q, run.trajectory.q[keep])
    np.testing.assert_array_equal(part.u, run.trajectory.u[keep])


def _summary(path):
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        return make_reader(f).get_summary()


def test_chunks_are_compressed_and_blocks_decode_by_their_schema(tmp_path):
    """zstd chunks; the sample blocks are protobuf messages that decode by the schema
    stored in the file (as Foxglove decodes them) into the exact rows."""
    from mcap.reader import make_reader
    from vcrw_mj.outputs import mcap_log
    run = synthetic_run(duration=3.0)
    path = tmp_path / "run.mcap"
    mcap_log.write_run(run, path)
    s = _summary(path)
    assert {c.compression for c in s.chunk_indexes} == {"zstd"}
    assert sum(c.compressed_size for c in s.chunk_indexes) < \
        0.6 * sum(c.uncompressed_size for c in s.chunk_indexes)
    schema = next(s.schemas[c.schema_id] for c in s.channels.values()
                  if c.topic == mcap_log.TOPIC_SAMPLES)
    assert (schema.name, schema.encoding) == ("vcrw.SampleBlock", "protobuf")
    desc = _descriptors(schema.data)
    rows = []
    with open(path, "rb") as f:
        for _, _, m in make_reader(f).iter_messages(topics=[mcap_log.TOPIC_SAMPLES]):
            b = decode(m.data, "vcrw.SampleBlock", desc)
            n, ncols = b["n"][0], 1 + 12 + 12 + 16 + 8 + 8
            assert b["encoding"] == [mcap_log.SAMPLE_ENCODING] and n <= mcap_log.BLOCK_SAMPLES
            assert json.loads(b["layout"][0])["foot_force"] == [8, 2]
            # column by column, the eight bytes of each value transposed
            raw = np.frombuffer(b["data"][0], np.uint8).reshape(ncols, 8, n)
            block = np.ascontiguousarray(raw.transpose(0, 2, 1)).view("<f8").reshape(ncols, n).T
            assert block[0, 0] == b["t_first"][0] and block[-1, 0] == b["t_last"][0]
            assert b["t_last"][0] - b["t_first"][0] < mcap_log.BLOCK_SECONDS
            rows.append(block)
    rows = np.concatenate(rows)
    tr = run.trajectory
    np.testing.assert_array_equal(rows[:, 0], tr.t)
    np.testing.assert_array_equal(rows[:, 1:13], tr.q)
    np.testing.assert_array_equal(rows[:, 25:41].reshape(-1, 8, 2), tr.foot_force)


def test_sample_rate_keeps_the_first_sample_of_each_interval(tmp_path):
    from vcrw_mj.outputs.mcap_log import read_log, read_metadata, write_run
    run = synthetic_run(duration=2.0, dt=1e-3)
    write_run(run, tmp_path / "r.mcap", sample_rate=40.0)
    back = read_log(tmp_path / "r.mcap")
    tr = run.trajectory
    k = np.floor(tr.t * 40.0 + 1e-9)
    first = np.concatenate(([True], k[1:] > k[:-1]))
    assert first.sum() == 81 and read_metadata(tmp_path / "r.mcap")["vcrw.run"]["sample_rate"] == "40.0"
    for name in ("t", "q", "qd", "foot_force", "spring_length", "spring_force"):
        np.testing.assert_array_equal(getattr(back.trajectory, name), getattr(tr, name)[first])
    assert back.steps == run.steps and back.trajectory.events == tr.events


@pytest.fixture(scope="module")
def long_log(tmp_path_factory):
    """60 s of samples at 1 kHz: about thirty chunks."""
    from vcrw_mj.outputs.mcap_log import write_run
    run = synthetic_run(duration=60.0, dt=1e-3)
    path = tmp_path_factory.mktemp("long") / "long.mcap"
    write_run(run, path)
    return run, path


def test_window_reads_only_its_chunks(long_log, monkeypatch):
    """read_log(start, end) returns exactly the samples, events and steps of the window
    and decompresses only the chunks that overlap it."""
    import mcap.reader
    from vcrw_mj.outputs.mcap_log import read_log
    run, path = long_log
    chunks = len(_summary(path).chunk_indexes)
    opened = []
    real = mcap.reader.breakup_chunk
    monkeypatch.setattr(mcap.reader, "breakup_chunk",
                        lambda chunk, **kw: opened.append(1) or real(chunk, **kw))
    part = read_log(path, start=30.25, end=32.5)
    assert chunks >= 40 and 0 < len(opened) <= 5
    tr = run.trajectory
    keep = (tr.t >= 30.25) & (tr.t <= 32.5)
    for name in ("t", "q", "qd", "foot_force", "spring_length", "spring_force"):
        np.testing.assert_array_equal(getattr(part.trajectory, name), getattr(tr, name)[keep])
    assert part.trajectory.events == [e for e in tr.events if 30.25 <= e.t <= 32.5]
    assert part.steps == [s for s in run.steps if 30.25 <= s.t0 + s.T <= 32.5]
    assert part.params == run.params and part.duration == run.duration


def test_channels_pick_what_is_read(long_log):
    from vcrw_mj.outputs.mcap_log import TOPIC_STEPS, read_log
    run, path = long_log
    back = read_log(path, channels=[TOPIC_STEPS])
    assert len(back.trajectory.t) == 0 and back.trajectory.q.shape == (0, 12)
    assert back.steps == run.steps and back.trajectory.events == []
    with pytest.raises(ValueError, match="unknown channel"):
        read_log(path, channels=["/tf"])


def test_killed_long_log_reads_by_window_without_its_summary(long_log, tmp_path):
    """Without a footer (a killed writer) the window is found by reading the chunks
    in order: the same samples, with the partial warning."""
    from vcrw_mj.outputs.mcap_log import PartialLogWarning, read_log
    run, path = long_log
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(len(data) * 0.8)])
    with pytest.warns(PartialLogWarning):
        part = read_log(cut, start=20.0, end=21.0).trajectory
    tr = run.trajectory
    keep = (tr.t >= 20.0) & (tr.t <= 21.0)
    np.testing.assert_array_equal(part.q, tr.q[keep])


def test_scene_batches_are_the_sdk_encoding(tmp_path):
    """The per-sample 3D messages are encoded in batches: byte for byte what
    foxglove-sdk's own messages encode to (zeros, the upper body and rw8's empty
    spring entity included), on channels with the SDK's schemas."""
    from foxglove.messages import FrameTransforms, SceneUpdate
    from vcrw_mj.outputs import mcap_log
    from vcrw_mj.outputs.foxglove_scene import SceneBatch, WalkerScene
    rng = np.random.default_rng(3)
    for model in ("vcrw1", "vcrw3", "rw8"):
        scene = WalkerScene(model, make_params(model), None)
        batch = SceneBatch(scene)
        n = 300
        t = np.concatenate([[0.0, 1.0, 2.5e-10], rng.uniform(0, 4000, n - 3)])
        q = rng.uniform(-3, 3, (n, 15 if model == "vcrw3" else 12))
        q[rng.random(q.shape) < 0.1] = 0.0
        ends = rng.uniform(-2, 2, (n, 8, 2))
        ends[rng.random(ends.shape) < 0.1] = 0.0
        poses, lines = batch.transforms(t, q), batch.springs(t, ends)
        for i in range(n):
            assert poses[i] == scene.transforms(float(t[i]), q[i].tolist()).encode()
            assert lines[i] == scene.springs(float(t[i]), ends[i].tolist()).encode()
    mcap_log.write_run(synthetic_run(duration=0.5), tmp_path / "r.mcap")
    s = _summary(tmp_path / "r.mcap")
    schemas = {c.topic: s.schemas[c.schema_id] for c in s.channels.values()}
    for topic, kind in ((mcap_log.TOPIC_TF, FrameTransforms),
                        (mcap_log.TOPIC_SPRING_LINES, SceneUpdate)):
        sdk = kind.get_schema()
        assert (schemas[topic].name, schemas[topic].encoding, schemas[topic].data) == \
            (sdk.name, sdk.encoding, sdk.data)


def test_plot_numbers_print_as_percent_8e():
    """The plot channels' fixed-width numbers read back as '%.8e' prints them."""
    from vcrw_mj.outputs.jsontext import WIDTH, Template, numbers
    rng = np.random.default_rng(5)
    v = np.concatenate([rng.standard_normal(20000) * 10.0 ** rng.integers(-300, 300, 20000),
                        [0.0, -0.0, 5e-324, 1.7976931348623157e308, 999.9999999999999,
                         9.9999999995, 123456789.5, -1.0, np.nan, np.inf, -np.inf]])
    text = numbers(v)
    assert text.shape == (len(v), WIDTH)
    line = Template("[" + ",".join(["%s"] * len(v)) + "]").fill(v[None])[0]
    assert line[1:1 + WIDTH].tobytes() == text[0].tobytes()
    back = json.loads(line.tobytes())
    fin = np.isfinite(v)
    assert [float("%.8e" % x) for x in v[fin]] == [x for x, ok in zip(back, fin) if ok]
    assert all(x is None for x, ok in zip(back, fin) if not ok)


def test_writer_that_gets_no_samples_writes_nothing(tmp_path):
    from vcrw_mj.outputs.mcap_log import LogWriter
    path = tmp_path / "none.mcap"
    w = LogWriter(path, "vcrw1", "reference", make_params("vcrw1").as_dict("vcrw1"))
    w.event(Event(0.0, "failure", "", "numerical"))
    w.close()
    assert not path.exists() and not w.opened
