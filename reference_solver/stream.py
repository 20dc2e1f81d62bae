"""A run's samples as a stream, so that memory does not grow with the simulated time.

Both engines' ``simulate`` hand their samples to a *sink* in consecutive chunks (in
time order, of any length) as the walk produces them, with the events and steps as
they become known:

    sink.samples(t, q, qd, foot_force, spring_length, spring_force, u=None)
    sink.event(Event);  sink.step(Step);  sink.failure(Failure)   (once, at the end)

Shapes are those of ``records.Trajectory``. The MCAP log writer and the video writer
(vcrw_mj.outputs) are sinks; ``Recorder`` keeps every chunk, for ``Run.trajectory``;
``Tee`` hands one stream to several sinks. ``Feed`` is the engines' side: it passes
each chunk on, then the events and steps that appeared in the lists the engine keeps.
"""
from __future__ import annotations

import os

import numpy as np

from .geometry import coordinate_count
from .params import ParameterError
from .records import Event, Trajectory

FIELDS = ("t", "q", "qd", "foot_force", "spring_length", "spring_force", "u")
#: Memory a run keeps per simulated second whatever it streams: its steps and events
#: for Run (about two steps and six events a second, a few hundred bytes each),
#: rounded up [bytes].
RECORD_BYTES_PER_S = 4096


def check_memory(model: str, duration: float, sample_hz: float | None) -> None:
    """Refuse, before any work, a run whose records cannot fit in half of this
    machine's memory: its steps and events, and its samples (t, q, qd, 8 foot forces,
    8 springs, u) when they are kept (``sample_hz``: their rate; None: streamed)."""
    row_bytes = 8 * (1 + 2 * coordinate_count(model) + 16 + 2 * 8 + 1)
    need = duration * (RECORD_BYTES_PER_S + (sample_hz or 0.0) * row_bytes)
    have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if need > have / 2:
        kept = "samples, steps and events" if sample_hz else "steps and events"
        hint = ("; or keep no trajectory (keep_trajectory=False, the samples streamed to "
                "a log)" if sample_hz else "")
        raise ParameterError(
            f"--duration {duration:g} s would keep {need / 2**30:.3g} GiB of {kept} in "
            f"memory, more than half this machine's {have / 2**30:.3g} GiB; ask for a "
            f"shorter run{hint}")


class Recorder:
    """The sink that keeps every sample (the in-memory trajectory)."""

    def __init__(self):
        self._chunks: list[tuple] = []

    def samples(self, t, q, qd, foot_force, spring_length, spring_force, u=None) -> None:
        self._chunks.append((t, q, qd, foot_force, spring_length, spring_force, u))

    def event(self, ev) -> None:      # the run carries its events and steps itself
        pass

    step = failure = event

    def __len__(self) -> int:
        return sum(len(c[0]) for c in self._chunks)

    def trajectory(self, model: str, engine: str, events: list[Event]) -> Trajectory | None:
        """Everything recorded as one Trajectory (None when nothing was)."""
        if not self._chunks:
            return None
        cols = [np.concatenate([c[i] for c in self._chunks]) if self._chunks[0][i] is not None
                else None for i in range(len(FIELDS))]
        return Trajectory(model, engine, *cols, events=list(events))


class Tee:
    """One stream to several sinks (None entries are left out)."""

    def __init__(self, *sinks):
        self.sinks = [s for s in sinks if s is not None]

    def samples(self, *cols, **kw) -> None:
        for s in self.sinks:
            s.samples(*cols, **kw)

    def event(self, ev) -> None:
        for s in self.sinks:
            s.event(ev)

    def step(self, st) -> None:
        for s in self.sinks:
            s.step(st)

    def failure(self, f) -> None:
        for s in self.sinks:
            s.failure(f)


class Feed:
    """An engine's end of the stream: ``chunk`` passes samples on, then the entries of
    the engine's own ``events`` and ``steps`` lists that appeared since the last call;
    ``finish`` passes the rest and the failure. ``steps_ready`` (if given) says how many
    steps may go out yet: VCRW3's steps wait for their energy input."""

    def __init__(self, sink):
        self.sink = sink
        self._ne = self._ns = 0
        self.n_samples = 0
        self.t_last = 0.0              # time of the last sample passed on [s]

    def chunk(self, t, q, qd, foot_force, spring_length, spring_force, u=None, *,
              events: list, steps: list, steps_ready: int | None = None) -> None:
        if len(t):
            self.sink.samples(t, q, qd, foot_force, spring_length, spring_force, u=u)
            self.n_samples += len(t)
            self.t_last = float(t[-1])
        self.records(events, steps, steps_ready)

    def records(self, events: list, steps: list, steps_ready: int | None = None) -> None:
        for ev in events[self._ne:]:
            self.sink.event(ev)
        self._ne = len(events)
        ready = len(steps) if steps_ready is None else steps_ready
        for st in steps[self._ns:ready]:
            self.sink.step(st)
        self._ns = max(self._ns, ready)

    def finish(self, events: list, steps: list, failure) -> None:
        self.records(events, steps)
        if failure is not None:
            self.sink.failure(failure)
