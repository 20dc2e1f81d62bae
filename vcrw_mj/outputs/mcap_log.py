"""MCAP logs of VCRW runs: one writer and one reader for both engines.

A log holds every sample of a Run's Trajectory, the gait events, steps and failure,
the run's description as MCAP metadata, and views for Foxglove: the walker as
well-known foxglove.* messages (the 3D panel shows it with no setup; see
foxglove_scene) and per-sample JSON channels for the plot panel. Both engines fill
the same Run record, hence write the same channels, and ``read_log`` turns any log
back into a Run.

Channels (topic: schema, encoding):

- /vcrw/samples: vcrw.SampleBlock (json): every sample, exactly: blocks of up to
  BLOCK_SAMPLES rows of float64 (base64, the JSON-schema way to carry bytes) with
  columns t, q, qd, foot_force (8 x [tangential, normal]), spring_length,
  spring_force (and u for VCRW3); this is what read_log reads
- /vcrw/state (vcrw.State: t, q, qd), /vcrw/foot_forces (vcrw.FootForces: fx along
  the slope, fz normal to it, in geometry.SPOKES order), /vcrw/springs (vcrw.Springs:
  length, tension, in geometry.SPRINGS order), /vcrw/control (vcrw.Control: VCRW3's
  u): one JSON message per sample at PLOT_RATE_HZ, PLOT_DIGITS significant digits,
  for plots (non-finite values as null)
- /vcrw/events: vcrw.Event (json): touchdown, liftoff, flag, failure
- /vcrw/steps: vcrw.Step (json): one per completed step, logged at its end
- /vcrw/failure: vcrw.Failure (json): why the walk ended, if it failed
- /vcrw/log: foxglove.Log: the events as text lines for the Log panel
- /tf: foxglove.FrameTransforms; /vcrw/scene/bodies and /vcrw/scene/springs:
  foxglove.SceneUpdate (protobuf, encoded by foxglove-sdk), at SCENE_RATE_HZ

Why blocks: MuJoCo walks 10 s (20 000 samples) in about 0.2 s, and printing the 57
numbers of every sample as JSON costs about three times that; base64 blocks cost a
tenth of it. The Foxglove views are what logging costs now: they are built in Python
at a fixed rate per simulated second (benchmarks/bench_logging.py measures it).

Metadata records: vcrw.run (model, engine, package version, log format, spoke and
spring names), vcrw.params (every parameter, repr of the float), vcrw.contact (the
engine's contact settings, when given), vcrw.terrain (on uneven ground: the profile,
reference_solver.terrain.Profile.describe), and vcrw.end (duration, wall time, samples,
status), written on close: a log without vcrw.end was cut short.

Samples go to disk as they come, in chunks of about CHUNK_SIZE bytes, so a writer
killed mid-way leaves a file that reads up to its last complete chunk. Values read
back bit for bit (NaN and infinities included).
"""
from __future__ import annotations

import base64
import binascii
import json
import math
import os
import time
import warnings
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np

from reference_solver.geometry import SPOKES, SPRING_NAMES, attachments, coordinate_count
from reference_solver.params import Params
from reference_solver.records import Event, Failure, Run, Step, Trajectory

TOPIC_SAMPLES = "/vcrw/samples"
TOPIC_STATE = "/vcrw/state"
TOPIC_FORCES = "/vcrw/foot_forces"
TOPIC_SPRINGS = "/vcrw/springs"
TOPIC_CONTROL = "/vcrw/control"
TOPIC_EVENTS = "/vcrw/events"
TOPIC_STEPS = "/vcrw/steps"
TOPIC_FAILURE = "/vcrw/failure"
TOPIC_LOG = "/vcrw/log"
TOPIC_TF = "/tf"
TOPIC_BODIES = "/vcrw/scene/bodies"
TOPIC_SPRING_LINES = "/vcrw/scene/springs"

