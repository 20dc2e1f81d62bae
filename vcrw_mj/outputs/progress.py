"""One progress-bar helper for every long job (rollouts, sweeps, logs, videos).

The bar goes to stderr, so stdout (JSON, tables) stays clean. It appears only on a
terminal, and only once the job has run for ``delay`` seconds, so short commands and
piped or captured output see nothing. ``VCRW_PROGRESS=1`` forces it on, ``0`` off;
``VCRW_PROGRESS_DELAY`` (seconds) overrides the delay.
"""
from __future__ import annotations

import os
import sys
from collections.abc import Iterable

from tqdm import tqdm

#: Seconds a job runs before its bar appears ("anything over a couple of seconds").
DEFAULT_DELAY_S = 2.0


def enabled(stream=None) -> bool:
    """Whether bars are shown: VCRW_PROGRESS if set, else whether stderr is a terminal."""
    forced = os.environ.get("VCRW_PROGRESS", "").strip()
    if forced in ("0", "1"):
        return forced == "1"
    stream = sys.stderr if stream is None else stream
    return bool(getattr(stream, "isatty", lambda: False)())


def progress(iterable: Iterable | None = None, *, total: float | None = None,
             desc: str | None = None, unit: str = "it", delay: float = DEFAULT_DELAY_S,
             file=None) -> tqdm:
    """A tqdm bar: iterate over it, or call ``.update(n)`` and ``.close()``
    (or use it as a context manager). Disabled bars cost next to nothing."""
    stream = sys.stderr if file is None else file
    try:
        delay = float(os.environ.get("VCRW_PROGRESS_DELAY", delay))
    except ValueError:
        pass
    return tqdm(iterable, total=total, desc=desc, unit=unit, delay=delay, file=stream,
                disable=not enabled(stream), dynamic_ncols=True, leave=False)
