"""MCAP logs of VCRW runs: one writer and one reader for both engines.

A log holds every sample of a Run's Trajectory on named JSON channels (so Foxglove's
plot and raw-message panels read them), the walker as Foxglove well-known protobuf
messages (so the 3D panel shows it with no setup; see foxglove_scene), the gait
events, steps and failure, and the run's description as MCAP metadata. Both engines
fill the same Run record, hence write the same channels, and ``read_log`` turns any
log back into a Run.

Channels (topic: schema, encoding):

- /vcrw/state: vcrw.State (json): t, q, qd in the paper's coordinates
- /vcrw/foot_forces: vcrw.FootForces (json): floor force on each foot, fx along the
  slope, fz normal to it, in geometry.SPOKES order
- /vcrw/springs: vcrw.Springs (json): length and tension of each element, in
  geometry.SPRINGS order
- /vcrw/control: vcrw.Control (json): VCRW3's torque u (VCRW3 only)
- /vcrw/events: vcrw.Event (json): touchdown, liftoff, flag, failure
- /vcrw/steps: vcrw.Step (json): one per completed step, logged at its end
- /vcrw/failure: vcrw.Failure (json): why the walk ended, if it failed
- /vcrw/log: foxglove.Log (protobuf): the events as text lines for the Log panel
- /tf: foxglove.FrameTransforms (protobuf); /vcrw/scene/bodies and
  /vcrw/scene/springs: foxglove.SceneUpdate (protobuf), at SCENE_RATE_HZ

Metadata records: vcrw.run (model, engine, package version, log format, coordinate
and spoke names), vcrw.params (every parameter, repr of the float), vcrw.contact (the
engine's contact settings, when given), and vcrw.end (duration, wall time, samples,
status), written on close: a log without vcrw.end was cut short.

Samples are written as they come, into zstd chunks of at most CHUNK_SIZE bytes
(uncompressed), so a writer killed mid-way leaves a file that reads up to its last
complete chunk. Numbers are printed with 17 significant digits: finite values read
back bit for bit; NaN and infinities are written as null and read back as NaN.
"""
from __future__ import annotations

import json
import math
import os
import time
import warnings
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np

from reference_solver.geometry import SPOKES, SPRING_NAMES, coordinate_count
from reference_solver.params import Params
from reference_solver.records import Event, Failure, Run, Step, Trajectory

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
#: Target uncompressed chunk size [bytes]: a killed writer loses at most about this much.
CHUNK_SIZE = 256 * 1024
#: Rate of the 3D-scene messages [Hz]: enough for smooth playback, far below the
#: sample rate of either engine (the numeric channels keep every sample).
SCENE_RATE_HZ = 60.0
#: Period at which the static bodies are sent again [s], so seeking in Foxglove finds them.
BODIES_PERIOD_S = 1.0
#: Floor drawn in the 3D scene when the walk's extent is not known beforehand [m].
DEFAULT_FLOOR_X = (-2.0, 50.0)


class LogError(ValueError):
    """A file that is not a readable VCRW log: missing, not MCAP, corrupt, truncated."""


class PartialLogWarning(UserWarning):
    """The log ends early (its writer was interrupted); what it holds was read."""


# -- schemas --------------------------------------------------------------------------

def _arr(desc: str) -> dict:
    return {"type": "array", "items": {"type": ["number", "null"]}, "description": desc}


_T = {"type": "number", "description": "simulated time [s]"}
JSON_SCHEMAS: dict[str, tuple[str, dict]] = {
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
    TOPIC_CONTROL: ("vcrw.Control", {
        "t": _T, "u": {"type": ["number", "null"], "description": "VCRW3 torque [N m]"}}),
    TOPIC_EVENTS: ("vcrw.Event", {
        "t": _T, "kind": {"type": "string", "description": "touchdown|liftoff|flag|failure"},
        "spoke": {"type": "string"}, "detail": {"type": "string"}}),
    TOPIC_STEPS: ("vcrw.Step", {f.name: {} for f in fields(Step)}),
    TOPIC_FAILURE: ("vcrw.Failure", {f.name: {} for f in fields(Failure)}),
}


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


# -- writer ---------------------------------------------------------------------------

