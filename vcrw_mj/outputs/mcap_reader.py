"""Reading MCAP files chunk by chunk, by channel and time window, in bounded memory.

A complete file is read through its chunk index (the summary section, checked
against the footer's CRC): only the chunks that overlap the asked window are read
and decompressed. A file without a valid summary (its writer was killed before the
footer) is read from the start, record by record. Either way memory holds one chunk
at a time, whatever the file's size; chunk CRCs are checked, and anything that does
not parse is a LogError (the vcrw log reader, mcap_log, builds on this).
"""
from __future__ import annotations

import math
import os
import zlib
from collections.abc import Iterable, Iterator
from pathlib import Path

from reference_solver.errors import InputError


class LogError(InputError):
    """A file that is not a readable VCRW log: missing, not MCAP, corrupt, truncated."""


MCAP_MAGIC = b"\x89MCAP0\r\n"
#: Footer record: opcode, length, summary_start, summary_offset_start, summary_crc,
#: then the closing magic.
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4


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


def _corrupt(path, e: Exception) -> LogError:
    return LogError(f"{path} is not a valid MCAP log (corrupt or not MCAP): "
                    f"{str(e) or type(e).__name__}")


class LogReader:
    """An MCAP file opened for reading (see the module docstring): ``metadata`` (records
    by name), ``truncated`` (it ends before its footer) and ``messages``."""

    def __init__(self, path: str | Path):
        self.path = path
        try:
            self._f = open(path, "rb")
        except OSError as e:
            raise LogError(f"cannot read log {path}: {e.strerror}") from None
        try:
            head = self._f.read(len(MCAP_MAGIC))
            if not head:
                raise LogError(f"{path} is empty")
            if not MCAP_MAGIC.startswith(head):
                raise LogError(f"{path} is not an MCAP file (it does not start with the "
                               "MCAP magic)")
            self._summary = self._read_summary()
            if self._summary is not None:
                self.metadata, self.truncated = self._indexed_metadata(), False
            else:
                self.metadata, self.truncated = self._scan_metadata()
        except BaseException:
            self._f.close()
            raise

    def __enter__(self) -> "LogReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._f.close()

    def _read_summary(self):
        """The summary section if the file ends with a footer whose summary CRC holds."""
        from mcap.reader import SeekingReader
        size = os.fstat(self._f.fileno()).st_size
        if size < 2 * len(MCAP_MAGIC) + _FOOTER_SIZE:
            return None
        self._f.seek(size - len(MCAP_MAGIC) - _FOOTER_SIZE)
        tail = self._f.read(_FOOTER_SIZE + len(MCAP_MAGIC))
        if tail[-len(MCAP_MAGIC):] != MCAP_MAGIC or tail[0] != 0x02:
            return None
        start = int.from_bytes(tail[9:17], "little")
        crc = int.from_bytes(tail[25:29], "little")
        footer_at = size - len(MCAP_MAGIC) - _FOOTER_SIZE
        if not 0 < start <= footer_at:
            return None
        self._f.seek(start)
        if crc and zlib.crc32(self._f.read(footer_at - start) + tail[:25]) != crc:
            return None
        try:
            self._f.seek(0)
            summary = SeekingReader(self._f, validate_crcs=True).get_summary()
        except Exception:
            return None
        return summary if summary is not None and summary.chunk_indexes else None

    def _indexed_metadata(self) -> dict[str, dict[str, str]]:
        from mcap.records import Metadata
        from mcap.stream_reader import StreamReader
        out = {}
        try:
            for index in self._summary.metadata_indexes:
                self._f.seek(index.offset)
                rec = next(StreamReader(self._f, skip_magic=True).records)
                if not isinstance(rec, Metadata):
                    raise LogError(f"{self.path}: a metadata index points at a "
                                   f"{type(rec).__name__}")
                out[rec.name] = dict(rec.metadata)
        except LogError:
            raise
        except Exception as e:
            raise _corrupt(self.path, e) from None
        return out

    def _stream(self, emit_chunks: bool):
        from mcap.stream_reader import StreamReader
        self._f.seek(0)
        return StreamReader(_StrictFile(self._f), validate_crcs=True,
                            record_size_limit=None, emit_chunks=emit_chunks).records

    def _scan_metadata(self) -> tuple[dict[str, dict[str, str]], bool]:
        """Metadata and whether the file ends early, from one pass over its records
        (chunks are skipped, not decompressed)."""
        from mcap.exceptions import EndOfFile
        from mcap.records import Footer, Metadata
        out, ended = {}, False
        try:
            for rec in self._stream(emit_chunks=True):
                if isinstance(rec, Metadata):
                    out[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Footer):
                    ended = True
        except EndOfFile:
            pass
        except Exception as e:  # mcap, struct and unicode errors alike: corrupt input
            raise _corrupt(self.path, e) from None
        return out, not ended

    def messages(self, topics: Iterable[str], start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log time [ns], payload) of the messages on ``topics`` logged in
        [start_ns, end_ns] (None: open), in file order."""
        from mcap.exceptions import EndOfFile
        from mcap.reader import breakup_chunk
        from mcap.records import Channel, Chunk, Message
        from mcap.data_stream import ReadDataStream
        topics = set(topics)
        lo = -1 if start_ns is None else start_ns
        hi = math.inf if end_ns is None else end_ns
        try:
            if self._summary is not None:
                ids = {c.id: c.topic for c in self._summary.channels.values()
                       if c.topic in topics}
                for index in self._summary.chunk_indexes:
                    if index.message_end_time < lo or index.message_start_time > hi:
                        continue
                    self._f.seek(index.chunk_start_offset + 1 + 8)
                    chunk = Chunk.read(ReadDataStream(self._f))
                    for rec in breakup_chunk(chunk, validate_crc=True):
                        if (isinstance(rec, Message) and rec.channel_id in ids
                                and lo <= rec.log_time <= hi):
                            yield ids[rec.channel_id], rec.log_time, rec.data
                return
            ids = {}
            for rec in self._stream(emit_chunks=True):
                if not isinstance(rec, Chunk):
                    continue
                for inner in breakup_chunk(rec, validate_crc=True):
                    if isinstance(inner, Channel):
                        ids[inner.id] = inner.topic
                    elif (isinstance(inner, Message) and ids.get(inner.channel_id) in topics
                          and lo <= inner.log_time <= hi):
                        yield ids[inner.channel_id], inner.log_time, inner.data
        except EndOfFile:
            return
        except LogError:
            raise
        except Exception as e:  # mcap, struct, zstd, lz4 and unicode errors: corrupt
            raise _corrupt(self.path, e) from None
