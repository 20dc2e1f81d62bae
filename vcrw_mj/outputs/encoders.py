"""Compiled loops (numba) of the log writer: the rows each stream takes from the
engine's arrays, the sample blocks, the view messages and the MCAP record headers,
many at a time.

A log's views are some 150 small messages per simulated second; built with numpy,
field by field, they cost more than a fast rollout, because every array operation
pays its call overhead per field and touches every byte several times. These loops
write each message's bytes once, straight into the buffer the MCAP writer appends to
its chunk (mcap_writer.Messages: ``head`` free bytes before each message for its
record header). What they write is fixed by the tests: the JSON numbers read back as
``'%.8e'`` prints them, the protobuf messages are byte for byte foxglove-sdk's
encoding of the same fields (proto3: a number equal to zero is left out, lengths and
integers are varints), and the sample blocks read back bit for bit.

All the compiled functions live in this one module: numba's on-disk cache checks
only the source file of the function it compiles, and a function compiled together
with helpers from another file would not see their edits.
"""
from __future__ import annotations

import numpy as np
from numba import njit

#: Powers of ten 1e-200 .. 1e200: any double is scaled to nine digits in two steps.
_POW10 = 10.0 ** np.arange(-200, 201)
#: 10**k at index k + 330, k = -330 .. 309 (correctly rounded; 0 and inf at the ends):
#: where a decimal exponent starts.
_DECADES = np.array([float(f"1e{k}") for k in range(-330, 310)])
#: The three characters of 0 .. 999.
_TRIPLES = np.array([[48 + k // 100, 48 + k // 10 % 10, 48 + k % 10] for k in range(1000)],
                    np.uint8)
_NULL = np.frombuffer(b"null".rjust(16), np.uint8)
_U1000, _U1E6 = np.uint64(1000), np.uint64(1000000)

#: The helpers below are inlined where they are used (numba's own inlining): a
#: compiled call that takes arrays counts their references, which costs more than
#: what these helpers do.
_inline = njit(cache=True, inline="always")


@njit(cache=True)
def fill_template(values, bits, cols, row, slots, head):
    """Row i of the (n, head + len(row)) result: ``head`` bytes left free, then
    ``row`` with ``values[i, cols[j]]`` written into the 16 bytes at ``slots[j]``:
    ``-1.23456789e+000`` (nine significant digits; a space for the sign of a
    positive number), or ``null`` padded with spaces if not finite. ``bits``:
    ``values`` viewed as int64. (The loop body is spelt out: a compiled helper that
    takes arrays counts their references on every call, which costs more than its
    work.)"""
    n, size = values.shape[0], row.shape[0]
    out = np.empty((n, head + size), np.uint8)
    for i in range(n):
        line = out[i]
        for j in range(size):
            line[head + j] = row[j]
        for c in range(cols.shape[0]):
            v = values[i, cols[c]]
            at = head + slots[c]
            binary = (bits[i, cols[c]] >> 52) & 0x7FF        # the biased binary exponent
            if binary == 0x7FF:                               # inf or nan
                for j in range(16):
                    line[at + j] = _NULL[j]
                continue
            a = abs(v)
            k, e = np.uint64(0), 0
            if a != 0:
                # the decimal exponent: floor(log10 a), from the binary one (78913 / 2**18
                # is log10(2) to the precision this needs) and one comparison; a
                # subnormal number through log10
                if binary == 0:
                    e = int(np.floor(np.log10(a)))
                else:
                    e = ((binary - 1023) * 78913) >> 18
                    if a >= _DECADES[e + 331]:
                        e += 1
                half = e >> 1
                m = np.rint(a * _POW10[200 - half] * _POW10[200 + half - e + 8])
                if m >= 1e9:                  # a rounded up to the next power of ten
                    m = np.rint(m / 10)
                    e += 1
                k = np.uint64(m)
            # the nine digits in three triples (unsigned: numba's signed division
            # rounds towards minus infinity, as Python's does, and that costs)
            hi = np.int64(k // _U1E6)
            k3 = np.int64(k // _U1000)
            mid, lo = k3 - hi * 1000, np.int64(k) - k3 * 1000
            line[at] = 45 if v < 0 else 32
            line[at + 1] = _TRIPLES[hi, 0]
            line[at + 2] = 46
            line[at + 3] = _TRIPLES[hi, 1]
            line[at + 4] = _TRIPLES[hi, 2]
            for j in range(3):
                line[at + 5 + j] = _TRIPLES[mid, j]
                line[at + 8 + j] = _TRIPLES[lo, j]
            line[at + 11] = 101
            line[at + 12] = 45 if e < 0 else 43
            x = abs(e)
            for j in range(3):
                line[at + 13 + j] = _TRIPLES[x, j]
    return out


# -- sample rows ----------------------------------------------------------------------

#: pick and gather take the engines' arrays as they come, in any strides: one
#: signature each (any layout), so that a new layout does not compile them again.
_PICK = "uint8[::1](float64[:], float64[::1], int64[::1])"
_GATHER = ("UniTuple(float64[:, ::1], 3)(uint8[::1], int64[::1], float64[:], "
           + ", ".join(["float64[:, :]"] * 6) + ")")


@njit(_PICK, cache=True)
def pick(t, rates, last):
    """Which streams take each sample: bit s of the result's entry i is set when
    stream s takes sample i, the first one of each new 1/rates[s] interval after
    interval ``last[s]`` (rates[s] < 0: every sample, 0: none); ``last`` is updated.
    A sample at a non-finite time is taken by the every-sample streams only."""
    n = t.shape[0]
    flags = np.zeros(n, np.uint8)
    for s in range(rates.shape[0]):
        rate, bit = rates[s], 1 << s
        if rate < 0:
            for i in range(n):
                flags[i] |= bit
        elif rate > 0:
            m = last[s]
            for i in range(n):
                x = t[i] * rate + 1e-9
                if np.isfinite(x):
                    k = int(np.floor(x))
                    if k > m:
                        flags[i] |= bit
                        m = k
            last[s] = m
    return flags


@_inline
def _put(out, r, c, a, i):
    for j in range(a.shape[1]):
        out[r, c + j] = a[i, j]
    return c + a.shape[1]


@njit(_GATHER, cache=True)
def gather(flags, finite, t, q, qd, ff, sl, sf, u):
    """The rows each of three streams takes (bit s of ``flags``; stream s only where
    the first ``finite[s]`` columns are finite), as three float64 tables in the
    columns t, q, qd, ff, sl, sf, u (2-D, any strides; u may have no columns)."""
    width = 1 + q.shape[1] + qd.shape[1] + ff.shape[1] + sl.shape[1] + sf.shape[1] + u.shape[1]
    n = t.shape[0]
    tables = []
    for s in range(3):
        bit = 1 << s
        count = 0
        for i in range(n):
            count += (flags[i] & bit) != 0
        out = np.empty((count, width))
        r = 0
        for i in range(n):
            if flags[i] & bit:
                out[r, 0] = t[i]
                c = _put(out, r, 1, q, i)
                c = _put(out, r, c, qd, i)
                c = _put(out, r, c, ff, i)
                c = _put(out, r, c, sl, i)
                c = _put(out, r, c, sf, i)
                _put(out, r, c, u, i)
                ok = True
                for j in range(finite[s]):
                    ok = ok and np.isfinite(out[r, j])
                r += ok
        tables.append(out[:r])
    return tables[0], tables[1], tables[2]


@njit(cache=True)
def block_ends(t, size, span):
    """Where the rows at times ``t`` are cut into blocks: a block ends before the first
    row not within ``span`` of its first (or not comparable with it: NaN), or after
    ``size`` rows, and holds one row at least. The ends of the finished blocks; the
    rows after the last may still grow into one."""
    n, start = t.shape[0], 0
    ends = []
    while start < n:
        rest, cut = n - start, min(size, n - start)
        for i in range(cut):
            if not abs(t[start + i] - t[start]) < span:
                cut = i
                break
        if cut == rest and rest < size:
            break
        start += max(1, cut)
        ends.append(start)
    return np.array(ends, np.int64)


# -- protobuf -------------------------------------------------------------------------

@_inline
def _vsize(v):
    """Bytes of the varint of v >= 0."""
    n = 1
    while v >= 128:
        v >>= 7
        n += 1
    return n


@_inline
def _varint(buf, j, v):
    while v >= 128:
        buf[j] = (v & 127) | 128
        v >>= 7
        j += 1
    buf[j] = v
    return j + 1


@_inline
def _copy(buf, j, data):
    for k in range(data.shape[0]):
        buf[j + k] = data[k]
    return j + data.shape[0]


@_inline
def _dsize(x):
    """Bytes of a double field holding x (left out when zero)."""
    return 0 if x == 0.0 else 9


@_inline
def _double(buf, j, key, x, scratch):
    """A double field: key and the eight bytes of x (through ``scratch``, one float64);
    nothing for zero."""
    if x == 0.0:
        return j
    scratch[0] = x
    raw = scratch.view(np.uint8)
    buf[j] = key
    for k in range(8):
        buf[j + 1 + k] = raw[k]
    return j + 9


@_inline
def _stamp_size(ns):
    """Bytes of foxglove.Timestamp's fields (sec, nsec) for ``ns`` nanoseconds."""
    sec, nsec = ns // 1000000000, ns % 1000000000
    return (0 if sec == 0 else 1 + _vsize(sec)) + (0 if nsec == 0 else 1 + _vsize(nsec))


@_inline
def _stamp(buf, j, key, ns):
    """A foxglove.Timestamp field (a nested message, written even when empty)."""
    sec, nsec = ns // 1000000000, ns % 1000000000
    buf[j] = key
    j = _varint(buf, j + 1, _stamp_size(ns))
    if sec != 0:
        buf[j] = 0x08
        j = _varint(buf, j + 1, sec)
    if nsec != 0:
        buf[j] = 0x10
        j = _varint(buf, j + 1, nsec)
    return j


@_inline
def _nested(buf, j, key, size):
    """The key and length of a nested message field of ``size`` bytes."""
    buf[j] = key
    return _varint(buf, j + 1, size)


@_inline
def _field_size(size):
    """Bytes of a nested field of ``size`` bytes: key, length, content."""
    return 1 + _vsize(size) + size


@njit(cache=True)
def _starts(sizes, head):
    starts = np.zeros(sizes.shape[0] + 1, np.int64)
    for i in range(sizes.shape[0]):
        starts[i + 1] = starts[i] + head + sizes[i]
    return starts


@_inline
def _transform_size(ns, x, z, qy, qw, parent, child):
    """Bytes of one FrameTransform: timestamp, parent and child frame (constant
    string fields), translation (x, z) and rotation (y, w)."""
    return (_field_size(_stamp_size(ns)) + parent.shape[0] + child.shape[0]
            + _field_size(_dsize(x) + _dsize(z)) + _field_size(_dsize(qy) + _dsize(qw)))


@njit(cache=True)
def frame_transforms(ns, pose, parent, children, child_at, head):
    """foxglove.FrameTransforms, one per row: for frame f, a transform at ``ns[i]``
    from ``parent`` to ``children[child_at[f]:child_at[f + 1]]`` (both encoded string
    fields), translated by (x, 0, z) and turned by ``angle`` about y, from ``pose[i,
    f]`` = (x, z, angle). Returns the buffer and the starts of the messages, each
    after ``head`` free bytes."""
    n, frames = pose.shape[0], pose.shape[1]
    qy, qw = np.sin(pose[:, :, 2] / 2), np.cos(pose[:, :, 2] / 2)
    sizes = np.zeros(n, np.int64)
    for i in range(n):
        for f in range(frames):
            sizes[i] += _field_size(_transform_size(
                ns[i], pose[i, f, 0], pose[i, f, 1], qy[i, f], qw[i, f], parent,
                children[child_at[f]:child_at[f + 1]]))
    starts = _starts(sizes, head)
    buf = np.empty(starts[n], np.uint8)
    scratch = np.empty(1, np.float64)
    for i in range(n):
        j = starts[i] + head
        for f in range(frames):
            x, z, y, w = pose[i, f, 0], pose[i, f, 1], qy[i, f], qw[i, f]
            child = children[child_at[f]:child_at[f + 1]]
            j = _nested(buf, j, 0x0A, _transform_size(ns[i], x, z, y, w, parent, child))
            j = _stamp(buf, j, 0x0A, ns[i])
            j = _copy(buf, j, parent)
            j = _copy(buf, j, child)
            j = _nested(buf, j, 0x22, _dsize(x) + _dsize(z))
            j = _double(buf, j, 0x09, x, scratch)
            j = _double(buf, j, 0x19, z, scratch)
            j = _nested(buf, j, 0x2A, _dsize(y) + _dsize(w))
            j = _double(buf, j, 0x11, y, scratch)
            j = _double(buf, j, 0x21, w, scratch)
    return buf, starts


@_inline
def _line_size(points, line_head, line_tail):
    size = line_head.shape[0] + line_tail.shape[0]
    for k in range(points.shape[0]):
        size += _field_size(_dsize(points[k, 0]) + _dsize(points[k, 1]))
    return size


@_inline
def _entity_size(ns, points, ident, line_head, line_tail, with_line):
    size = _field_size(_stamp_size(ns)) + ident.shape[0]
    if with_line:
        size += _field_size(_line_size(points, line_head, line_tail))
    return size


@njit(cache=True)
def line_updates(ns, points, ident, line_head, line_tail, head, with_line=True):
    """foxglove.SceneUpdate, one per row: one entity at ``ns[i]`` (``ident``: its
    encoded frame_id and id fields) holding one line: ``line_head`` (its fields
    before the points), the points ``points[i]`` (x, z), ``line_tail`` (the fields
    after); without ``with_line`` the entity is empty (a walker without springs).
    Buffer and starts as for ``frame_transforms``."""
    n = points.shape[0]
    sizes = np.zeros(n, np.int64)
    for i in range(n):
        sizes[i] = _field_size(_entity_size(ns[i], points[i], ident, line_head, line_tail,
                                            with_line))
    starts = _starts(sizes, head)
    buf = np.empty(starts[n], np.uint8)
    scratch = np.empty(1, np.float64)
    for i in range(n):
        p = points[i]
        j = _nested(buf, starts[i] + head, 0x12,
                    _entity_size(ns[i], p, ident, line_head, line_tail, with_line))
        j = _stamp(buf, j, 0x0A, ns[i])
        j = _copy(buf, j, ident)
        if not with_line:
            continue
        j = _nested(buf, j, 0x5A, _line_size(p, line_head, line_tail))
        j = _copy(buf, j, line_head)
        for k in range(p.shape[0]):
            j = _nested(buf, j, 0x2A, _dsize(p[k, 0]) + _dsize(p[k, 1]))
            j = _double(buf, j, 0x09, p[k, 0], scratch)
            j = _double(buf, j, 0x19, p[k, 1], scratch)
        j = _copy(buf, j, line_tail)
    return buf, starts


@njit(cache=True)
def sample_blocks(rows, raw, ends, constant, head):
    """vcrw.SampleBlock messages of the blocks ``rows[ends[b - 1]:ends[b]]`` (an
    (n, columns) float64 table; ``raw`` the same as uint8, (n, 8 columns)): t_first,
    t_last, n, the ``constant`` fields (the layout and the encoding), and the data:
    the block's values column by column, the eight bytes of each transposed (byte k
    of column j of row i at (8 j + k) n_block + i). Buffer and starts as for
    ``frame_transforms``."""
    blocks, width = ends.shape[0], raw.shape[1]
    sizes = np.zeros(blocks, np.int64)
    for b in range(blocks):
        n = ends[b] - (ends[b - 1] if b else 0)
        sizes[b] = 18 + 1 + _vsize(n) + constant.shape[0] + _field_size(n * width)
    starts = _starts(sizes, head)
    buf = np.empty(starts[blocks], np.uint8)
    scratch = np.empty(1, np.float64)
    for b in range(blocks):
        a = ends[b - 1] if b else 0
        n = ends[b] - a
        j = starts[b] + head
        for key, x in ((0x09, rows[a, 0]), (0x11, rows[ends[b] - 1, 0])):
            scratch[0] = x            # written even when zero: a field of every block
            buf[j] = key
            for k in range(8):
                buf[j + 1 + k] = scratch.view(np.uint8)[k]
            j += 9
        buf[j] = 0x18
        j = _varint(buf, j + 1, n)
        j = _copy(buf, j, constant)
        j = _nested(buf, j, 0x32, n * width)
        for k in range(width):
            for i in range(n):
                buf[j + i] = raw[a + i, k]
            j += n
    return buf, starts


# -- MCAP ----------------------------------------------------------------------------

@njit(cache=True)
def message_heads(buf, starts, lo, hi, channel, sequence, log_time):
    """The Message record headers of messages ``lo`` to ``hi`` in ``buf`` (each in the
    HEAD = 31 bytes before it, mcap_writer.Messages): opcode 5, record length, channel
    id, sequence numbers from ``sequence`` on, log and publish time ``log_time[i]``
    [ns], little-endian."""
    for i in range(lo, hi):
        at = starts[i]
        buf[at] = 5
        _le(buf, at + 1, starts[i + 1] - at - 9, 8)
        _le(buf, at + 9, channel, 2)
        _le(buf, at + 11, sequence + i - lo, 4)
        _le(buf, at + 15, log_time[i], 8)
        _le(buf, at + 23, log_time[i], 8)


@_inline
def _le(buf, at, value, size):
    """``value`` >= 0 as ``size`` little-endian bytes."""
    for k in range(size):
        buf[at + k] = value & 255
        value >>= 8
