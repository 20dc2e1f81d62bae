"""MCAP logs of VCRW runs: one writer and one reader for both engines.

A log holds the dense samples of a run, the gait events, steps and failure, the run's
description as MCAP metadata, and views for Foxglove: the walker as well-known
foxglove.* messages (the 3D panel shows it with no setup; see foxglove_scene) and
per-sample JSON channels for the plot panel. Both engines hand the writer the same
records (it is a sink of reference_solver.stream, so a run streams into it as it is
simulated), hence write the same channels, and ``read_log`` turns any log back into
a Run, whole or a time window of it.

Channels (topic: schema, encoding):

- /vcrw/samples: vcrw.SampleBlock (protobuf, schema in the file): the dense samples
  in blocks of at most BLOCK_SAMPLES rows spanning less than BLOCK_SECONDS: t_first,
  t_last, n, the layout (JSON: column groups t, q, qd, foot_force [8 spokes x
  (tangential, normal)], spring_length, spring_force, u for VCRW3, with their shapes)
  and the rows as float64 column by column with the eight bytes of each value
  transposed (SAMPLE_ENCODING; exact, and it compresses a fifth better than plain
  columns). Every sample, or the first of each 1/sample_rate interval when the log
  was written with a rate; this is what read_log reads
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
  foxglove.SceneUpdate (protobuf, foxglove-sdk's schemas), at SCENE_RATE_HZ

The views are built a batch at a time by compiled loops (encoders: the JSON numbers
and the per-sample scene messages, byte for byte what foxglove-sdk's message classes
encode; the bodies and the Log lines are the SDK's own), and the file is written by
mcap_writer, which takes a batch of messages in one call. Chunks are compressed
(COMPRESSION, COMPRESSION_LEVEL; docs/logs.md has the measurements behind the
choice). Metadata records: vcrw.run (model, engine, package version, log format,
sample rate, block span, spoke and spring names), vcrw.params (every parameter, repr
of the float), vcrw.contact (the engine's contact settings, when given), vcrw.terrain
(uneven ground: reference_solver.terrain.Profile.describe), and vcrw.end (duration,
wall time, samples, status), written on close: a log without vcrw.end was cut short.

Samples go to disk as they come, in chunks of about CHUNK_SIZE bytes (before
compression), so a writer killed mid-way leaves a file that reads up to its last
complete chunk. Values read back bit for bit (NaN and infinities included). Logs of
format 1 (base64 float64 rows inside JSON, uncompressed chunks) read as before.
"""
from __future__ import annotations

import base64
import json
import math
import time
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import asdict, fields, is_dataclass
from pathlib import Path

import numpy as np

from reference_solver.geometry import SPOKES, SPRING_NAMES, attachments, coordinate_count
from reference_solver.params import Params
from reference_solver.records import Event, Failure, Run, Step, Trajectory

from . import jsontext, wire
from .rates import LOG_RATE_HZ, PLOT_RATE_HZ, SCENE_RATE_HZ, check_rate
from .mcap_reader import LogError, LogReader
from .paths import Staged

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
#: The channels read_log reads (its ``channels`` argument picks among them).
RECORD_TOPICS = (TOPIC_SAMPLES, TOPIC_EVENTS, TOPIC_STEPS, TOPIC_FAILURE)

#: Version of this channel layout, stored in vcrw.run; the reader reads these.
LOG_FORMAT = "2"
READ_FORMATS = ("1", "2")
#: Rows per vcrw.SampleBlock message at most ...
BLOCK_SAMPLES = 1000
#: ... and the time they may span [s]: a read of a time window starts this much
#: before it, so it finds the block that holds the window's first sample.
BLOCK_SECONDS = 1.0
#: How the rows of a block are stored (see the module docstring).
SAMPLE_ENCODING = "f8-columns-byte-transposed"
#: Chunk compression: "zstd" or "lz4", and zstd's level (docs/logs.md compares them).
COMPRESSION = "zstd"
COMPRESSION_LEVEL = -3
#: Target chunk size before compression [bytes]: a killed writer loses at most the
#: chunk being written and the block being filled.
CHUNK_SIZE = 512 * 1024
#: The views are built this many messages at a time (5 s of walking at 30 Hz): they
#: are written up to that much behind the samples.
VIEW_BATCH = 150
#: Period at which the static bodies are sent again [s], so seeking in Foxglove finds them.
BODIES_PERIOD_S = 1.0
#: Significant digits of the plot channels (viewing only; /vcrw/samples is exact).
PLOT_DIGITS = jsontext.DIGITS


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
        "energy_input": _num("VCRW3: integral of |u (th1' - th5')| dt [J]"),
        "slide_distance": _num("distance the feet down slid [m]"),
        "impact_energy_loss": _num("energy the impact that ends the step took [J]"),
        "impact_friction_ratio": _num("exact model: |P_t/P_n| of the landing impulse")}),
    TOPIC_FAILURE: ("vcrw.Failure", {
        "reason": _str("records.FAILURE_REASONS"), "t": _T,
        "step": {"type": "integer", "description": "steps completed before it"},
        "contact": _arr("spokes in contact", "string"), "detail": _str()}),
}
#: Non-finite numbers are written as null on the JSON channels (JSON has no NaN).