class LogWriter:
    """Streams a run into an MCAP file as it is produced.

    Call ``samples`` with consecutive blocks of samples (any block size), ``event``,
    ``step`` and ``failure`` as they happen, then ``close``. Usable as a context
    manager. ``contact`` (the engine's contact settings) and ``metadata`` (more named
    metadata records) are the hooks for what an engine wants to add.
    """

    def __init__(self, path: str | Path, model: str, engine: str, params: dict, *,
                 contact: dict | None = None, metadata: dict[str, dict] | None = None,
                 floor_x: tuple[float, float] = DEFAULT_FLOOR_X,
                 scene_rate: float = SCENE_RATE_HZ, chunk_size: int = CHUNK_SIZE):
        import foxglove
        from foxglove.channels import (FrameTransformsChannel, LogChannel,
                                       SceneUpdateChannel)
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        from . import __version__
        from .foxglove_scene import WalkerScene

        self.model, self.nq = model, coordinate_count(model)
        self._p = Params().with_values(**params)
        self._scene = WalkerScene(model, self._p, floor_x)
        self._scene_rate = scene_rate
        self._ctx = foxglove.Context()
        self._mcap = foxglove.open_mcap(
            str(path), allow_overwrite=True, context=self._ctx,
            writer_options=MCAPWriteOptions(compression=MCAPCompression.Zstd,
                                            chunk_size=chunk_size))
        self._mcap.write_metadata("vcrw.run", {
            "model": model, "engine": engine, "version": __version__,
            "log_format": LOG_FORMAT, "nq": str(self.nq),
            "spokes": " ".join(SPOKES), "springs": " ".join(SPRING_NAMES),
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        self._mcap.write_metadata("vcrw.params",
                                  {k: repr(float(v)) for k, v in self._p.as_dict(model).items()})
        if contact:
            self._mcap.write_metadata("vcrw.contact", _strings(contact))
        for name, record in (metadata or {}).items():
            self._mcap.write_metadata(name, _strings(record))

        ch = {t: foxglove.Channel(t, schema=_schema(t), message_encoding="json",
                                  context=self._ctx) for t in JSON_SCHEMAS}
        self._ch = ch
        self._tf = FrameTransformsChannel(TOPIC_TF, context=self._ctx)
        self._bodies = SceneUpdateChannel(TOPIC_BODIES, context=self._ctx)
        self._lines = SceneUpdateChannel(TOPIC_SPRING_LINES, context=self._ctx)
        self._log = LogChannel(TOPIC_LOG, context=self._ctx)
        self._scene_tick = -1      # last scene tick written (t * scene_rate, floored)
        self._bodies_tick = -1     # last bodies tick written (t / BODIES_PERIOD_S)
        self.n_samples = 0
        self.last_t: float | None = None
        self._closed = False
        self._formats: dict[bool, tuple[str, str]] = {}

    def __enter__(self) -> "LogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _format(self, with_u: bool) -> tuple[str, str]:
        """printf templates for one sample's JSON lines, joined by newlines: one
        '%' operation per sample is the cheapest way to print its ~60 numbers."""
        if with_u not in self._formats:
            def nums(n, f):
                return ",".join([f] * n)

            def tmpl(f):
                lines = ['{"t":%s,"q":[%s],"qd":[%s]}' % (f, nums(self.nq, f), nums(self.nq, f)),
                         '{"t":%s,"fx":[%s],"fz":[%s]}' % (f, nums(8, f), nums(8, f)),
                         '{"t":%s,"length":[%s],"force":[%s]}' % (f, nums(8, f), nums(8, f))]
                if with_u:
                    lines.append('{"t":%s,"u":%s}' % (f, f))
                return "\n".join(lines)
            self._formats[with_u] = (tmpl("%.17g"), tmpl("%s"))
        return self._formats[with_u]

    def samples(self, t, q, qd, foot_force, spring_length, spring_force, u=None) -> None:
        """Append a block of consecutive samples (shapes as in Trajectory)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = len(t)
        if n == 0:
            return
        q = np.asarray(q, dtype=float).reshape(n, self.nq)
        qd = np.asarray(qd, dtype=float).reshape(n, self.nq)
        ff = np.asarray(foot_force, dtype=float).reshape(n, 8, 2)
        cols = [t[:, None], q, qd, t[:, None], ff[:, :, 0], ff[:, :, 1], t[:, None],
                np.asarray(spring_length, dtype=float).reshape(n, 8),
                np.asarray(spring_force, dtype=float).reshape(n, 8)]
        if u is not None:
            cols += [t[:, None], np.asarray(u, dtype=float).reshape(n, 1)]
        table = np.hstack(cols)
        bad = ~np.isfinite(table).all(axis=1)
        fmt, fmt_s = self._format(u is not None)
        times = [_ns(x) for x in t.tolist()]
        scene_ticks = np.floor(t * self._scene_rate + 1e-9).astype(np.int64).tolist()
        topics = [self._ch[TOPIC_STATE], self._ch[TOPIC_FORCES], self._ch[TOPIC_SPRINGS]]
        if u is not None:
            topics.append(self._ch[TOPIC_CONTROL])
        rows = table.tolist()
        for i, row in enumerate(rows):
            if bad[i]:
                text = fmt_s % tuple("%.17g" % v if math.isfinite(v) else "null" for v in row)
            else:
                text = fmt % tuple(row)
            ns = times[i]
            for channel, line in zip(topics, text.split("\n")):
                channel.log(line, log_time=ns)
            if scene_ticks[i] > self._scene_tick:
                self._scene_tick = scene_ticks[i]
                self._write_scene(float(t[i]), q[i], ns)
        self.n_samples += n
        self.last_t = float(t[-1])

    def _write_scene(self, t: float, q: np.ndarray, ns: int) -> None:
        if not np.isfinite(q).all():
            return
        tick = math.floor(t / BODIES_PERIOD_S + 1e-9)
        if tick > self._bodies_tick:
            self._bodies_tick = tick
            self._bodies.log(self._scene.bodies(t), log_time=ns)
        self._tf.log(self._scene.transforms(t, q), log_time=ns)
        self._lines.log(self._scene.springs(t, q), log_time=ns)

    def event(self, ev: Event) -> None:
        from foxglove.messages import Log, LogLevel
        ns = _ns(ev.t)
        self._ch[TOPIC_EVENTS].log(_dumps(asdict(ev)), log_time=ns)
        level = {"failure": LogLevel.Error, "flag": LogLevel.Warning}.get(ev.kind, LogLevel.Info)
        text = f"{ev.kind} {ev.spoke}".strip() + (f": {ev.detail}" if ev.detail else "")
        from .foxglove_scene import _stamp
        self._log.log(Log(timestamp=_stamp(ev.t), level=level, message=text, name="vcrw"),
                      log_time=ns)

    def step(self, st: Step) -> None:
        self._ch[TOPIC_STEPS].log(_dumps(asdict(st)), log_time=_ns(st.t0 + st.T))

    def failure(self, f: Failure) -> None:
        self._ch[TOPIC_FAILURE].log(_dumps(f.to_json()), log_time=_ns(f.t))

    def close(self, *, duration: float | None = None, wall_time_s: float | None = None,
              status: str | None = None) -> None:
        """Write vcrw.end and finish the file (summary, index, footer)."""
        if self._closed:
            return
        self._closed = True
        end = {"samples": str(self.n_samples),
               "duration": repr(float(duration if duration is not None
                                      else (self.last_t or 0.0)))}
        if wall_time_s is not None:
            end["wall_time_s"] = repr(float(wall_time_s))
        if status is not None:
            end["status"] = status
        self._mcap.write_metadata("vcrw.end", end)
        self._mcap.close()


def _strings(record: dict) -> dict[str, str]:
    """MCAP metadata holds strings: numbers and structures go in as JSON text."""
    return {str(k): v if isinstance(v, str) else json.dumps(_jsonable(v))
            for k, v in record.items()}


#: Samples per block when writing a finished run (events are merged in between blocks).
WRITE_BLOCK = 512


def write_run(run: Run, path: str | Path, *, contact: dict | None = None,
              metadata: dict[str, dict] | None = None) -> None:
    """Write a finished Run (trajectory, events, steps, failure) to ``path``.

    ``contact`` defaults to the run's ``contact`` attribute when an engine sets one.
    """
    tr = run.trajectory
    if tr is None:
        raise ValueError("write_run needs a Run with its trajectory")
    contact = contact if contact is not None else getattr(run, "contact", None)
    x = tr.q[:, 0:12:3] if len(tr.t) else np.zeros((1, 1))
    span = float(np.nanmax(x) - np.nanmin(x)) if np.isfinite(x).any() else 0.0
    lo = float(np.nanmin(x)) if np.isfinite(x).any() else 0.0
    floor_x = (lo - 2.0, lo + span + 2.0)
    from .progress import progress
    timed = sorted(
        [(e.t, 0, e) for e in tr.events] + [(s.t0 + s.T, 1, s) for s in run.steps]
        + ([(run.failure.t, 2, run.failure)] if run.failure is not None else []),
        key=lambda item: (item[0], item[1]))
    with LogWriter(path, run.model, run.engine, run.params, contact=contact,
                   metadata=metadata, floor_x=floor_x) as w:
        k = 0
        n = len(tr.t)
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
        self.schemas: dict[str, str] = {}
        self.truncated = False


def _scan(path: str | Path, topics: set[str] | None = None) -> _Scan:
    from mcap.exceptions import EndOfFile
    from mcap.records import Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    out = _Scan()
    schema_names: dict[int, str] = {}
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
                    out.schemas[rec.topic] = schema_names.get(rec.schema_id, "")
                elif isinstance(rec, Schema):
                    schema_names[rec.id] = rec.name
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


def _floats(rows, key: str, shape: tuple[int, ...]) -> np.ndarray:
    """Rows of one field as an array; JSON nulls (non-finite values) become NaN."""
    a = np.array([r[key] for r in rows], dtype=float) if rows else np.zeros((0,) + shape)
    return a.reshape((len(rows),) + shape)


def _nan(v):
    return math.nan if v is None else v


def read_log(path: str | Path, *, allow_partial: bool = True) -> Run:
    """Load a log written by either engine back into a Run (same Trajectory layout).

    A log whose writer was interrupted reads up to its last complete chunk, with a
    PartialLogWarning (``allow_partial=False`` makes that a LogError); anything that is
    not a readable VCRW log raises LogError.
    """
    scan = _scan(path)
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
    model, engine, nq = info["model"], info["engine"], int(info["nq"])
    try:
        state = _parse(scan.payloads.get(TOPIC_STATE, []))
        forces = _parse(scan.payloads.get(TOPIC_FORCES, []))
        springs = _parse(scan.payloads.get(TOPIC_SPRINGS, []))
        control = _parse(scan.payloads.get(TOPIC_CONTROL, []))
        events = _parse(scan.payloads.get(TOPIC_EVENTS, []))
        steps = _parse(scan.payloads.get(TOPIC_STEPS, []))
        failures = _parse(scan.payloads.get(TOPIC_FAILURE, []))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise LogError(f"{path} has a malformed JSON message: {e}") from None
    # A sample is complete when every per-sample channel has it: a cut can fall
    # between the messages of one sample.
    lengths = [len(state), len(forces), len(springs)] + ([len(control)] if control else [])
    n = min(lengths)
    if not scan.truncated and len(set(lengths)) > 1:
        raise LogError(f"{path} is inconsistent: per-sample channels hold {lengths} messages")
    if scan.truncated and not allow_partial:
        raise LogError(f"{path} is truncated (its writer was interrupted after {n} samples)")
    try:
        t = np.array([_nan(r["t"]) for r in state[:n]], dtype=float)
        for other in (forces, springs) + ((control,) if control else ()):
            if not np.array_equal(t, np.array([_nan(r["t"]) for r in other[:n]], dtype=float),
                                  equal_nan=True):
                raise LogError(f"{path} is inconsistent: channel times do not match")
        traj = Trajectory(
            model=model, engine=engine, t=t,
            q=_floats(state[:n], "q", (nq,)),
            qd=_floats(state[:n], "qd", (nq,)),
            foot_force=np.stack([_floats(forces[:n], "fx", (8,)),
                                 _floats(forces[:n], "fz", (8,))], axis=-1),
            spring_length=_floats(springs[:n], "length", (8,)),
            spring_force=_floats(springs[:n], "force", (8,)),
            u=(np.array([_nan(r["u"]) for r in control[:n]], dtype=float) if control else None),
            events=[Event(**e) for e in events])
        step_list = [_step(s) for s in steps]
        failure = None
        if failures:
            fd = failures[-1]
            failure = Failure(reason=fd["reason"], t=_nan(fd["t"]), step=fd["step"],
                              contact=tuple(fd.get("contact", ())), detail=fd.get("detail", ""))
    except (KeyError, TypeError, ValueError) as e:
        if isinstance(e, LogError):
            raise
        raise LogError(f"{path} has a message that does not match its schema: {e!r}") from None
    end = meta.get("vcrw.end", {})
    if scan.truncated:
        warnings.warn(PartialLogWarning(
            f"{path} ends early (its writer was interrupted): read {n} samples"
            + (f" up to t = {t[-1]:.4g} s" if n else "")), stacklevel=2)
    params = {k: float(v) for k, v in meta.get("vcrw.params", {}).items()}
    return Run(model=model, engine=engine, params=params, trajectory=traj, steps=step_list,
               failure=failure,
               duration=float(end["duration"]) if "duration" in end else
               (float(t[-1]) if n else 0.0),
               wall_time_s=float(end.get("wall_time_s", 0.0)))


def _step(d: dict) -> Step:
    floats = {"t0", "T", "S", "dls_fraction", "peak_normal_force", "peak_friction_ratio"}
    return Step(**{k: (_nan(v) if k in floats else v) for k, v in d.items()})
