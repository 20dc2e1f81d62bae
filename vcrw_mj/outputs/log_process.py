"""A LogWriter in a child process, so that writing the log of a long walk costs the
walk little time.

Writing a log is Python that holds the GIL (building the Foxglove views, framing the
messages), and so is the walk between its compiled phases: a writer thread gains
nothing, even with the compiled code releasing the GIL (docs/logs.md). So the
writing is done by a forked child, on another core. The run keeps only the cheap
half of ``LogWriter.samples``: ``select`` picks the rows each part of the log takes;
they are copied into a ring buffer shared with the child, with a short notice down a
pipe, and the events, steps and failure follow in the same notices, in order. The
child hands them to its copy of the same LogWriter (``take``, ``event``, ...): the
file holds the same messages as one written in the run's own process.

What stays as it was: the file appears with the first samples and grows chunk by
chunk; ``close`` returns once the file is finished (and has replaced an older one);
``discard`` removes it. A run killed with SIGKILL takes the child with it (or the
child finds its pipe closed, or its parent changed): the file reads up to its last
chunk, as a killed writer's does; other processes the run forks close the live
logs' pipes, so that none keeps a child waiting. An error in the child (a full
disk) finishes the file as an interrupted run's, and is raised in the run at its
first call after the child has said so. Ctrl-C is for the run: the child ignores
SIGINT, a notice or a fork under way is finished before the run sees it, and the
run closes the file ("interrupted"). The fork waits for numba's compiler lock and
the writer's modules are imported before it, so that no lock another thread holds
then stays held in the child.

The fork has a one-off cost (copying the page tables, then copy-on-write faults in
the run, and waiting for the end of the file: about 10 ms), so short walks are
better logged in process, and so is MuJoCo's walk, whose loop steps on a thread of
its own while the writer works (vcrw_mj.engine.rollout.run_many): streams.Outputs
uses a child where ``in_background`` says so.
"""
from __future__ import annotations

import contextlib
import ctypes
import mmap
import os
import signal
import sys
import threading
import time
import warnings
import weakref
from multiprocessing.connection import Connection

import numpy as np

#: Walks at least this long [simulated s] are logged by a child process. Below it
#: the child's one-off cost (about 10 ms) is more than the writing it takes off the
#: run: the exact solver's log costs about 0.6 ms per simulated second in process
#: (docs/logs.md has the measurements).
BACKGROUND_FROM_S = 30.0
#: The engines whose long walks are logged by a child: the exact solver's, whose
#: log costs a fifth of its rollout in process. MuJoCo's writer runs while its loop
#: steps the next chunk on another thread, and costs the walk no more than a child
#: would (docs/logs.md).
BACKGROUND_ENGINES = frozenset({"reference"})
#: Bytes of the ring the selected rows go through (about 25 s of walking at the
#: default rates: more than the child falls behind while it loads its compiled
#: encoders). The child keeps up, so the run waits for room only if the disk cannot
#: follow; rows that do not fit at all go down the pipe instead.
RING_BYTES = 2 * 1024 * 1024
#: View rows the child gathers before it writes them (the writer's own batch is
#: five times this): a batch saves numpy's cost per call, but what is left in it
#: is written at the end, while the run waits.
VIEW_BATCH = 30
#: The ring's header: the child's count of bytes consumed (int64), then the rows.
_HEADER = 64
#: How often the run looks again for room in a full ring [s].
_WAIT_S = 0.001
#: prctl's option that sends the child a signal when the thread that forked it ends.
_PR_SET_PDEATHSIG = 1


def background_available() -> bool:
    """Whether logs can be written by a child process here (Linux: os.fork)."""
    return hasattr(os, "fork") and sys.platform.startswith("linux")


def in_background(engine: str, duration: float) -> bool:
    """Whether ``vcrw simulate --log`` logs this walk by a child process."""
    return engine in BACKGROUND_ENGINES and duration >= BACKGROUND_FROM_S and \
        background_available()


class WriterFailed(RuntimeError):
    """The child writing the log failed on something other than an OSError."""


@contextlib.contextmanager
def _whole():
    """Run a block that Ctrl-C must not cut in two (a notice half written to the
    pipe, a fork not yet recorded): a SIGINT meanwhile is raised when it ends."""
    if threading.current_thread() is not threading.main_thread():
        yield                                    # KeyboardInterrupt only reaches main
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda *a: caught.append(a))
    try:
        yield
    finally:
        # None: a handler not set from Python, which cannot be set back; the default
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
        if caught:
            signal.raise_signal(signal.SIGINT)


#: The logs whose child is running: any other child forked from this process
#: (another log's, a process pool's) closes their pipes, since a log's child sees
#: its run end (end of file on its pipe) only if no other process holds the pipe.
_LIVE: "weakref.WeakSet[BackgroundLog]" = weakref.WeakSet()
_FORK_LOCK = threading.RLock()                   # no fork while a log's pipes are made


