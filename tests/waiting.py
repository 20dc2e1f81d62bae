"""Waiting on events, not on the clock: a test that waits for a file to grow, a line on
a pipe or a process to end polls the event itself. HANG_S only guards against a hang:
it is far above what any wait here needs on a slow, busy machine, so reaching it
means something is broken, not that the machine is slow."""
from __future__ import annotations

import time

#: Longest any single wait or subprocess may take before the test calls it a hang [s].
HANG_S = 900.0
#: Interval between two looks at the event [s].
POLL_S = 0.005


def wait_for(event, proc=None, what: str = "the event") -> bool:
    """Poll ``event()`` until it is true (returns True) or ``proc`` has ended (returns
    False); raise AssertionError after HANG_S."""
    end = time.monotonic() + HANG_S
    while not event():
        if proc is not None and proc.poll() is not None:
            return bool(event())
        assert time.monotonic() < end, f"no {what} within {HANG_S:g} s: a hang"
        time.sleep(POLL_S)
    return True


def as_in_a_terminal() -> None:
    """``preexec_fn`` for a child that will get Ctrl-C: SIGINT at its default action,
    as in a terminal's foreground job, whatever the test process inherited (a child
    started with SIGINT ignored keeps ignoring it, and Python then installs no
    KeyboardInterrupt handler)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)