#: vcrw.SampleBlock, field by field: (name, number, wire kind).
SAMPLE_BLOCK = (("t_first", 1, wire.DOUBLE), ("t_last", 2, wire.DOUBLE),
                ("n", 3, wire.UINT32), ("layout", 4, wire.STRING),
                ("encoding", 5, wire.STRING), ("data", 6, wire.BYTES))
_BLOCK_KINDS = {number: kind for _, number, kind in SAMPLE_BLOCK}


def _schema(topic: str) -> tuple[str, str, bytes]:
    """(name, encoding, data) of a channel's schema: the sample blocks' protobuf
    descriptor, a JSON channel's JSON Schema, or foxglove-sdk's schema of a view."""
    if topic == TOPIC_SAMPLES:
        return ("vcrw.SampleBlock", "protobuf",
                wire.file_descriptor_set("vcrw", "SampleBlock", list(SAMPLE_BLOCK)))
    if topic in JSON_SCHEMAS:
        name, props = JSON_SCHEMAS[topic]
        body = {"title": name, "type": "object", "properties": props}
        return name, "jsonschema", json.dumps(body).encode()
    from foxglove.messages import FrameTransforms, Log, SceneUpdate
    sdk = {TOPIC_TF: FrameTransforms, TOPIC_BODIES: SceneUpdate,
           TOPIC_SPRING_LINES: SceneUpdate, TOPIC_LOG: Log}[topic].get_schema()
    return sdk.name, sdk.encoding, sdk.data


def _jsonable(v):
    """Non-finite floats become null (JSON has no NaN); containers are walked."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    return v


#: What json.dumps(..., allow_nan=False) uses, made once (dumps with an argument
#: builds a new encoder every call, which costs more than the encoding).
_JSON = json.JSONEncoder(allow_nan=False)


def _dumps(d: dict) -> bytes:
    """JSON of a record, non-finite numbers as null. The records' numbers are at the
    top level, and replaced there first (a step's energy input is NaN but for VCRW3);
    any deeper down are found by the encoder's error."""
    top = {k: None if type(v) is float and not math.isfinite(v) else v for k, v in d.items()}
    try:
        return _JSON.encode(top).encode()
    except ValueError:
        return _JSON.encode(_jsonable(d)).encode()


_STEP_FIELDS = tuple(f.name for f in fields(Step))


#: The latest log time [ns]: MCAP's times are 64-bit, and numpy's int64 holds them.
_NS_MAX = 2**63 - 1


def _ns(t: float) -> int:
    """A time [s] as a log time [ns]: at least 0, at most _NS_MAX (+inf), NaN as 0."""
    if math.isnan(t):
        return 0
    return _NS_MAX if t >= _NS_MAX / 1e9 else max(0, int(round(t * 1e9)))


def check_window(start, end) -> None:
    """A read's window: each end a number of seconds (None: open), not NaN."""
    for name, v in (("start", start), ("end", end)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float, np.number))
                              or math.isnan(v)):
            raise ValueError(f"the window's {name} must be a time in seconds, got {v!r}")


def _ns_array(t: np.ndarray) -> np.ndarray:
    """``_ns`` of many times at once."""
    ns = np.rint(np.where(np.isfinite(t), t, 0.0) * 1e9)
    return np.maximum(ns, 0).astype(np.int64)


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


def _log_lines():
    """A function (t, event kind, text) -> the encoded foxglove.Log line of an event."""
    from foxglove.messages import Log, LogLevel

    from .foxglove_scene import stamp
    levels = {"failure": LogLevel.Error, "flag": LogLevel.Warning}

    def line(t: float, kind: str, text: str) -> bytes:
        return Log(timestamp=stamp(t), level=levels.get(kind, LogLevel.Info), message=text,
                   name="vcrw").encode()
    return line


def decode_rows(data, n: int, ncols: int) -> np.ndarray:
    """The (n, ncols) float64 rows of a block's data (SAMPLE_ENCODING: column by
    column, the eight bytes of each value transposed; encoders.sample_blocks writes
    it)."""
    raw = np.frombuffer(data, dtype=np.uint8)
    if raw.size != 8 * n * ncols:
        raise LogError(f"sample block holds {raw.size} bytes, expected {n} x {ncols} "
                       "x 8")
    cols = np.ascontiguousarray(raw.reshape(ncols, 8, n).transpose(0, 2, 1)).view("<f8")
    return np.ascontiguousarray(cols.reshape(ncols, n).T)