#: Version of this channel layout, stored in vcrw.run; the reader refuses others.
LOG_FORMAT = "1"
#: Samples per vcrw.SampleBlock message (about 300 kB): a killed writer loses at most
#: the block it was filling and the chunk being written.
BLOCK_SAMPLES = 500
#: Target chunk size [bytes]. Chunks are not compressed: float64 samples hardly
#: compress, and zstd would triple the cost of logging.
CHUNK_SIZE = 512 * 1024
#: Rate of the per-sample JSON channels for Foxglove's plots [Hz] (the exact samples
#: are on /vcrw/samples; printing numbers is what logging costs).
PLOT_RATE_HZ = 30.0
#: Rate of the 3D-scene messages [Hz]: a video's frame rate; the exact samples are
#: on /vcrw/samples.
SCENE_RATE_HZ = 30.0
#: Period at which the static bodies are sent again [s], so seeking in Foxglove finds them.
BODIES_PERIOD_S = 1.0
#: Floor drawn in the 3D scene when the walk's extent is not known beforehand [m].
DEFAULT_FLOOR_X = (-2.0, 50.0)
#: Significant digits of the plot channels (viewing only; /vcrw/samples is exact).
PLOT_DIGITS = 9


class LogError(ValueError):
    """A file that is not a readable VCRW log: missing, not MCAP, corrupt, truncated."""


class PartialLogWarning(UserWarning):
    """The log ends early (its writer was interrupted); what it holds was read."""


def sample_layout(model: str, with_u: bool) -> dict[str, tuple[int, ...]]:
    """Columns of a sample row, in order, with the Trajectory shape of each field."""
    nq = coordinate_count(model)
    layout = {"t": (), "q": (nq,), "qd": (nq,), "foot_force": (8, 2),
              "spring_length": (8,), "spring_force": (8,)}
    if with_u:
        layout["u"] = ()
    return layout


# -- schemas --------------------------------------------------------------------------

def _arr(desc: str, item: str = "number") -> dict:
    return {"type": "array", "items": {"type": item}, "description": desc}


def _num(desc: str) -> dict:
    return {"type": "number", "description": desc}


def _str(desc: str = "") -> dict:
    return {"type": "string", "description": desc}


_T = {"type": "number", "description": "simulated time [s]"}
JSON_SCHEMAS: dict[str, tuple[str, dict]] = {
    TOPIC_SAMPLES: ("vcrw.SampleBlock", {
        "t_first": _T, "t_last": _T,
        "n": {"type": "integer", "description": "rows in this block"},
        "layout": {"type": "object", "description": "column groups in row order: name -> "
                   "shape (t, q, qd, foot_force [8 spokes x (tangential, normal)], "
                   "spring_length, spring_force, u)"},
        "dtype": {"type": "string", "description": "'<f8': little-endian float64"},
        "data": {"type": "string", "contentEncoding": "base64",
                 "description": "n rows, row-major"}}),
    TOPIC_STATE: ("vcrw.State", {
        "t": _T,
        "q": _arr("generalised coordinates [x1 z1 th1 ... x4 z4 th4 (x5 z5 th5)], x down "
                  "the slope, z normal to it, angles clockwise [m, rad]"),
        "qd": _arr("their time derivatives [m/s, rad/s]")}),
    TOPIC_FORCES: ("vcrw.FootForces", {
        "t": _T,
        "fx": _arr("floor force on each foot along the slope, spokes "
                   + " ".join(SPOKES) + " [N]"),
        "fz": _arr("floor force on each foot normal to the slope (0 off the floor) [N]")}),
    TOPIC_SPRINGS: ("vcrw.Springs", {
        "t": _T,
        "length": _arr("length of each element, " + " ".join(SPRING_NAMES) + " [m]"),
        "force": _arr("tension of each element (spring plus damper) [N]")}),
    TOPIC_CONTROL: ("vcrw.Control", {"t": _T, "u": _num("VCRW3 torque [N m]")}),
    TOPIC_EVENTS: ("vcrw.Event", {
        "t": _T, "kind": _str("touchdown, liftoff, flag or failure"),
        "spoke": _str("the foot concerned, if any"), "detail": _str()}),
    TOPIC_STEPS: ("vcrw.Step", {
        "t0": _num("touchdown that starts the step [s]"), "T": _num("step period [s]"),
        "S": _num("step length along x [m]"), "dls_fraction": _num("double support share"),
        "peak_normal_force": _num("[N]"), "peak_friction_ratio": _num("|F_t/F_n|"),
        "stance": _str("spoke that landed at t0"),
        "flags": _arr("departures from the nominal sequence", "string"),
        "energy_input": _num("VCRW3: integral of |u (th1' - th5')| dt [J]")}),
    TOPIC_FAILURE: ("vcrw.Failure", {
        "reason": _str("records.FAILURE_REASONS"), "t": _T,
        "step": {"type": "integer", "description": "steps completed before it"},
        "contact": _arr("spokes in contact", "string"), "detail": _str()}),
}
#: Non-finite numbers are written as null on the JSON channels (JSON has no NaN).


