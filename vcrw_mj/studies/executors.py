"""Where sweep tasks run: this process, a pool of local processes, or a Dask cluster.

Every executor has the same two calls: ``map_unordered(fn, tasks)`` yields each task's
result as soon as it is done (in completion order, so the caller can write rows while
the rest still run), and ``close(cancel)`` stops everything, at once when ``cancel``
(Ctrl-C, SIGTERM). ``fn`` and the tasks must be picklable for the pool and Dask.
"""
from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import threading
import time
from typing import Callable, Iterable, Iterator
from urllib.parse import urlsplit

#: Environment variable naming a Dask scheduler (``tcp://host:8786``) for --executor dask.
SCHEDULER_ENV = "VCRW_DASK_SCHEDULER"
#: How often an orphaned pool worker checks that its parent still lives [s].
PARENT_POLL_S = 1.0
#: How long to wait for a remote Dask scheduler before giving up [s].
CONNECT_TIMEOUT_S = 10


class ExecutorError(Exception):
    """The executor cannot be started (no scheduler at the address, ...)."""


def check_scheduler_address(address: str) -> str:
    """``tcp://HOST:PORT`` (or ``HOST:PORT``, ``tls://``, ``inproc://`` for an
    in-process cluster) checked before Dask sees it: Dask's own failure on a malformed
    address can be an assertion from its IO loop, not an error."""
    full = address if "://" in address else f"tcp://{address}"
    if full.startswith("inproc://") and len(full) > len("inproc://"):
        return full
    try:
        parts = urlsplit(full)
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme not in ("tcp", "tls", "ws", "wss") or not parts.hostname \
            or port is None or parts.path not in ("", "/"):
        raise ExecutorError(f"malformed Dask scheduler address {address!r} "
                            "(expected tcp://HOST:PORT)")
    return full


def check_scheduler_answers(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raise ExecutorError unless a Dask scheduler at ``address`` answers Dask's
    handshake within ``timeout`` seconds. Dask's Client waits for ever on a port
    that accepts the connection and then says nothing (a web server, the dashboard's
    port: dask/distributed#8071), whatever its own timeout. The probe runs on a
    thread of its own, so that it works where an event loop already runs (Jupyter)."""
    import asyncio
    from distributed.comm import connect

    async def probe():
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        await comm.close()
    failure: list[BaseException] = []

    def run():
        try:
            asyncio.run(probe())
        except BaseException as e:  # noqa: BLE001 - reported below, whatever it is
            failure.append(e)
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(timeout + 5)
    if thread.is_alive() or failure:
        why = (f"{type(failure[0]).__name__}: {failure[0]}".rstrip(": ") if failure
               else "no answer")
        if failure and isinstance(failure[0], asyncio.TimeoutError):
            why = "it accepts connections but does not answer as a Dask scheduler"
        raise ExecutorError(f"no Dask scheduler answers at {address} within {timeout:g} s "
                            f"({why})")


def available_cores() -> int:
    return len(os.sched_getaffinity(0))


class SerialExecutor:
    """Tasks one after another in this process (jobs = 1)."""

    def map_unordered(self, fn: Callable, tasks: Iterable) -> Iterator:
        for task in tasks:
            yield fn(task)

    def close(self, cancel: bool = False) -> None:
        pass


def _watch_parent(parent: int, environ: dict[str, str]) -> None:
    """Pool workers leave when the sweep process is gone (even by SIGKILL), so no
    orphan keeps computing points nobody will write. They take the study's
    environment (``environ``, the parent's when the pool starts): the forkserver they
    are forked from keeps the environment of its own start, which in a long-lived
    process (a notebook, a test session) may be that of an earlier study."""
    os.environ.clear()
    os.environ.update(environ)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C

    def poll():
        while True:
            time.sleep(PARENT_POLL_S)
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                os._exit(1)
    threading.Thread(target=poll, daemon=True).start()


class ProcessExecutor:
    """A pool of ``jobs`` local processes (forkserver: no threads forked mid-flight)."""

    def __init__(self, jobs: int):
        ctx = multiprocessing.get_context("forkserver")
        self.pool = ctx.Pool(jobs, initializer=_watch_parent,
                             initargs=(os.getpid(), dict(os.environ)))

    def map_unordered(self, fn: Callable, tasks: Iterable) -> Iterator:
        yield from self.pool.imap_unordered(fn, list(tasks), chunksize=1)

    def close(self, cancel: bool = False) -> None:
        if cancel:
            self.pool.terminate()
        else:
            self.pool.close()
        self.pool.join()


class DaskExecutor:
    """Tasks as Dask futures on a scheduler (an address, else a new LocalCluster of
    ``jobs`` single-threaded worker processes); results stream back via as_completed."""

    def __init__(self, jobs: int, address: str | None = None):
        from dask.distributed import Client, LocalCluster
        self.cluster = None
        self.futures = []
        address = address or os.environ.get(SCHEDULER_ENV) or None
        if address:
            address = check_scheduler_address(address)
            if not address.startswith("inproc://"):
                check_scheduler_answers(address)
        try:
            if address:
                self.client = Client(address, timeout=CONNECT_TIMEOUT_S)
            else:
                # dashboard on any free port, so two sweeps on one machine do not clash
                self.cluster = LocalCluster(n_workers=jobs, threads_per_worker=1,
                                            processes=True, dashboard_address=":0",
                                            silence_logs=logging.ERROR)
                self.client = Client(self.cluster)
        except Exception as e:  # noqa: BLE001 - Dask's start-up failures have many types
            if self.cluster is not None:
                self.cluster.close()
            where = f"at {address}" if address else "(local cluster)"
            raise ExecutorError(f"cannot start a Dask client for the Dask scheduler {where}: "
                                f"{type(e).__name__}: {e}") from None

    def map_unordered(self, fn: Callable, tasks: Iterable) -> Iterator:
        from dask.distributed import as_completed
        self.futures = [self.client.submit(fn, t, pure=False) for t in tasks]
        for fut in as_completed(self.futures):
            yield fut.result()
            fut.release()

    def close(self, cancel: bool = False) -> None:
        if cancel and self.futures:
            self.client.cancel(self.futures)
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make_executor(kind: str, jobs: int, address: str | None = None):
    """``local``: this process when jobs is 1, else a pool of ``jobs`` processes;
    ``dask``: a Dask cluster."""
    if kind == "dask":
        return DaskExecutor(jobs, address)
    if jobs == 1:
        return SerialExecutor()
    return ProcessExecutor(jobs)