def _close_other_pipes() -> None:
    for log in list(_LIVE):
        log._close_pipes()
    _FORK_LOCK.release()


if hasattr(os, "register_at_fork"):             # not on Windows (no fork either)
    os.register_at_fork(before=_FORK_LOCK.acquire, after_in_parent=_FORK_LOCK.release,
                        after_in_child=_close_other_pipes)


class BackgroundLog:
    """The sink interface of ``writer`` (a LogWriter not yet opened), with the file
    written by a child process forked at the first samples (module docstring).
    ``exited``: once forked, the thread that collects the child's exit (join it to
    wait until the process is gone)."""

    def __init__(self, writer):
        self._writer = writer
        self._pid: int | None = None
        self._calls: list = []           # events, steps, failure since the last notice
        self._head = 0                   # bytes put into the ring so far
        self._done = False
        self._closed = False             # closed, the file finished
        self._pipes: tuple[Connection, Connection] | None = None
        self._ring: mmap.mmap | None = None
        self.exited: threading.Thread | None = None

    @property
    def opened(self) -> bool:
        """Whether the file has been started (the child forks at the first samples)."""
        return self._pid is not None

    # -- the sink -------------------------------------------------------------------

    def samples(self, *columns, **kw) -> None:
        if self._done:
            raise ValueError("samples given to a log already closed")
        if self._pid is not None and self._pipes[1].poll():
            self._failed()                       # the child has stopped: say why
        rows = self._writer.select(*columns, **kw)
        if rows is None:
            return
        if self._pid is None:
            self._start()
        *tables, last_t = rows
        where = self._put(tables)
        calls, self._calls = self._calls, []
        with _whole():
            self._send(("rows", calls, where, last_t))

    def event(self, ev) -> None:
        self._record("event", ev)

    def step(self, st) -> None:
        self._record("step", st)

    def failure(self, f) -> None:
        self._record("failure", f)

    def _record(self, name: str, rec) -> None:
        if self._pid is None:
            getattr(self._writer, name)(rec)   # kept by the writer until its first samples
        else:
            self._calls.append((name, rec))

    # -- the end --------------------------------------------------------------------

    def close(self, **kw) -> None:
        """Finish the file (LogWriter.close's arguments); return once it is done."""
        self._finish("close", kw)

    def discard(self) -> None:
        """Remove the file instead (LogWriter.discard)."""
        self._finish("discard", {})

    def _finish(self, how: str, kw: dict) -> None:
        if self._done:
            if how == "discard" and self._closed and os.path.exists(self._writer.path):
                os.remove(self._writer.path)     # as LogWriter.discard after close
            return
        self._done = True
        if self._pid is None:                    # no samples came: nothing was forked
            getattr(self._writer, how)(**kw)
            return
        try:
            calls, self._calls = self._calls, []
            with _whole():
                self._send((how, calls, kw))
            answer = self._answer()
        finally:
            self._end()
        if answer[0] != "ok":
            raise _error(answer)
        self._closed = how == "close"

    # -- the run's side -------------------------------------------------------------

    def _start(self) -> None:
        # what the child's writer will use, imported here: a lock another thread
        # holds at the fork (an import's, numba's compiler lock) stays held in the child
        from . import encoders, foxglove_scene, mcap_writer  # noqa: F401
        from vcrw_mj import version  # noqa: F401
        from numba.core.compiler_lock import global_compiler_lock
        # shared with the child; its pages mapped now rather than one fault at a time
        self._ring = mmap.mmap(-1, _HEADER + RING_BYTES, mmap.MAP_SHARED |
                               mmap.MAP_ANONYMOUS | getattr(mmap, "MAP_POPULATE", 0))
        self._consumed = np.frombuffer(self._ring, np.int64, 1)
        on_main = threading.current_thread() is threading.main_thread()
        parent = os.getpid()
        with _whole(), _FORK_LOCK:
            down_r, down_w = os.pipe()
            up_r, up_w = os.pipe()
            self._pipes = Connection(down_w), Connection(up_r)   # closed with the log
            with global_compiler_lock, warnings.catch_warnings():
                # Python 3.12+ warns on fork in a threaded process; the child runs only
                # the writer, with the locks it needs free, and leaves with os._exit
                warnings.simplefilter("ignore", DeprecationWarning)
                try:
                    pid = os.fork()
                except OSError:                  # no process to be had: nothing started
                    self._close_pipes()
                    os.close(down_r)
                    os.close(up_w)
                    raise
                if pid == 0:
                    code = 1
                    try:
                        signal.signal(signal.SIGINT, signal.SIG_IGN)
                        self._close_pipes()
                        if on_main:  # the main thread ends only with the process: die with it
                            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG,
                                                                    signal.SIGKILL)
                        if os.getppid() == parent:
                            code = _serve(self._writer, self._ring, Connection(down_r),
                                          Connection(up_w), parent)
                    finally:
                        os._exit(code)
                self._pid = pid
                _LIVE.add(self)
                self.exited = threading.Thread(target=_reap, args=(pid,), daemon=True)
                self.exited.start()
            os.close(down_r)
            os.close(up_w)

    def _put(self, tables) -> tuple:
        """Copy the tables into the ring: ("ring", where they are, the ring's count
        after them), or ("inline", the tables) when they would not fit in it."""
        size = sum(a.nbytes for a in tables)
        if size > RING_BYTES:
            return ("inline", tables)
        sent, start = self._head, self._head % RING_BYTES
        if start + size > RING_BYTES:            # no room before the end: start over
            self._head += RING_BYTES - start
            start = 0
        # wait while the rows the child has not taken yet (from its count up to what
        # was sent) are where these go
        while sent > (done := int(self._consumed[0])) and \
                self._head + size - done > RING_BYTES:
            if self._pipes[1].poll() or not self.exited.is_alive():
                self._failed()                   # the child has stopped
            time.sleep(_WAIT_S)
        places, at = [], start
        for a in tables:
            np.frombuffer(self._ring, np.float64, a.size, _HEADER + at).reshape(a.shape)[...] = a
            places.append((at, a.shape))
            at += a.nbytes
        self._head += size
        return ("ring", places, self._head)

    def _send(self, message) -> None:
        try:
            self._pipes[0].send(message)
        except OSError:                          # the child has stopped: say why
            self._failed()

    def _failed(self):
        self._done = True
        answer = self._answer()
        self._end()
        raise _error(answer)

    def _answer(self):
        """The child's last word, or an error if it ended without one."""
        up = self._pipes[1]
        try:
            while not up.poll(_WAIT_S * 100):
                if not self.exited.is_alive():   # gone, and its pipe held open elsewhere
                    if up.poll():
                        break
                    raise EOFError
            return up.recv()
        except (EOFError, OSError):
            return ("error", "WriterFailed", None,
                    "the log writer process ended without finishing the log")

    def _close_pipes(self) -> None:
        if self._pipes is not None:
            for c in self._pipes:
                c.close()

    def _end(self) -> None:
        """Close the pipes and the ring (the file is done once the child says so; its
        exit, unmapping the memory it shared with the run, is collected meanwhile)."""
        _LIVE.discard(self)
        self._close_pipes()
        if self._ring is not None:
            del self._consumed
            self._ring.close()
            self._ring = None


