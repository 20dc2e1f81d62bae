"""A study on a real Dask cluster started with Dask's own command line (``dask
scheduler``, two ``dask worker``) on loopback gives the same table as the local run.

Nothing here sleeps to wait: the scheduler is ready when it has written its address
file, the workers when the scheduler counts them (Client.wait_for_workers)."""
from __future__ import annotations

import csv
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vcrw_mj import cli

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).with_name("dask")
#: The whole cluster must be up within this time [s] (it takes a few seconds).
START_TIMEOUT_S = 120.0
#: A small study: two sigmas, six trials each, at most four steps a trial.
STUDY = ["mfpt", "vcrw2", "--engine", "mujoco", "--sigma", "0.006,0.009", "--trials",
         "6", "--max-steps", "4", "--seed", "7"]


def _wait_for_file(path: Path, procs, timeout: float) -> None:
    """Return once ``path`` exists (the scheduler writes it when it listens); fail if a
    process died or the timeout passed. Polls the file system, the event itself."""
    deadline = time.monotonic() + timeout
    while not path.exists():
        for p in procs:
            if p.poll() is not None:
                raise RuntimeError(f"{p.args[:2]} exited with {p.returncode} before "
                                   f"{path} appeared")
        if time.monotonic() > deadline:
            raise TimeoutError(f"{path} did not appear within {timeout} s")
        time.sleep(0.05)


@pytest.fixture
def dask_cluster(tmp_path):
    """A scheduler and two single-threaded workers, each its own `dask` process."""
    if not DASK.exists():
        pytest.fail(f"Dask's command line {DASK} is not installed (make install)")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    sched_file = tmp_path / "scheduler.json"
    logs = tmp_path / "logs"
    logs.mkdir()
    procs = []

    def spawn(name, *args):
        out = open(logs / f"{name}.log", "w")
        p = subprocess.Popen([str(DASK), *args], stdout=out, stderr=subprocess.STDOUT,
                             env=env, cwd=tmp_path)
        procs.append(p)
        return p

    spawn("scheduler", "scheduler", "--host", "127.0.0.1", "--port", "0",
          "--no-dashboard", "--scheduler-file", str(sched_file))
    try:
        _wait_for_file(sched_file, procs, START_TIMEOUT_S)
        for i in range(2):
            spawn(f"worker{i}", "worker", "--scheduler-file", str(sched_file),
                  "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                  "--host", "127.0.0.1", "--name", f"w{i}")
        from dask.distributed import Client
        with Client(scheduler_file=str(sched_file), timeout=START_TIMEOUT_S) as c:
            c.wait_for_workers(2, timeout=START_TIMEOUT_S)
            address = c.scheduler.address
            assert len(c.scheduler_info()["workers"]) == 2
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def _rows(path: Path, drop=("wall_time_s",)) -> list[dict]:
    with open(path, newline="") as f:
        rows = [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]
    return sorted(rows, key=lambda r: tuple(r.values()))


def test_study_on_dask_cli_cluster_equals_local_run(dask_cluster, tmp_path, monkeypatch):
    monkeypatch.setenv("VCRW_PROGRESS", "0")
    local, remote = tmp_path / "local.csv", tmp_path / "dask.csv"
    assert cli.main([*STUDY, "--jobs", "2", "--out", str(local)]) == 0
    assert cli.main([*STUDY, "--executor", "dask", "--scheduler", dask_cluster,
                     "--out", str(remote)]) == 0
    trials_local = _rows(tmp_path / "local.trials.csv")
    trials_remote = _rows(tmp_path / "dask.trials.csv")
    assert len(trials_local) == 12
    assert trials_remote == trials_local
    assert _rows(remote) == _rows(local)
