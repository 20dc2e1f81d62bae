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

#: Significant digits of each number (viewing only: the log's samples are exact);
#: ``numbers`` is written for nine (three groups of three).
DIGITS = 9
#: Characters per number: sign, digit, point, DIGITS - 1 digits, e, sign, 3 digits.
WIDTH = DIGITS + 7


#: Powers of ten.
_POW10 = 10.0 ** np.arange(-200, 201)


def _word(text: bytes) -> int:
    """Four characters as one little-endian 32-bit word."""
    return int.from_bytes(text.ljust(4, b"\0"), "little")


#: A number's WIDTH characters are written as four 32-bit words (few, cheap array
#: operations): [sign d0 . d1] [d2 d3 d4 d5] [d6 d7 d8 e] [sign x x x], the nine
#: digits read from three lookups of 0..999 and the exponent from one.
_LEAD = np.array([_word(b"\0%d.%d" % (k // 100, k // 10 % 10)) for k in range(1000)], "<u4")
_THIRD = np.array([ord("0") + k % 10 for k in range(1000)], "<u4")
_SHIFTED = np.array([_word(b"\0%03d" % k) for k in range(1000)], "<u4")   # bytes 1-3
_THREE = np.array([_word(b"%03de" % k) for k in range(1000)], "<u4")        # with the e
_NULL = np.frombuffer(b"null".rjust(WIDTH), "<u4")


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
    m = m.astype(np.int64)
    hi, mid, lo = m // 1_000_000, m // 1000 % 1000, m % 1000
    words = np.empty((len(flat), 4), "<u4")
    words[:, 0] = _LEAD[hi] | np.where(flat < 0, ord("-"), ord(" ")).astype("<u4")
    words[:, 1] = _THIRD[hi] | _SHIFTED[mid]
    words[:, 2] = _THREE[lo]
    words[:, 3] = _SHIFTED[np.abs(e)] | np.where(e < 0, ord("-"), ord("+")).astype("<u4")
    words[~finite] = _NULL
    return words.view(np.uint8).reshape(v.shape + (WIDTH,))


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
