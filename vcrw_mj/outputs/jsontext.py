"""JSON text for many small messages at once.

The plot channels of a log are one JSON message per 1/30 s of walking; printing their
numbers one by one (``'%.9g' % x``) costs more than the walk itself. Here every
number has the same width, so a message is a fixed template with slots, and a whole
block of messages is filled in one compiled loop (encoders.fill_template):
``d.dddddddde+xxx`` with DIGITS significant digits (a leading space or minus sign, a
three-digit exponent), non-finite values as ``null`` padded with spaces (JSON has no
NaN). Valid JSON that any parser reads.
"""
from __future__ import annotations

import numpy as np

#: Significant digits of each number (viewing only: the log's samples are exact);
#: the compiled loop writes exactly this layout.
DIGITS = 9
#: Characters per number: sign, digit, point, DIGITS - 1 digits, e, sign, 3 digits.
WIDTH = DIGITS + 7

class Template:
    """A JSON text with number slots, ``%s`` in ``text``: ``fill`` writes one message
    per row of values."""

    def __init__(self, text: str):
        pieces = text.split("%s")
        row, at = bytearray(), []
        for i, piece in enumerate(pieces):
            row += piece.encode()
            if i < len(pieces) - 1:
                at.append(len(row))
                row += b" " * WIDTH
        self.row = np.frombuffer(bytes(row), np.uint8)
        self.slots = np.array(at, np.int64)

    def fill(self, values: np.ndarray, cols: np.ndarray | None = None,
             head: int = 0) -> np.ndarray:
        """The messages of the rows of ``values`` (n, columns), taking the columns
        ``cols`` (default: all, one per slot) into the slots: an (n, head + size)
        uint8 array, each message after ``head`` free bytes."""
        from .encoders import fill_template
        v = np.ascontiguousarray(values, dtype=float)
        cols = np.arange(v.shape[1]) if cols is None else np.asarray(cols, np.int64)
        if len(cols) != len(self.slots):
            raise ValueError(f"{len(cols)} values for {len(self.slots)} slots")
        return fill_template(v, v.view(np.int64), cols, self.row, self.slots, head)


def numbers(values: np.ndarray) -> np.ndarray:
    """The text of every value: an array of shape values.shape + (WIDTH,), uint8."""
    v = np.asarray(values, dtype=float)
    return Template("%s").fill(v.reshape(-1, 1)).reshape(v.shape + (WIDTH,))