# -- writer ---------------------------------------------------------------------------

class LogWriter:
    """Streams a run into an MCAP file as it is produced (a reference_solver.stream
    sink).

    Call ``samples`` with consecutive blocks of samples (any size), ``event``, ``step``
    and ``failure`` as they happen, then ``close``; or use it as a context manager.
    The file is created with the first samples (``open`` creates it at once), so a
    run that produces none leaves no file. ``contact`` (the engine's contact settings:
    dict or dataclass) and ``metadata`` (more named metadata records) are the hooks
    for what an engine wants to add; ``floor_x``: the 3D scene's floor along x [m]
    (None: a floor that follows the walker); ``terrain``: uneven ground walked on
    (reference_solver.terrain.Profile: its description goes to the metadata record
    vcrw.terrain and the 3D scene draws it). ``sample_rate``: the dense samples' rate
    [Hz] (None: every sample, read back bit for bit). ``plot_rate=None`` writes every
    sample on the plot channels too (slow); ``plot_rate=0`` and ``scene_rate=0``
    leave out the plot channels and the 3D scene, the two views that cost most to
    build (the log then reads back the same). ``compression``: "zstd", "lz4" or None.
    """

    def __init__(self, path: str | Path, model: str, engine: str, params: dict, *,
                 with_u: bool | None = None, contact=None,
                 metadata: dict[str, dict] | None = None,
                 floor_x: tuple[float, float] | None = None,
                 sample_rate: float | None = None,
                 plot_rate: float | None = PLOT_RATE_HZ, scene_rate: float = SCENE_RATE_HZ,
                 compression: str | None = COMPRESSION,
                 compression_level: int = COMPRESSION_LEVEL, chunk_size: int = CHUNK_SIZE,
                 terrain=None):
        check_rate(sample_rate)
        if compression not in ("zstd", "lz4", None):
            raise ValueError(f"unknown compression {compression!r}; known: zstd, lz4")
        self.path, self.model, self.engine = str(path), model, engine
        self._staged = Staged(self.path)
        self.nq = coordinate_count(model)
        self.with_u = (model == "vcrw3") if with_u is None else with_u
        self.layout = sample_layout(model, self.with_u)
        # fields 4 and 5 of every vcrw.SampleBlock: the layout and the encoding
        self._block_layout = np.frombuffer(wire.message(
            [(4, wire.STRING, json.dumps(self.layout)), (5, wire.STRING, SAMPLE_ENCODING)]),
            np.uint8)
        self._p = Params().with_values(**params)
        self._contact, self._metadata, self._floor_x = contact, metadata or {}, floor_x
        self._terrain = None if terrain is None or terrain.flat else terrain
        self.sample_rate = sample_rate
        self._plot_rate, self._scene_rate = plot_rate, scene_rate
        self._compression, self._chunk_size = compression, chunk_size
        self._level = compression_level
        self._mcap = None
        self._early: list = []           # records given before the first samples
        # the rates of the blocks, the plots and the scene (-1: every sample, 0: none),
        # the last interval each took a sample in, and the columns that must be finite
        # for a row to be taken (the scene draws none that are not)
        self._rates = np.array([-1.0 if r is None else float(r) for r in
                                (sample_rate, plot_rate, scene_rate)])
        self._last_tick = np.full(3, -1, np.int64)
        self._finite = np.array([0, 0, 1 + self.nq], np.int64)
        self._bodies_tick = -1
        self._views: tuple[list, list] = ([], [])   # rows for the plots and the scene
        self._pending = np.zeros((0, sum(int(np.prod(s)) for s in self.layout.values())))
        self.view_batch = VIEW_BATCH     # view rows gathered before they are written
        self.n_samples = 0               # rows written to /vcrw/samples
        self.last_t: float | None = None
        self._closed = False

    def __enter__(self) -> "LogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def opened(self) -> bool:
        """Whether the file has been created (it is, with the first samples)."""
        return self._mcap is not None

    def open(self) -> None:
        """Create the file and write the run's description (done by the first
        ``samples`` call otherwise)."""
        if self._mcap is not None:
            return
        from vcrw_mj.version import __version__
        from .foxglove_scene import SceneBatch, WalkerScene
        from .mcap_writer import McapWriter

        self._scene = WalkerScene(self.model, self._p, self._floor_x, self._terrain)
        self._batch = SceneBatch(self._scene)
        self._plots = self._plot_templates()
        self._mcap = McapWriter(self._staged.write_path, library=f"vcrw/{__version__}",
                                compression=self._compression, level=self._level,
                                chunk_size=self._chunk_size)
        self._cid: dict[str, int] = {}
        self._log_line = _log_lines()
        self._mcap.metadata("vcrw.run", {
            "model": self.model, "engine": self.engine, "version": __version__,
            "log_format": LOG_FORMAT, "nq": str(self.nq),
            "sample_rate": "every" if self.sample_rate is None else repr(float(self.sample_rate)),
            "block_s": repr(BLOCK_SECONDS),
            "spokes": " ".join(SPOKES), "springs": " ".join(SPRING_NAMES),
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        self._mcap.metadata("vcrw.params", {
            k: repr(float(v)) for k, v in self._p.as_dict(self.model).items()})
        if self._contact is not None:
            self._mcap.metadata("vcrw.contact", _strings(_settings(self._contact)))
        if self._terrain is not None:
            self._mcap.metadata("vcrw.terrain", self._terrain.describe())
        for name, record in self._metadata.items():
            self._mcap.metadata(name, _strings(record))
        early, self._early = self._early, []
        for write, rec in early:
            write(rec)

    def _channel(self, topic: str) -> int:
        """The id of a topic's channel, registered with its first message (a channel
        that gets none is not in the file)."""
        cid = self._cid.get(topic)
        if cid is None:
            name, encoding, data = _schema(topic)
            cid = self._cid[topic] = self._mcap.channel(
                topic, "json" if encoding == "jsonschema" else encoding,
                self._mcap.schema(name, encoding, data))
        return cid

    def _plot_templates(self) -> list[tuple[jsontext.Template, np.ndarray]]:
        """(JSON template, its columns of a sample row) of each plot channel: state,
        foot forces, springs (and control)."""
        nq, ff = self.nq, 1 + 2 * self.nq

        def nums(n):
            return ",".join(["%s"] * n)
        plots = [('{"t":%s,"q":[' + nums(nq) + '],"qd":[' + nums(nq) + "]}",
                  np.arange(1 + 2 * nq)),
                 ('{"t":%s,"fx":[' + nums(8) + '],"fz":[' + nums(8) + "]}",
                  np.r_[0, ff + 2 * np.arange(8), ff + 1 + 2 * np.arange(8)]),
                 ('{"t":%s,"length":[' + nums(8) + '],"force":[' + nums(8) + "]}",
                  np.r_[0, ff + 16 + np.arange(16)])]
        if self.with_u:
            plots.append(('{"t":%s,"u":%s}', np.r_[0, ff + 32]))
        return [(jsontext.Template(text), cols) for text, cols in plots]

    def samples(self, t, q, qd, foot_force, spring_length, spring_force, u=None) -> None:
        """Append a block of consecutive samples (shapes as in Trajectory)."""
        rows = self.select(t, q, qd, foot_force, spring_length, spring_force, u)
        if rows is not None:
            self.take(*rows)

    def select(self, t, q, qd, foot_force, spring_length, spring_force, u=None):
        """The rows of a block of samples that the log takes: (dense-sample rows, plot
        rows, scene rows, last time), in the columns of the layout; None for no
        samples. ``samples`` is ``take(*select(...))``; the two halves are apart so
        that a writer in another process (log_process) is sent only these rows."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = len(t)
        if n == 0:
            return None
        if (u is not None) != self.with_u:
            raise ValueError(f"this log {'needs' if self.with_u else 'takes no'} control u")
        from .encoders import gather, pick
        cols = [np.reshape(np.asarray(a, float), (n, -1)) for a in
                (q, qd, foot_force, spring_length, spring_force)]
        if [c.shape[1] for c in cols] != [self.nq, self.nq, 16, 8, 8]:
            raise ValueError(f"sample columns of widths {[c.shape[1] for c in cols]}, "
                             f"expected {[self.nq, self.nq, 16, 8, 8]}")
        u = np.zeros((n, 0)) if u is None else np.reshape(np.asarray(u, float), (n, 1))
        # which samples the blocks, the plots and the scene take (a fraction of them at
        # the default rates), and those rows in the columns of the layout
        block, plot, scene = gather(pick(t, self._rates, self._last_tick), self._finite, t,
                                    *cols, u)
        return block, plot, scene, float(t[-1])

    def take(self, block: np.ndarray, plot: np.ndarray, scene: np.ndarray,
             last_t: float) -> None:
        """Write the rows ``select`` chose (the file is created with the first)."""
        self.open()
        self._queue_rows(block)
        if len(plot):
            self._views[0].append(plot)
        if len(scene):
            self._views[1].append(scene)
        if sum(len(r) for r in self._views[0]) >= self.view_batch or \
                sum(len(r) for r in self._views[1]) >= self.view_batch:
            self._write_views()
        self.last_t = last_t

    def _write_views(self) -> None:
        """The plot and scene messages of the rows gathered so far, in one batch each
        (numpy's cost per call is what small batches pay)."""
        plots, scene = self._views
        if plots:
            self._write_plots(np.concatenate(plots))
        if scene:
            self._write_scene(np.concatenate(scene))
        self._views = ([], [])

    def _queue_rows(self, rows: np.ndarray) -> None:
        """Add rows to the block being filled; write the blocks that are full:
        BLOCK_SAMPLES rows, or the next row BLOCK_SECONDS or more after its first."""
        from .encoders import block_ends
        if len(self._pending):
            rows = np.concatenate([self._pending, rows])
        ends = block_ends(rows[:, 0], BLOCK_SAMPLES, BLOCK_SECONDS)
        if len(ends):
            self._write_blocks(rows, ends)
        self._pending = rows[ends[-1] if len(ends) else 0:]

    def _write_blocks(self, rows: np.ndarray, ends: np.ndarray) -> None:
        """The blocks rows[ends[b - 1]:ends[b]] as vcrw.SampleBlock messages."""
        from .encoders import sample_blocks
        from .mcap_writer import Messages, HEAD
        rows = np.ascontiguousarray(rows, dtype="<f8")
        batch = Messages(*sample_blocks(rows, rows.view(np.uint8), ends, self._block_layout,
                                        HEAD))
        self._mcap.messages(self._channel(TOPIC_SAMPLES),
                            _ns_array(rows[np.r_[0, ends[:-1]], 0]), batch)
        self.n_samples += int(ends[-1])

    def _write_plots(self, rows: np.ndarray) -> None:
        """One message per row on each plot channel."""
        if not len(rows):
            return
        from .mcap_writer import HEAD, Messages
        ns = _ns_array(rows[:, 0])
        for (template, cols), topic in zip(self._plots, (TOPIC_STATE, TOPIC_FORCES,
                                                         TOPIC_SPRINGS, TOPIC_CONTROL)):
            self._mcap.messages(self._channel(topic), ns,
                                Messages.rows(template.fill(rows, cols, HEAD)))

    def _write_scene(self, rows: np.ndarray) -> None:
        """The walker's pose and springs for each row (finite ones only), and the
        bodies and the slope frame once every BODIES_PERIOD_S (on /tf before the pose
        of the same sample)."""
        if not len(rows):
            return
        t, q = rows[:, 0], rows[:, 1:1 + self.nq]
        ns = _ns_array(t)
        poses = self._batch.transforms(t, q)
        lines = self._batch.springs(t, attachments(q[:, :12], self._p))
        bodies, tf, done = self._channel(TOPIC_BODIES), self._channel(TOPIC_TF), 0
        ticks = np.floor(t / BODIES_PERIOD_S + 1e-9).astype(np.int64)
        new = np.flatnonzero(ticks > np.maximum.accumulate(
            np.concatenate([[self._bodies_tick], ticks[:-1]])))
        for i in new.tolist():
            self._mcap.messages(tf, ns, poses, done, i)
            done, at = i, int(ns[i])
            self._mcap.message(bodies, at,
                               self._scene.bodies(float(t[i]), float(q[i, 0])).encode())
            self._mcap.message(tf, at, self._scene.static_transforms(float(t[i])).encode())
        if len(new):
            self._bodies_tick = int(ticks[new[-1]])
        self._mcap.messages(tf, ns, poses, done)
        self._mcap.messages(self._channel(TOPIC_SPRING_LINES), ns, lines)

    def event(self, ev: Event) -> None:
        if self._mcap is None:
            self._early.append((self.event, ev))
            return
        ns = _ns(ev.t)
        self._mcap.message(self._channel(TOPIC_EVENTS), ns, _dumps(
            {"t": ev.t, "kind": ev.kind, "spoke": ev.spoke, "detail": ev.detail}))
        text = f"{ev.kind} {ev.spoke}".strip() + (f": {ev.detail}" if ev.detail else "")
        self._mcap.message(self._channel(TOPIC_LOG), ns, self._log_line(ev.t, ev.kind, text))

    def step(self, st: Step) -> None:
        if self._mcap is None:
            self._early.append((self.step, st))
            return
        self._mcap.message(self._channel(TOPIC_STEPS), _ns(st.t0 + st.T),
                           _dumps({k: getattr(st, k) for k in _STEP_FIELDS}))

    def failure(self, f: Failure) -> None:
        if self._mcap is None:
            self._early.append((self.failure, f))
            return
        self._mcap.message(self._channel(TOPIC_FAILURE), _ns(f.t), _dumps(f.to_json()))

    def close(self, *, duration: float | None = None, wall_time_s: float | None = None,
              status: str | None = None) -> None:
        """Write the last block and vcrw.end, and finish the file (summary, footer).
        A writer that never got samples (and was not opened) writes nothing."""
        if self._closed:
            return
        self._closed = True
        if self._mcap is None:
            return
        self._write_views()
        if len(self._pending):
            self._write_blocks(self._pending, np.array([len(self._pending)]))
            self._pending = self._pending[:0]
        end = {"samples": str(self.n_samples),
               "duration": repr(float(duration if duration is not None
                                      else (self.last_t or 0.0)))}
        if wall_time_s is not None:
            end["wall_time_s"] = repr(float(wall_time_s))
        if status is not None:
            end["status"] = status
        self._mcap.metadata("vcrw.end", end)
        self._mcap.close()
        self._staged.commit()

    def discard(self) -> None:
        """Close and remove the file, instead of ``close``, after bad input found
        during the run: a file that was at the path before stays as it was."""
        if not self._closed:
            self._closed = True
            if self._mcap is not None:
                self._mcap.close()
        self._staged.discard()


#: Samples handed to the writer at a time by write_run (events go in between).
WRITE_BLOCK = 2000


def write_run(run: Run, path: str | Path, *, contact=None,
              metadata: dict[str, dict] | None = None, sample_rate: float | None = None,
              plot_rate: float | None = PLOT_RATE_HZ,
              scene_rate: float = SCENE_RATE_HZ, compression: str | None = COMPRESSION) -> None:
    """Write a finished Run (trajectory, events, steps, failure) to ``path``.

    ``contact`` defaults to the run's ``contact`` attribute when an engine sets one;
    the rest is as for LogWriter (every sample by default).
    """
    tr = run.trajectory
    if tr is None:
        raise ValueError("write_run needs a Run with its trajectory")
    contact = contact if contact is not None else run.contact
    x = tr.q[:, 0:12:3]
    finite = x[np.isfinite(x)]
    floor_x = (float(finite.min()) - 2.0, float(finite.max()) + 2.0) if finite.size else None
    from .progress import progress
    timed = sorted(
        [(e.t, 0, e) for e in tr.events] + [(s.t0 + s.T, 1, s) for s in run.steps]
        + ([(run.failure.t, 2, run.failure)] if run.failure is not None else []),
        key=lambda item: (item[0], item[1]))
    with LogWriter(path, run.model, run.engine, run.params, with_u=tr.u is not None,
                   contact=contact, metadata=metadata, floor_x=floor_x,
                   sample_rate=sample_rate, plot_rate=plot_rate, scene_rate=scene_rate,
                   compression=compression, terrain=run.terrain) as w:
        w.open()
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

def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The log's metadata records by name (vcrw.run, vcrw.params, vcrw.contact, vcrw.end)."""
    with LogReader(path) as r:
        return r.metadata


def _nan(v):
    return math.nan if v is None else v


def _block_format_1(payload: bytes) -> tuple[dict, np.ndarray]:
    """A format-1 block: JSON with base64 float64 rows."""
    b = json.loads(payload)
    if b.get("dtype") != "<f8":
        raise LogError(f"sample block has dtype {b.get('dtype')!r}, expected '<f8'")
    layout = {k: tuple(v) for k, v in b["layout"].items()}
    ncols = sum(int(np.prod(s)) for s in layout.values())
    rows = np.frombuffer(base64.b64decode(b["data"], validate=True), dtype="<f8")
    if rows.size != b["n"] * ncols:
        raise LogError(f"sample block holds {rows.size} values, expected {b['n']} x {ncols}")
    return layout, rows.reshape(b["n"], ncols)


def _block_format_2(payload: bytes) -> tuple[dict, np.ndarray]:
    """A vcrw.SampleBlock message."""
    f = wire.read(payload, _BLOCK_KINDS)
    if f.get(5) != SAMPLE_ENCODING:
        raise LogError(f"sample block has encoding {f.get(5)!r}, expected {SAMPLE_ENCODING!r}")
    layout = {k: tuple(v) for k, v in json.loads(f[4]).items()}
    ncols = sum(int(np.prod(s)) for s in layout.values())
    return layout, decode_rows(f.get(6, b""), int(f.get(3, 0)), ncols)


class LogFile:
    """A VCRW log open for reading: its description and its samples and records by
    time window, in bounded memory (see LogReader). ``read_log`` is the one-call use;
    ``sample_tables`` streams a long log block by block (vcrw render)."""

    def __init__(self, path: str | Path):
        self.path = path
        self.reader = LogReader(path)
        meta = self.metadata = self.reader.metadata
        if "vcrw.run" not in meta:
            self.reader.close()
            if self.reader.truncated:
                raise LogError(f"{path} is truncated before its first complete record "
                               "(the writer stopped at once, or this is not a VCRW log)")
            raise LogError(f"{path} is an MCAP file but not a VCRW log (no vcrw.run metadata)")
        info = meta["vcrw.run"]
        self.format = info.get("log_format")
        if self.format not in READ_FORMATS:
            self.reader.close()
            raise LogError(f"{path} has log format {self.format!r}; this version reads "
                           f"formats {', '.join(READ_FORMATS)}")
        self.model, self.engine = info.get("model"), info.get("engine")
        self._decode = _block_format_1 if self.format == "1" else _block_format_2
        # a window read starts this much early to find the block holding its start
        self._lookback = float(info["block_s"]) if "block_s" in info else None
        end = meta.get("vcrw.end", {})
        self.cut_short = self.reader.truncated or end.get("status") == "interrupted"
        self.layout = sample_layout(self.model, self.model == "vcrw3")

    def __enter__(self) -> "LogFile":
        return self

    def __exit__(self, *exc) -> None:
        self.reader.close()

    def items(self, topics: Iterable[str], start: float | None = None,
              end: float | None = None) -> Iterator[tuple[str, object]]:
        """(topic, content) in file order, in one pass over the chunks that overlap
        the window: the sample rows with start <= t <= end as (n, ncols) float64
        tables in the columns of ``self.layout``, and the other topics' payloads
        logged in the window."""
        topics = set(topics)
        lo = None if start is None else _ns(start)
        hi = None if end is None else _ns(end)
        first = lo
        if TOPIC_SAMPLES in topics and start is not None:   # the block holding start
            first = 0 if self._lookback is None else _ns(max(0.0, start - self._lookback))
        t_lo = -math.inf if start is None else start
        t_hi = math.inf if end is None else end
        layout = None
        for topic, at, payload in self.reader.messages(topics, first, hi):
            if topic != TOPIC_SAMPLES:
                if lo is None or at >= lo:
                    yield topic, payload
                continue
            try:
                block_layout, rows = self._decode(payload)
            except LogError as e:
                raise LogError(f"{self.path}: {e}") from None
            except (KeyError, TypeError, ValueError, IndexError, wire.WireError) as e:
                raise LogError(f"{self.path} has a sample block that does not match its "
                               f"schema: {e!r}") from None
            if layout is None:
                layout = self.layout = block_layout
            elif block_layout != layout:
                raise LogError(f"{self.path}: sample blocks differ in layout")
            if start is not None or end is not None:
                rows = rows[(rows[:, 0] >= t_lo) & (rows[:, 0] <= t_hi)]
            if len(rows):
                yield topic, rows

    def sample_tables(self, start: float | None = None,
                      end: float | None = None) -> Iterator[np.ndarray]:
        """The sample rows with start <= t <= end, block by block (see ``items``)."""
        for _, rows in self.items({TOPIC_SAMPLES}, start, end):
            yield rows

    def check_end(self, n: int, t_last: float | None, whole: bool,
                  allow_partial: bool = True, stacklevel: int = 3,
                  records_end: float | None = None) -> None:
        """After reading ``n`` samples up to ``t_last`` (and events and steps up to
        ``records_end``, if read): a log cut short is a PartialLogWarning (a LogError
        if not ``allow_partial``, or if a ``whole`` read found no samples at all)."""
        if not self.cut_short:
            return
        if n == 0 and whole:
            raise LogError(f"{self.path} is truncated before its first complete block of "
                           "samples (its writer was interrupted at the start)")
        if not allow_partial:
            raise LogError(f"{self.path} is truncated (its writer was interrupted after "
                           f"{n} samples)")
        upto = f" up to t = {t_last:.6g} s" if n else ""
        if records_end is not None and n and records_end < t_last:
            # an engine hands over its events and steps after the samples they are in
            upto += f", its events and steps up to t = {records_end:.6g} s"
        warnings.warn(PartialLogWarning(
            f"{self.path} ends early (its writer was interrupted): read {n} samples"
            f"{upto}"), stacklevel=stacklevel + 1)

    def columns(self, table: np.ndarray) -> dict[str, np.ndarray]:
        """A sample table split into the Trajectory's fields."""
        cols, at = {}, 0
        for name, shape in self.layout.items():
            w = int(np.prod(shape))
            cols[name] = np.ascontiguousarray(table[:, at:at + w]).reshape(
                (len(table),) + tuple(shape))
            at += w
        if at != table.shape[1]:
            raise LogError(f"{self.path}: sample rows have {table.shape[1]} columns, the "
                           f"layout names {at}")
        return cols


def read_log(path: str | Path, *, start: float | None = None, end: float | None = None,
             channels: Iterable[str] | None = None, allow_partial: bool = True) -> Run:
    """Load a log written by either engine back into a Run (same Trajectory layout).

    ``start``, ``end`` [s]: only the samples with start <= t <= end, and the events and
    steps logged in that window (a step at its end); ``channels``: which of
    RECORD_TOPICS to read (default all; without TOPIC_SAMPLES the trajectory has no
    rows). Only the chunks that overlap the window are read, so a clip of a long log
    takes memory for the clip. A log whose writer was interrupted reads up to its
    last complete chunk, with a PartialLogWarning (``allow_partial=False`` makes that
    a LogError); anything that is not a readable VCRW log raises LogError.
    """
    check_window(start, end)
    topics = set(RECORD_TOPICS if channels is None else channels)
    unknown = topics - set(RECORD_TOPICS)
    if unknown:
        raise ValueError(f"unknown channel(s) {sorted(unknown)}; read_log reads "
                         f"{', '.join(RECORD_TOPICS)}")
    whole = start is None and end is None
    with LogFile(path) as log:
        try:
            tables, payloads = [], {t: [] for t in topics}
            for topic, content in log.items(topics, start, end):
                (tables if topic == TOPIC_SAMPLES else payloads[topic]).append(content)
            # each topic's messages in one json.loads (far faster than one call each)
            rec = {t: json.loads(b"[" + b",".join(p) + b"]") for t, p in payloads.items()
                   if t != TOPIC_SAMPLES}
            if not whole:
                rec = {t: _in_window(t, rs, start, end) for t, rs in rec.items()}
            ncols = sum(int(np.prod(s)) for s in log.layout.values())
            table = np.concatenate(tables) if tables else np.zeros((0, ncols))
            cols = log.columns(table)
            traj = Trajectory(model=log.model, engine=log.engine, t=cols["t"], q=cols["q"],
                              qd=cols["qd"], foot_force=cols["foot_force"],
                              spring_length=cols["spring_length"],
                              spring_force=cols["spring_force"], u=cols.get("u"),
                              events=[Event(**e) for e in rec.get(TOPIC_EVENTS, [])])
            step_list = [_step(s) for s in rec.get(TOPIC_STEPS, [])]
            failure = None
            if rec.get(TOPIC_FAILURE):
                fd = rec[TOPIC_FAILURE][-1]
                failure = Failure(reason=fd["reason"], t=_nan(fd["t"]), step=fd["step"],
                                  contact=tuple(fd.get("contact", ())),
                                  detail=fd.get("detail", ""))
            meta = log.metadata
            end_rec = meta.get("vcrw.end", {})
            params = {k: float(v) for k, v in meta.get("vcrw.params", {}).items()}
            n = len(traj.t)
            duration = float(end_rec["duration"]) if "duration" in end_rec else \
                (float(traj.t[-1]) if n else 0.0)
            wall = float(end_rec.get("wall_time_s", 0.0))
            terrain = _terrain(meta)
            if (whole and TOPIC_SAMPLES in topics and "samples" in end_rec
                    and int(end_rec["samples"]) != n):
                raise LogError(f"{path} is inconsistent: vcrw.end counts "
                               f"{end_rec['samples']} samples, the blocks hold {n}")
        except LogError:
            raise
        except (KeyError, TypeError, ValueError, IndexError, wire.WireError) as e:
            raise LogError(f"{path} has a record that does not match its schema: "
                           f"{e!r}") from None
        ends = [e.t for e in traj.events] + [st.t0 + st.T for st in step_list]
        log.check_end(n, traj.t[-1] if n else None, whole and TOPIC_SAMPLES in topics,
                      allow_partial, records_end=max(ends) if ends else None)
    return Run(model=log.model, engine=log.engine, params=params, trajectory=traj,
               steps=step_list, failure=failure, duration=duration, wall_time_s=wall,
               terrain=terrain)


#: When each record happened [s], as the writer stamps it (its log time).
_RECORD_TIME = {TOPIC_EVENTS: lambda r: r["t"], TOPIC_STEPS: lambda r: r["t0"] + r["T"],
                TOPIC_FAILURE: lambda r: r["t"]}


def _in_window(topic: str, records: list[dict], start, end) -> list[dict]:
    """The records with start <= their time <= end: the chunks are read by log time,
    whole nanoseconds, and a record a fraction of one outside the window shares it."""
    lo = -math.inf if start is None else start
    hi = math.inf if end is None else end

    def inside(r) -> bool:
        try:
            return lo <= _RECORD_TIME[topic](r) <= hi
        except TypeError:          # a time written as null (not finite): by log time
            return True
    return [r for r in records if inside(r)]


def _terrain(meta: dict):
    """The ground of a log (vcrw.terrain), or None for the flat slope."""
    if "vcrw.terrain" not in meta:
        return None
    from reference_solver.errors import InputError
    from reference_solver.terrain import from_description
    try:
        return from_description(meta["vcrw.terrain"])
    except InputError as e:
        raise LogError(str(e)) from None


def _step(d: dict) -> Step:
    floats = {"t0", "T", "S", "dls_fraction", "peak_normal_force", "peak_friction_ratio"}
    return Step(**{k: (_nan(v) if k in floats else v) for k, v in d.items()})
