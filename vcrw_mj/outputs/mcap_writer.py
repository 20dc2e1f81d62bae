"""Writing MCAP files, many messages at a time (the counterpart of mcap_reader).

A log's views are thousands of small messages (some 150 per simulated second), and
handing them to a writer one call each cost more than building them. Here a batch
of messages of one channel, laid out in one buffer (``Messages``: each message
preceded by room for its record header), becomes Message records with one compiled
loop for all the headers (encoders.message_heads), and the buffer is appended to the
open chunk as it is. What the file holds is what any MCAP writer writes for the same calls: the
schema and channel records in the chunk of the channel's first message (and again in
the summary), sequence numbers from 1 on each channel, the publish time equal to the
log time, chunks of about ``chunk_size`` bytes before compression each followed by
its message indexes, metadata between chunks, and a summary (schemas, channels,
statistics, metadata and chunk indexes, summary offsets; https://mcap.dev/spec).
Every chunk carries the CRC-32 of its records and the summary is checked by the
footer's; the data section's CRC is left 0 ("not computed", as the spec allows): it
would cover the chunks a second time.

Each chunk goes to the file in one write as soon as it is full, so a process killed
mid-run leaves a file that reads up to its last complete chunk.
"""
from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

import numpy as np

MAGIC = b"\x89MCAP0\r\n"
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_MESSAGE_INDEX, _CHUNK_INDEX, _STATISTICS, _METADATA = 0x07, 0x08, 0x0B, 0x0C
_METADATA_INDEX, _SUMMARY_OFFSET, _DATA_END = 0x0D, 0x0E, 0x0F
#: A Message record before its data: opcode, record length, channel id, sequence,
#: log time, publish time.
HEAD = 1 + 8 + 2 + 4 + 8 + 8
COMPRESSIONS = ("zstd", "lz4", None)


class Messages:
    """n messages in one uint8 buffer, message i at ``buf[starts[i] + HEAD :
    starts[i + 1]]``: the HEAD bytes before each are left for its record header, so the
    batch is written without a copy per message. ``messages[i]`` is message i's bytes."""

    def __init__(self, buf: np.ndarray, starts: np.ndarray):
        self.buf, self.starts = buf, starts

    @classmethod
    def rows(cls, rows: np.ndarray) -> "Messages":
        """Messages of equal length: row i of an (n, HEAD + size) array, message in
        ``rows[i, HEAD:]``."""
        n, width = rows.shape
        return cls(rows.reshape(-1), np.arange(n + 1, dtype=np.int64) * width)

    def __len__(self) -> int:
        return len(self.starts) - 1

    def __getitem__(self, i: int) -> bytes:
        return self.buf[self.starts[i] + HEAD:self.starts[i + 1]].tobytes()


