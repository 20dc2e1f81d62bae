"""JSON text for many small messages at once, built with numpy.

The plot channels of a log are one JSON message per 1/30 s of walking; printing their
numbers one by one (``'%.9g' % x``) costs more than the walk itself. Here every
number has the same width, so a message is a fixed template with slots, and a whole
block of messages is filled in one go: ``d.dddddddde+xxx`` with DIGITS significant
digits (a leading space or minus sign, a three-digit exponent), non-finite values as
``null`` padded with spaces (JSON has no NaN). Valid JSON that any parser reads.
"""
from __future__ import annotations

import numpy as np

#: Significant digits of each number (viewing only: the log's samples are exact); a
#: multiple of three (the digits are printed three at a time).
DIGITS = 9
#: Characters per number: sign, digit, point, DIGITS - 1 digits, e, sign, 3 digits.
WIDTH = DIGITS + 7


#: Powers of ten, and the three characters of every number 0..999.
_POW10 = 10.0 ** np.arange(-200, 201)
_THREE = np.frombuffer("".join(f"{k:03d}" for k in range(1000)).encode(),
                       np.uint8).reshape(1000, 3)


def numbers(values: np.ndarray) -> np.ndarray:
    """The text of every value: an array of shape values.shape + (WIDTH,), uint8."""
    v = np.asarray(values, dtype=float)
    flat = v.ravel()
    finite = np.isfinite(flat)
    a = np.abs(np.where(finite, flat, 0.0))
    nz = a > 0
    e = np.zeros(len(flat), np.int64)
    e[nz] = np.floor(np.log10(a[nz])).astype(np.int64)
    # the DIGITS leading digits: a / 10**(e - DIGITS + 1), scaled in two finite steps
    half = e // 2
    m = np.rint(a * _POW10[200 - half] * _POW10[200 + half - e + DIGITS - 1])
    over = m >= 10.0 ** DIGITS                # log10 rounded down across a power of ten
    m[over] = np.rint(m[over] / 10)
    e[over] += 1
    groups = []                               # DIGITS = 9: three groups of three
    for k in range(DIGITS // 3 - 1, -1, -1):
        g = np.floor(m / 10.0 ** (3 * k))
        m -= g * 10.0 ** (3 * k)
        groups.append(_THREE[g.astype(np.int64)])
    digits = np.hstack(groups)
    out = np.empty((len(flat), WIDTH), np.uint8)
    out[:, 0] = np.where(flat < 0, ord("-"), ord(" "))
    out[:, 1] = digits[:, 0]
    out[:, 2] = ord(".")
    out[:, 3:DIGITS + 2] = digits[:, 1:]
    out[:, DIGITS + 2] = ord("e")
    out[:, DIGITS + 3] = np.where(e < 0, ord("-"), ord("+"))
    out[:, DIGITS + 4:] = _THREE[np.abs(e)]
    out[~finite] = np.frombuffer(b"null".rjust(WIDTH), np.uint8)
    return out.reshape(v.shape + (WIDTH,))


class Template:
    """A JSON text with number slots, ``%s`` in ``text``: ``fill`` writes one message
    per row of values (as many columns as slots)."""

    def __init__(self, text: str):
        pieces = text.split("%s")
        self.slots = len(pieces) - 1
        row, at = bytearray(), []
        for i, piece in enumerate(pieces):
            row += piece.encode()
            if i < self.slots:
                at.append(len(row))
                row += b" " * WIDTH
        self.row = np.frombuffer(bytes(row), np.uint8)
        self._at = (np.array(at)[:, None] + np.arange(WIDTH)).ravel()

    def fill(self, text: np.ndarray) -> list[bytes]:
        """Messages from numbers already turned into text (``numbers``), shape
        (n, slots, WIDTH)."""
        n, size = len(text), len(self.row)
        out = np.repeat(self.row[None], n, axis=0)
        out[:, self._at] = text.reshape(n, -1)
        flat = out.tobytes()
        return [flat[i * size:(i + 1) * size] for i in range(n)]