def _reap(pid: int) -> None:
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:                    # collected already (os.wait elsewhere)
        pass


def _error(answer) -> Exception:
    """The child's error, to raise in the run."""
    _, kind, errno, text, *filename = answer
    if errno is not None:
        return OSError(errno, text, *filename)
    return WriterFailed(f"writing the log failed: {kind}: {text}")


def _serve(writer, ring, down: Connection, up: Connection, parent: int) -> int:
    """The child: hand every notice to ``writer`` until close or discard; stop where
    it is if the run goes away (killed: its pipe ends, or this process has another
    parent). On an error, finish the file as the run would have ("interrupted"; or
    remove it, if that was the order), then say why. Returns the exit code."""
    writer.view_batch = VIEW_BATCH
    consumed = np.frombuffer(ring, np.int64, 1)
    kind = None
    try:
        while True:
            while not down.poll(1.0):
                if os.getppid() != parent:
                    return 0
            try:
                message = down.recv()
            except EOFError:                     # the run is gone: as a killed writer
                return 0
            kind, calls = message[0], message[1]
            for name, rec in calls:
                getattr(writer, name)(rec)
            if kind == "rows":
                (where, *rows), last_t = message[2], message[3]
                if where == "inline":
                    tables = rows[0]
                else:
                    places, head = rows
                    # copies: the writer keeps some rows (the block being filled)
                    tables = [np.frombuffer(ring, np.float64, int(np.prod(shape)),
                                            _HEADER + at).reshape(shape).copy()
                              for at, shape in places]
                    consumed[0] = head
                writer.take(*tables, last_t)
            else:
                getattr(writer, kind)(**message[2])
                up.send(("ok",))
                return 0
    except BaseException as e:                   # noqa: BLE001 - reported to the run
        try:
            if kind == "discard":
                writer.discard()
            else:
                writer.close(status="interrupted")
        except BaseException:                    # noqa: BLE001 - the first error is news
            pass
        try:
            up.send(("error", type(e).__name__, getattr(e, "errno", None),
                     getattr(e, "strerror", None) or str(e),
                     *([e.filename] if getattr(e, "filename", None) else [])))
        except OSError:
            pass
        return 1