def _str(s: str) -> bytes:
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def _map(d: dict[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in sorted(d.items()))
    return struct.pack("<I", len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


class _Compressor:
    """A chunk's records compressed as the MCAP spec names it (zstd or lz4 frames)."""

    def __init__(self, kind: str | None, level: int):
        self.kind = kind or ""
        if kind == "zstd":
            import zstandard
            self.compress = zstandard.ZstdCompressor(level=level).compress
        elif kind == "lz4":
            import lz4.frame
            self.compress = lz4.frame.compress
        elif kind is None:
            self.compress = lambda records: records
        else:
            raise ValueError(f"unknown compression {kind!r}; known: zstd, lz4")


class McapWriter:
    """An MCAP file written as it goes (module docstring): register a ``schema`` and a
    ``channel`` (once, with the channel's first message), then write ``message`` (one)
    or ``messages`` (a batch) on it, and ``metadata`` records at any point; ``close``
    writes the summary and the footer. ``compression``: "zstd" (at ``level``), "lz4"
    or None."""

    def __init__(self, path: str | Path, *, library: str, compression: str | None,
                 level: int, chunk_size: int):
        self._compressor = _Compressor(compression, level)
        self._chunk_size = chunk_size
        self._f = open(path, "wb", buffering=0)
        self._pos = 0
        self._schemas: list[bytes] = []           # Schema records by id - 1
        self._schema_ids: dict[tuple, int] = {}
        self._schemas_written: set[int] = set()   # those already in a chunk
        self._channels: list[tuple[int, bytes]] = []   # (schema id, Channel record)
        self._counts: list[int] = []              # messages per channel
        self._metadata_index: list[bytes] = []
        self._chunk_index: list[bytes] = []
        self._start = self._end = None
        self._new_chunk()
        self._write([MAGIC, _record(_HEADER, _str("") + _str(library))])

    # -- registering ----------------------------------------------------------------

    def schema(self, name: str, encoding: str, data: bytes) -> int:
        """The id of a schema (the same schema registered twice gets one id); it goes
        into the file with the first channel that uses it."""
        key = (name, encoding, bytes(data))
        if key not in self._schema_ids:
            sid = len(self._schemas) + 1
            self._schema_ids[key] = sid
            self._schemas.append(_record(_SCHEMA, struct.pack("<H", sid) + _str(name)
                                         + _str(encoding) + struct.pack("<I", len(data))
                                         + bytes(data)))
        return self._schema_ids[key]

    def channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        """The id of a new channel, whose record (and its schema's, the first time) go
        into the open chunk: register a channel with its first message."""
        cid = len(self._channels) + 1
        if schema_id not in self._schemas_written:
            self._schemas_written.add(schema_id)
            self._append(self._schemas[schema_id - 1])
        record = _record(_CHANNEL, struct.pack("<HH", cid, schema_id) + _str(topic)
                         + _str(message_encoding) + _map({}))
        self._channels.append((schema_id, record))
        self._append(record)
        self._counts.append(0)
        return cid

    # -- writing --------------------------------------------------------------------

    def message(self, channel: int, log_time: int, *parts) -> None:
        """One message on ``channel`` at ``log_time`` [ns]: the bytes of ``parts``
        (bytes-like objects) one after the other."""
        size = HEAD
        for part in parts:
            size += len(part)
        seq = self._counts[channel - 1] = self._counts[channel - 1] + 1
        singles = self._singles.get(channel)
        if singles is None:
            singles = self._singles[channel] = []
        singles.append((log_time, self._size))
        self._pieces.append(struct.pack("<BQHIQQ", _MESSAGE, size - 9, channel, seq,
                                        log_time, log_time))
        self._pieces.extend(parts)
        self._size += size
        self._span(log_time, log_time)

    def messages(self, channel: int, log_time: np.ndarray, batch: Messages,
                 lo: int = 0, hi: int | None = None) -> None:
        """Messages ``lo`` to ``hi`` of a batch on ``channel``, at ``log_time`` [ns, one
        per message of the batch, in order]; their header room in ``batch.buf`` is
        filled in. A chunk is written after the message that fills it, as if the
        messages came one by one."""
        hi = len(batch) if hi is None else hi
        if hi <= lo:
            return
        from .encoders import message_heads
        starts = batch.starts
        message_heads(batch.buf, starts, lo, hi, channel, self._counts[channel - 1] + 1,
                      log_time)
        self._counts[channel - 1] += hi - lo
        while lo < hi:
            full = int(np.searchsorted(starts, starts[lo] + self._chunk_size - self._size))
            end = min(hi, max(full, lo + 1))
            self._batches.setdefault(channel, []).append(
                (log_time[lo:end], starts[lo:end] + (self._size - starts[lo])))
            self._append(batch.buf[starts[lo]:starts[end]])
            self._span(int(log_time[lo]), int(log_time[end - 1]))
            lo = end

    def _span(self, lo: int, hi: int) -> None:
        """Messages from ``lo`` to ``hi`` [ns] went into the open chunk; write it once
        it is full."""
        if self._chunk_start is None or lo < self._chunk_start:
            self._chunk_start = lo
        if self._chunk_end is None or hi > self._chunk_end:
            self._chunk_end = hi
        if self._size >= self._chunk_size:
            self._flush()

    def metadata(self, name: str, record: dict[str, str]) -> None:
        """A metadata record (between chunks: the open chunk is written first)."""
        self._flush()
        data = _record(_METADATA, _str(name) + _map(record))
        self._metadata_index.append(_record(_METADATA_INDEX, struct.pack(
            "<QQ", self._pos, len(data)) + _str(name)))
        self._write([data])

    def close(self) -> None:
        """Write the open chunk, the summary and the footer, and close the file."""
        if self._f.closed:
            return
        self._flush()
        self._write([_record(_DATA_END, struct.pack("<I", 0))])   # 0: no data CRC
        summary_start = self._pos
        schema_ids = sorted(self._schemas_written)
        counts = b"".join(struct.pack("<HQ", c + 1, k) for c, k in enumerate(self._counts))
        stats = _record(_STATISTICS, struct.pack(
            "<QHIIIIQQ", sum(self._counts), len(schema_ids), len(self._channels), 0,
            len(self._metadata_index), len(self._chunk_index), self._start or 0,
            self._end or 0) + struct.pack("<I", len(counts)) + counts)
        groups = [(_SCHEMA, b"".join(self._schemas[s - 1] for s in schema_ids)),
                  (_CHANNEL, b"".join(record for _, record in self._channels)),
                  (_STATISTICS, stats),
                  (_METADATA_INDEX, b"".join(self._metadata_index)),
                  (_CHUNK_INDEX, b"".join(self._chunk_index))]
        summary, offsets, at = [], [], summary_start
        for op, data in groups:
            if data:
                offsets.append(_record(_SUMMARY_OFFSET, struct.pack("<BQQ", op, at, len(data))))
                summary.append(data)
                at += len(data)
        summary += offsets
        footer = struct.pack("<BQQQ", _FOOTER, 8 + 8 + 4, summary_start,
                             at)                        # at: where the offsets start
        crc = zlib.crc32(footer, zlib.crc32(b"".join(summary)))
        self._write(summary + [footer, struct.pack("<I", crc), MAGIC])
        self._f.close()

    # -- chunks ---------------------------------------------------------------------

    def _new_chunk(self) -> None:
        self._pieces: list = []
        self._size = 0
        # message index entries by channel: (log time, offset) of single messages,
        # arrays of both for batches
        self._singles: dict[int, list[tuple[int, int]]] = {}
        self._batches: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        self._chunk_start = self._chunk_end = None

    def _append(self, piece) -> None:
        self._pieces.append(piece)
        self._size += len(piece)

    def _flush(self) -> None:
        """Write the open chunk (if it holds anything) and its message indexes."""
        if not self._pieces:
            return
        records = b"".join(self._pieces)
        data = self._compressor.compress(records)
        kind = self._compressor.kind
        start, end = self._chunk_start or 0, self._chunk_end or 0
        head = struct.pack("<QQQI", start, end, len(records), zlib.crc32(records)) + \
            _str(kind) + struct.pack("<Q", len(data))
        chunk_at, chunk_size = self._pos, 9 + len(head) + len(data)
        indexes, offsets, at = [], [], chunk_at + chunk_size
        for channel in sorted(self._singles.keys() | self._batches.keys()):
            entries = self._entries(channel).astype("<u8").tobytes()
            offsets.append(struct.pack("<HQ", channel, at))
            indexes.append(_record(_MESSAGE_INDEX, struct.pack("<HI", channel, len(entries))
                                   + entries))
            at += len(indexes[-1])
        offset_map = b"".join(offsets)
        self._chunk_index.append(_record(_CHUNK_INDEX, struct.pack(
            "<QQQQ", start, end, chunk_at, chunk_size) + struct.pack("<I", len(offset_map))
            + offset_map + struct.pack("<Q", at - chunk_at - chunk_size) + _str(kind)
            + struct.pack("<QQ", len(data), len(records))))
        self._start = start if self._start is None else min(self._start, start)
        self._end = end if self._end is None else max(self._end, end)
        self._write([struct.pack("<BQ", _CHUNK, len(head) + len(data)), head, data] + indexes)
        self._new_chunk()

    def _entries(self, channel: int) -> np.ndarray:
        """The open chunk's message index of ``channel``: (log time, offset) pairs in
        the order of the file."""
        singles, batches = self._singles.get(channel), self._batches.get(channel, [])
        parts = [np.array(singles, np.int64)] if singles else []
        parts += [np.column_stack((t, o)) for t, o in batches]
        entries = parts[0] if len(parts) == 1 else np.concatenate(parts)
        if singles and batches:
            entries = entries[np.argsort(entries[:, 1], kind="stable")]
        return entries

    def _write(self, parts: list) -> None:
        """``parts`` at the end of the file, in one system call when the system takes
        them whole (a chunk is on disk entirely, or not at all, unless the disk fills)."""
        size = sum(len(p) for p in parts)
        done = os.writev(self._f.fileno(), parts)
        if done < size:                  # a short write: the rest, piece by piece
            rest = memoryview(b"".join(parts))[done:]
            while rest:
                rest = rest[os.write(self._f.fileno(), rest):]
        self._pos += size
