"""The MCAP writer (vcrw_mj.outputs.mcap_writer) against the mcap library's reader:
indexes that point where they say, CRCs that hold, messages in batches and one by one
the same as written, chunks cut where they fill up."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from vcrw_mj.outputs.mcap_writer import HEAD, McapWriter, Messages


def _batch(payloads: list[bytes]) -> Messages:
    """A batch laid out as the encoders lay it out: HEAD free bytes before each."""
    starts = np.cumsum([0] + [HEAD + len(p) for p in payloads])
    buf = np.zeros(starts[-1], np.uint8)
    for at, p in zip(starts, payloads):
        buf[at + HEAD:at + HEAD + len(p)] = np.frombuffer(p, np.uint8)
    return Messages(buf, starts)


def _write(path, compression, chunk_size=4096):
    """Two channels: one written in batches (split into parts), one message by
    message, interleaved, with a metadata record between; what was written."""
    rng = np.random.default_rng(1)
    w = McapWriter(path, library="test", compression=compression, level=-3,
                   chunk_size=chunk_size)
    a = w.channel("/a", "json", w.schema("A", "jsonschema", b"{}"))
    written = {"/a": [], "/b": []}
    t = 0
    for k in range(30):
        payloads = [bytes(rng.integers(0, 4, rng.integers(0, 300)).astype(np.uint8))
                    for _ in range(rng.integers(1, 40))]
        times = np.arange(t, t + len(payloads), dtype=np.int64) * 1000
        batch = _batch(payloads)
        cut = len(payloads) // 2
        w.messages(a, times, batch, 0, cut)
        w.messages(a, times, batch, cut)
        written["/a"] += list(zip(times.tolist(), payloads))
        if k == 0:
            b = w.channel("/b", "protobuf", w.schema("B", "protobuf", b"\x01"))
        data = struct.pack("<d", k)
        w.message(b, int(times[-1]), data[:3], data[3:])
        written["/b"].append((int(times[-1]), data))
        if k == 10:
            w.metadata("m", {"k": "v"})
        t += len(payloads)
    w.close()
    return written


@pytest.mark.parametrize("compression", ["zstd", "lz4", None])
def test_messages_read_back_by_summary_and_by_stream(tmp_path, compression):
    from mcap.reader import make_reader
    from mcap.records import Message
    from mcap.stream_reader import StreamReader
    path = tmp_path / "w.mcap"
    written = _write(path, compression)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        back = {"/a": [], "/b": []}
        seqs = {"/a": [], "/b": []}
        for _, channel, m in reader.iter_messages(log_time_order=False):
            back[channel.topic].append((m.log_time, m.data))
            seqs[channel.topic].append(m.sequence)
            assert m.publish_time == m.log_time
        assert {m.name: m.metadata for m in reader.iter_metadata()} == {"m": {"k": "v"}}
    assert back == written
    assert all(s == list(range(1, len(s) + 1)) for s in seqs.values())
    stats = summary.statistics
    assert stats.message_count == sum(map(len, written.values()))
    assert {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()} \
        == {k: len(v) for k, v in written.items()}
    assert stats.chunk_count == len(summary.chunk_indexes) > 5
    assert (stats.message_start_time, stats.message_end_time) == \
        (0, max(t for v in written.values() for t, _ in v))
    # every record, read as a stream with every CRC checked (chunks, summary)
    with open(path, "rb") as f:
        streamed = [r for r in StreamReader(f, validate_crcs=True).records
                    if isinstance(r, Message)]
    assert len(streamed) == stats.message_count


def test_indexes_point_at_their_records(tmp_path):
    """Each chunk index gives its chunk's offset, time span and message indexes; each
    message index entry the offset of a message of that channel and time."""
    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message, MessageIndex
    from mcap.stream_reader import breakup_chunk
    path = tmp_path / "w.mcap"
    _write(path, "zstd")
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    for index in summary.chunk_indexes:
        assert data[index.chunk_start_offset] == 0x06
        chunk = Chunk.read(ReadDataStream(_at(data, index.chunk_start_offset + 9)))
        messages = [r for r in breakup_chunk(chunk, validate_crc=True)
                    if isinstance(r, Message)]
        assert index.message_start_time == min(m.log_time for m in messages)
        assert index.message_end_time == max(m.log_time for m in messages)
        assert index.uncompressed_size < 4096 + HEAD + 300   # full after one message more
        raw = _decompressed(chunk)
        for channel, at in index.message_index_offsets.items():
            assert data[at] == 0x07
            mi = MessageIndex.read(ReadDataStream(_at(data, at + 9)))
            assert mi.channel_id == channel
            for log_time, offset in mi.records:
                assert raw[offset] == 0x05
                m = Message.read(ReadDataStream(_at(raw, offset + 9)),
                                 int.from_bytes(raw[offset + 1:offset + 9], "little"))
                assert (m.channel_id, m.log_time) == (channel, log_time)


def _at(data: bytes, offset: int):
    import io
    return io.BytesIO(data[offset:])


def _decompressed(chunk) -> bytes:
    import zstandard
    return zstandard.ZstdDecompressor().decompress(chunk.data,
                                                   max_output_size=chunk.uncompressed_size)


def test_a_chunk_is_written_after_the_message_that_fills_it(tmp_path):
    """A batch larger than a chunk is cut where the chunk fills up, as messages written
    one by one would be: every chunk but the last holds at least chunk_size bytes of
    records, and less than chunk_size plus one message."""
    from mcap.reader import make_reader
    path = tmp_path / "big.mcap"
    w = McapWriter(path, library="test", compression=None, level=0, chunk_size=1000)
    c = w.channel("/c", "json", w.schema("C", "jsonschema", b"{}"))
    payloads = [bytes(100)] * 95
    w.messages(c, np.arange(95, dtype=np.int64), _batch(payloads))
    w.close()
    with open(path, "rb") as f:
        sizes = [i.uncompressed_size for i in make_reader(f).get_summary().chunk_indexes]
    assert len(sizes) > 5
    assert all(1000 <= s < 1000 + HEAD + 100 for s in sizes[:-1])
    # all the messages, and the schema and channel records before the first
    assert 0 < sum(sizes) - 95 * (HEAD + 100) < 100