def _schema(topic: str):
    import foxglove
    name, props = JSON_SCHEMAS[topic]
    body = {"title": name, "type": "object", "properties": props}
    return foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(body).encode())


def _jsonable(v):
    """Non-finite floats become null (JSON has no NaN); containers are walked."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    return v


def _dumps(d: dict) -> bytes:
    return json.dumps(_jsonable(d), allow_nan=False).encode()


def _ns(t: float) -> int:
    return max(0, int(round(t * 1e9)))


def _settings(record) -> dict:
    """Contact settings as a dict, from a dict, a dataclass or an object with as_dict."""
    if hasattr(record, "as_dict"):
        return record.as_dict()
    if is_dataclass(record):
        return asdict(record)
    return dict(record)


def _strings(record: dict) -> dict[str, str]:
    """MCAP metadata holds strings: numbers and structures go in as JSON text."""
    return {str(k): v if isinstance(v, str) else json.dumps(_jsonable(v))
            for k, v in record.items()}


def _ticks(t: np.ndarray, rate: float, last: int) -> tuple[np.ndarray, int]:
    """Indices of the first sample in each new 1/rate interval after tick ``last``."""
    k = np.floor(t * rate + 1e-9).astype(np.int64)
    prev = np.concatenate([[last], k[:-1]])
    idx = np.nonzero(k > np.maximum.accumulate(prev))[0]
    return idx, (int(k[idx[-1]]) if len(idx) else last)


# -- writer ---------------------------------------------------------------------------

class LogWriter:
    """Streams a run into an MCAP file as it is produced.

    Call ``samples`` with consecutive blocks of samples (any size), ``event``, ``step``
    and ``failure`` as they happen, then ``close``; or use it as a context manager.
    ``contact`` (the engine's contact settings: dict or dataclass) and ``metadata``
    (more named metadata records) are the hooks for what an engine wants to add.
    ``plot_rate=None`` writes every sample on the plot channels too (slow);
    ``plot_rate=0`` and ``scene_rate=0`` leave out the plot channels and the 3D scene,
    the two views that cost most to build (the log then reads back the same).
    """

    def __init__(self, path: str | Path, model: str, engine: str, params: dict, *,
                 with_u: bool | None = None, contact=None,
                 metadata: dict[str, dict] | None = None,
                 floor_x: tuple[float, float] = DEFAULT_FLOOR_X,
                 plot_rate: float | None = PLOT_RATE_HZ, scene_rate: float = SCENE_RATE_HZ,
                 chunk_size: int = CHUNK_SIZE, terrain=None):
        import foxglove
        from foxglove.channels import (FrameTransformsChannel, LogChannel,
                                       SceneUpdateChannel)
        from foxglove.mcap import MCAPWriteOptions

        from vcrw_mj.version import __version__
        from .foxglove_scene import WalkerScene

        self.model, self.nq = model, coordinate_count(model)
        self.with_u = (model == "vcrw3") if with_u is None else with_u
        self.layout = sample_layout(model, self.with_u)
        self._p = Params().with_values(**params)
        self._scene = WalkerScene(model, self._p, floor_x, terrain)
        self._plot_rate, self._scene_rate = plot_rate, scene_rate
        self._ctx = foxglove.Context()
        self._mcap = foxglove.open_mcap(
            str(path), allow_overwrite=True, context=self._ctx,
            writer_options=MCAPWriteOptions(compression=None, chunk_size=chunk_size))
        self._mcap.write_metadata("vcrw.run", {
            "model": model, "engine": engine, "version": __version__,
            "log_format": LOG_FORMAT, "nq": str(self.nq),
            "spokes": " ".join(SPOKES), "springs": " ".join(SPRING_NAMES),
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        self._mcap.write_metadata("vcrw.params",
                                  {k: repr(float(v)) for k, v in self._p.as_dict(model).items()})
        if contact is not None:
            self._mcap.write_metadata("vcrw.contact", _strings(_settings(contact)))
        if terrain is not None and not terrain.flat:
            self._mcap.write_metadata("vcrw.terrain", terrain.describe())
        for name, record in (metadata or {}).items():
            self._mcap.write_metadata(name, _strings(record))

        self._ch = {t: foxglove.Channel(t, schema=_schema(t), message_encoding="json",
                                        context=self._ctx) for t in JSON_SCHEMAS}
        self._tf = FrameTransformsChannel(TOPIC_TF, context=self._ctx)
        self._bodies = SceneUpdateChannel(TOPIC_BODIES, context=self._ctx)
        self._lines = SceneUpdateChannel(TOPIC_SPRING_LINES, context=self._ctx)
        self._log = LogChannel(TOPIC_LOG, context=self._ctx)
        self._plot_tick = self._scene_tick = self._bodies_tick = -1
        self._pending: list[np.ndarray] = []
        self._n_pending = 0
        self.n_samples = 0
        self.last_t: float | None = None
        self._closed = False
        self._plot_fmt = self._plot_template("%%.%dg" % PLOT_DIGITS)
        self._plot_fmt_s = self._plot_template("%s")

    def __enter__(self) -> "LogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _plot_template(self, f: str) -> str:
        """One printf template for a sample's plot messages, joined by newlines, over
        the sample's row."""
        def nums(n):
            return ",".join([f] * n)
        lines = ['{"t":%s,"q":[%s],"qd":[%s]}' % (f, nums(self.nq), nums(self.nq)),
                 '{"t":%s,"fx":[%s],"fz":[%s]}' % (f, nums(8), nums(8)),
                 '{"t":%s,"length":[%s],"force":[%s]}' % (f, nums(8), nums(8))]
        if self.with_u:
            lines.append('{"t":%s,"u":%s}' % (f, f))
        return "\n".join(lines)

    def samples(self, t, q, qd, foot_force, spring_length, spring_force, u=None) -> None:
        """Append a block of consecutive samples (shapes as in Trajectory)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = len(t)
        if n == 0:
            return
        if (u is not None) != self.with_u:
            raise ValueError(f"this log {'needs' if self.with_u else 'takes no'} control u")
        cols = [t[:, None], np.reshape(q, (n, self.nq)), np.reshape(qd, (n, self.nq)),
                np.reshape(foot_force, (n, 16)), np.reshape(spring_length, (n, 8)),
                np.reshape(spring_force, (n, 8))]
        if u is not None:
            cols.append(np.reshape(u, (n, 1)))
        table = np.hstack(cols).astype("<f8", copy=False)
        self._pending.append(table)
        self._n_pending += n
        while self._n_pending >= BLOCK_SAMPLES:
            self._flush_block(BLOCK_SAMPLES)
        if self._plot_rate is None:
            self._write_plots(table, np.arange(n))
        elif self._plot_rate > 0:
            idx, self._plot_tick = _ticks(t, self._plot_rate, self._plot_tick)
            self._write_plots(table, idx)
        idx = []
        if self._scene_rate > 0:
            idx, self._scene_tick = _ticks(t, self._scene_rate, self._scene_tick)
        if len(idx):   # python floats and one vectorised geometry call: per-frame
            q_sel, t_sel = table[idx, 1:1 + self.nq], t[idx]    # numpy costs add up
            ok = (np.isfinite(q_sel).all(axis=1) & np.isfinite(t_sel)).tolist()
            ends = attachments(q_sel[:, :12], self._p).tolist()
            for k, (tk, qk) in enumerate(zip(t_sel.tolist(), q_sel.tolist())):
                if ok[k]:
                    self._write_scene(tk, qk, ends[k])
        self.n_samples += n
        self.last_t = float(t[-1])

    def _flush_block(self, n: int) -> None:
        rows = np.concatenate(self._pending) if len(self._pending) > 1 else self._pending[0]
        block, rest = rows[:n], rows[n:]
        self._pending = [rest] if len(rest) else []
        self._n_pending = len(rest)
        head = json.dumps({"t_first": _jsonable(float(block[0, 0])),
                           "t_last": _jsonable(float(block[-1, 0])), "n": len(block),
                           "layout": self.layout, "dtype": "<f8"})
        data = binascii.b2a_base64(memoryview(np.ascontiguousarray(block)).cast("B"),
                                   newline=False)
        msg = b"".join((head[:-1].encode(), b',"data":"', data, b'"}'))
        t0 = block[0, 0]
        self._ch[TOPIC_SAMPLES].log(msg, log_time=_ns(t0) if math.isfinite(t0) else 0)

    def _write_plots(self, table: np.ndarray, idx: np.ndarray) -> None:
        nq = self.nq
        # plot rows: t, q, qd, fx(8), fz(8), length, force (and u), with t repeated
        ff = table[:, 1 + 2 * nq:17 + 2 * nq].reshape(-1, 8, 2)
        sel = table[idx]
        parts = [sel[:, :1 + 2 * nq], sel[:, :1], ff[idx, :, 0], ff[idx, :, 1], sel[:, :1],
                 sel[:, 17 + 2 * nq:33 + 2 * nq]]
        if self.with_u:
            parts += [sel[:, :1], sel[:, 33 + 2 * nq:]]
        rows = np.hstack(parts)
        topics = [self._ch[TOPIC_STATE], self._ch[TOPIC_FORCES], self._ch[TOPIC_SPRINGS]]
        if self.with_u:
            topics.append(self._ch[TOPIC_CONTROL])
        if np.isfinite(rows).all():        # one '%' for all rows: printing is the cost
            text = "\n".join([self._plot_fmt] * len(rows)) % tuple(rows.ravel().tolist())
        else:
            digits = "%%.%dg" % PLOT_DIGITS
            text = "\n".join(self._plot_fmt_s % tuple(
                digits % v if math.isfinite(v) else "null" for v in row) for row in rows.tolist())
        lines = text.split("\n")
        nt = len(topics)
        for i, t in enumerate(rows[:, 0].tolist()):
            ns = _ns(t) if math.isfinite(t) else 0
            for k in range(nt):
                topics[k].log(lines[i * nt + k], log_time=ns)

    def _write_scene(self, t: float, q: list[float], ends: list[list[float]]) -> None:
        ns = _ns(t)
        tick = math.floor(t / BODIES_PERIOD_S + 1e-9)
        if tick > self._bodies_tick:
            self._bodies_tick = tick
            self._bodies.log(self._scene.bodies(t), log_time=ns)
            self._tf.log(self._scene.static_transforms(t), log_time=ns)
        self._tf.log(self._scene.transforms(t, q), log_time=ns)
        self._lines.log(self._scene.springs(t, ends), log_time=ns)

    def event(self, ev: Event) -> None:
        from foxglove.messages import Log, LogLevel

        from .foxglove_scene import stamp
        ns = _ns(ev.t)
        self._ch[TOPIC_EVENTS].log(_dumps({"t": ev.t, "kind": ev.kind, "spoke": ev.spoke,
                                           "detail": ev.detail}), log_time=ns)
        level = {"failure": LogLevel.Error, "flag": LogLevel.Warning}.get(ev.kind, LogLevel.Info)
        text = f"{ev.kind} {ev.spoke}".strip() + (f": {ev.detail}" if ev.detail else "")
        self._log.log(Log(timestamp=stamp(ev.t), level=level, message=text, name="vcrw"),
                      log_time=ns)

    def step(self, st: Step) -> None:
        self._ch[TOPIC_STEPS].log(_dumps(asdict(st)), log_time=_ns(st.t0 + st.T))

    def failure(self, f: Failure) -> None:
        self._ch[TOPIC_FAILURE].log(_dumps(f.to_json()), log_time=_ns(f.t))

    def close(self, *, duration: float | None = None, wall_time_s: float | None = None,
              status: str | None = None) -> None:
        """Write the last block and vcrw.end, and finish the file (summary, footer)."""
        if self._closed:
            return
        self._closed = True
        if self._n_pending:
            self._flush_block(self._n_pending)
        end = {"samples": str(self.n_samples),
               "duration": repr(float(duration if duration is not None
                                      else (self.last_t or 0.0)))}
        if wall_time_s is not None:
            end["wall_time_s"] = repr(float(wall_time_s))
        if status is not None:
            end["status"] = status
        self._mcap.write_metadata("vcrw.end", end)
        self._mcap.close()


#: Samples handed to the writer at a time by write_run (events go in between).
WRITE_BLOCK = 2000


def write_run(run: Run, path: str | Path, *, contact=None,
              metadata: dict[str, dict] | None = None,
              plot_rate: float | None = PLOT_RATE_HZ,
              scene_rate: float = SCENE_RATE_HZ) -> None:
    """Write a finished Run (trajectory, events, steps, failure) to ``path``.

    ``contact`` defaults to the run's ``contact`` attribute when an engine sets one;
    the rest is as for LogWriter.
    """
    tr = run.trajectory
    if tr is None:
        raise ValueError("write_run needs a Run with its trajectory")
    contact = contact if contact is not None else run.contact
    x = tr.q[:, 0:12:3]
    finite = x[np.isfinite(x)]
    floor_x = ((float(finite.min()) - 2.0, float(finite.max()) + 2.0) if finite.size
               else DEFAULT_FLOOR_X)
    from .progress import progress
    timed = sorted(
        [(e.t, 0, e) for e in tr.events] + [(s.t0 + s.T, 1, s) for s in run.steps]
        + ([(run.failure.t, 2, run.failure)] if run.failure is not None else []),
        key=lambda item: (item[0], item[1]))
    with LogWriter(path, run.model, run.engine, run.params, with_u=tr.u is not None,
                   contact=contact, metadata=metadata, floor_x=floor_x,
                   plot_rate=plot_rate, scene_rate=scene_rate,
                   terrain=run.terrain) as w:
        k, n = 0, len(tr.t)
        with progress(total=n, desc="writing log", unit="sample") as bar:
            for i0 in range(0, n, WRITE_BLOCK):
                i1 = min(n, i0 + WRITE_BLOCK)
                while k < len(timed) and timed[k][0] <= tr.t[i0]:
                    _emit(w, timed[k][2])
                    k += 1
                w.samples(tr.t[i0:i1], tr.q[i0:i1], tr.qd[i0:i1], tr.foot_force[i0:i1],
                          tr.spring_length[i0:i1], tr.spring_force[i0:i1],
                          None if tr.u is None else tr.u[i0:i1])
                bar.update(i1 - i0)
        for _, _, rec in timed[k:]:
            _emit(w, rec)
        w.close(duration=run.duration, wall_time_s=run.wall_time_s,
                status="failed" if run.failure is not None else "walking")


def _emit(w: LogWriter, rec) -> None:
    if isinstance(rec, Event):
        w.event(rec)
    elif isinstance(rec, Step):
        w.step(rec)
    else:
        w.failure(rec)


# -- reader ---------------------------------------------------------------------------

MCAP_MAGIC = b"\x89MCAP0\r\n"


class _StrictFile:
    """A file whose reads past its end raise EndOfFile. The mcap stream reader would
    otherwise take a short read for a whole record, or try to allocate the placeholder
    length (2^64 - 1) that a chunk still being written carries."""

    def __init__(self, f):
        self._f = f
        self._size = os.fstat(f.fileno()).st_size

    def read(self, n: int = -1) -> bytes:
        from mcap.exceptions import EndOfFile
        if n > self._size - self._f.tell():
            raise EndOfFile()
        return self._f.read(n)


class _Scan:
    """Everything in a log, by topic, plus whether it ended cleanly."""

    def __init__(self):
        self.metadata: dict[str, dict[str, str]] = {}
        self.payloads: dict[str, list[bytes]] = {}
        self.truncated = False


def _scan(path: str | Path, topics: set[str] | None = None) -> _Scan:
    from mcap.exceptions import EndOfFile
    from mcap.records import Channel, Footer, Message, Metadata
    from mcap.stream_reader import StreamReader

    out = _Scan()
    channel_topic: dict[int, str] = {}
    try:
        f = open(path, "rb")
    except OSError as e:
        raise LogError(f"cannot read log {path}: {e.strerror}") from None
    with f:
        head = f.read(len(MCAP_MAGIC))
        if not head:
            raise LogError(f"{path} is empty")
        if not MCAP_MAGIC.startswith(head):
            raise LogError(f"{path} is not an MCAP file (it does not start with the MCAP magic)")
        f.seek(0)
        reader = StreamReader(_StrictFile(f), validate_crcs=True, record_size_limit=None)
        ended = False
        try:
            for rec in reader.records:
                if isinstance(rec, Message):
                    topic = channel_topic.get(rec.channel_id)
                    if topics is None or topic in topics:
                        out.payloads.setdefault(topic, []).append(rec.data)
                elif isinstance(rec, Channel):
                    channel_topic[rec.id] = rec.topic
                elif isinstance(rec, Metadata):
                    out.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Footer):
                    ended = True
        except EndOfFile:
            out.truncated = True
        except Exception as e:  # mcap, struct, zstd and unicode errors alike: corrupt input
            raise LogError(f"{path} is not a valid MCAP log (corrupt or not MCAP): "
                           f"{str(e) or type(e).__name__}") from None
        if not ended:
            out.truncated = True
    return out


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The log's metadata records by name (vcrw.run, vcrw.params, vcrw.contact, vcrw.end)."""
    return _scan(path, topics=set()).metadata


def _parse(payloads: list[bytes]) -> list[dict]:
    """All messages of a topic in one json.loads (far faster than one call each)."""
    if not payloads:
        return []
    return json.loads(b"[" + b",".join(payloads) + b"]")


def _nan(v):
    return math.nan if v is None else v


def _sample_table(blocks: list[dict], ncols: int) -> np.ndarray:
    """The rows of all sample blocks, in order, as one (N, ncols) float64 array."""
    parts = []
    for b in blocks:
        if b.get("dtype") != "<f8":
            raise LogError(f"sample block has dtype {b.get('dtype')!r}, expected '<f8'")
        rows = np.frombuffer(base64.b64decode(b["data"], validate=True), dtype="<f8")
        if rows.size != b["n"] * ncols:
            raise LogError(f"sample block holds {rows.size} values, expected "
                           f"{b['n']} x {ncols}")
        parts.append(rows.reshape(b["n"], ncols))
    return np.concatenate(parts) if parts else np.zeros((0, ncols))


def read_log(path: str | Path, *, allow_partial: bool = True) -> Run:
    """Load a log written by either engine back into a Run (same Trajectory layout).

    A log whose writer was interrupted reads up to its last complete chunk, with a
    PartialLogWarning (``allow_partial=False`` makes that a LogError); anything that is
    not a readable VCRW log raises LogError.
    """
    scan = _scan(path, topics={TOPIC_SAMPLES, TOPIC_EVENTS, TOPIC_STEPS, TOPIC_FAILURE})
    meta = scan.metadata
    if "vcrw.run" not in meta:
        if scan.truncated and not scan.payloads:
            raise LogError(f"{path} is truncated before its first complete record "
                           "(the writer stopped at once, or this is not a VCRW log)")
        raise LogError(f"{path} is an MCAP file but not a VCRW log (no vcrw.run metadata)")
    info = meta["vcrw.run"]
    if info.get("log_format") != LOG_FORMAT:
        raise LogError(f"{path} has log format {info.get('log_format')!r}; this version "
                       f"reads format {LOG_FORMAT}")
    model, engine = info["model"], info["engine"]
    try:
        blocks = _parse(scan.payloads.get(TOPIC_SAMPLES, []))
        events = _parse(scan.payloads.get(TOPIC_EVENTS, []))
        steps = _parse(scan.payloads.get(TOPIC_STEPS, []))
        failures = _parse(scan.payloads.get(TOPIC_FAILURE, []))
        layout = {k: tuple(v) for k, v in blocks[0]["layout"].items()} if blocks else \
            sample_layout(model, model == "vcrw3")
        if blocks and any({k: tuple(v) for k, v in b["layout"].items()} != layout
                          for b in blocks):
            raise LogError("sample blocks differ in layout")
        widths = [int(np.prod(s)) for s in layout.values()]
        table = _sample_table(blocks, sum(widths))
        cols, at = {}, 0
        for (name, shape), w in zip(layout.items(), widths):
            cols[name] = np.ascontiguousarray(table[:, at:at + w]).reshape((len(table),) + shape)
            at += w
        traj = Trajectory(model=model, engine=engine, t=cols["t"], q=cols["q"],
                          qd=cols["qd"], foot_force=cols["foot_force"],
                          spring_length=cols["spring_length"],
                          spring_force=cols["spring_force"], u=cols.get("u"),
                          events=[Event(**e) for e in events])
        step_list = [_step(s) for s in steps]
        failure = None
        if failures:
            fd = failures[-1]
            failure = Failure(reason=fd["reason"], t=_nan(fd["t"]), step=fd["step"],
                              contact=tuple(fd.get("contact", ())), detail=fd.get("detail", ""))
        end = meta.get("vcrw.end", {})
        params = {k: float(v) for k, v in meta.get("vcrw.params", {}).items()}
        n = len(traj.t)
        duration = float(end["duration"]) if "duration" in end else \
            (float(traj.t[-1]) if n else 0.0)
        wall = float(end.get("wall_time_s", 0.0))
        terrain = None
        if "vcrw.terrain" in meta:
            from reference_solver.errors import InputError
            from reference_solver.terrain import from_description
            try:
                terrain = from_description(meta["vcrw.terrain"])
            except InputError as e:
                raise LogError(str(e)) from None
        if "samples" in end and int(end["samples"]) != n:
            raise LogError(f"inconsistent: vcrw.end counts {end['samples']} samples, "
                           f"the blocks hold {n}")
    except LogError as e:
        raise LogError(f"{path}: {e}") from None
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise LogError(f"{path} has a record that does not match its schema: {e!r}") from None
    if scan.truncated:
        if n == 0:
            raise LogError(f"{path} is truncated before its first complete block of samples "
                           "(its writer was interrupted at the start)")
        if not allow_partial:
            raise LogError(f"{path} is truncated (its writer was interrupted after {n} samples)")
        warnings.warn(PartialLogWarning(
            f"{path} ends early (its writer was interrupted): read {n} samples up to "
            f"t = {traj.t[-1]:.4g} s"), stacklevel=2)
    return Run(model=model, engine=engine, params=params, trajectory=traj, steps=step_list,
               failure=failure, duration=duration, wall_time_s=wall, terrain=terrain)


def _step(d: dict) -> Step:
    floats = {"t0", "T", "S", "dls_fraction", "peak_normal_force", "peak_friction_ratio"}
    return Step(**{k: (_nan(v) if k in floats else v) for k, v in d.items()})
