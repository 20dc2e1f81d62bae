"""Hardening: the same command twice gives bit-identical numbers, in each engine.

Separate processes of the installed ``vcrw`` (JSON on stdout, every MCAP message
payload and log time), MuJoCo's gait_batch on several threads against one thread,
and ``vcrw sweep --jobs 2`` against ``--jobs 1``. Wall-clock fields are
the only ones left out (WALL_FIELDS).
"""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from reference_solver.params import make_params
from vcrw_mj import engine as mj
from waiting import HANG_S

VCRW = Path(sys.executable).with_name("vcrw")
ENV = {**os.environ, "VCRW_PROGRESS": "0"}
#: Fields that measure the computer, not the walker.
WALL_FIELDS = ("wall_time_s", "created_utc")


def _strip_wall(d):
    if isinstance(d, dict):
        return {k: _strip_wall(v) for k, v in d.items() if k not in WALL_FIELDS}
    if isinstance(d, list):
        return [_strip_wall(v) for v in d]
    return d


def _vcrw(*argv, cwd) -> str:
    r = subprocess.run([str(VCRW), *argv], cwd=cwd, env=ENV, capture_output=True,
                       text=True, timeout=HANG_S)
    assert r.returncode in (0, 3), r.stderr
    return r.stdout


def _mcap_messages(path: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, payload) of every message, in file order."""
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        reader = make_reader(f)
        return [(ch.topic, msg.log_time, msg.data)
                for _, ch, msg in reader.iter_messages(log_time_order=False)]


def _mcap_metadata(path: Path) -> dict:
    from vcrw_mj.outputs.mcap_log import read_metadata
    meta = read_metadata(path)
    return {k: {f: v for f, v in rec.items() if f not in WALL_FIELDS}
            for k, rec in meta.items()}


@pytest.mark.parametrize("model,engine", [("vcrw2", "reference"), ("vcrw2", "mujoco"),
                                          ("vcrw3", "mujoco")])
def test_simulate_twice_same_json_and_log(model, engine, tmp_path):
    outs, logs = [], []
    for i in range(2):
        log = tmp_path / f"run{i}.mcap"
        outs.append(_strip_wall(json.loads(_vcrw(
            "simulate", model, "--engine", engine, "--duration", "3", "--log", str(log),
            "--json", cwd=tmp_path))))
        logs.append(log)
    assert outs[0] == outs[1]            # float repr round-trips: equal means bit-equal
    assert outs[0]["steps"], "no steps: nothing was compared"
    a, b = _mcap_messages(logs[0]), _mcap_messages(logs[1])
    assert len(a) == len(b) > 100
    diff = [i for i, (x, y) in enumerate(zip(a, b)) if x != y]
    assert diff == [], f"{len(diff)} messages differ, first on {a[diff[0]][0]}"
    assert _mcap_metadata(logs[0]) == _mcap_metadata(logs[1])


@pytest.mark.parametrize("argv", [["gait", "vcrw1"], ["gait", "vcrw3"],
                                  ["gait", "vcrw2", "--method", "simulate"]])
def test_reference_gait_twice(argv, tmp_path):
    a, b = (_strip_wall(json.loads(_vcrw(*argv, "--json", cwd=tmp_path))) for _ in range(2))
    assert a == b and a["status"] == "walking"


def test_gait_batch_threads_do_not_change_numbers():
    """Four parameter sets on 1, 2 and 3 MuJoCo threads: the same steps, bit for bit."""
    ps = [make_params("vcrw2", b=b, slope=s) for b, s in
          ((0.25, 0.1), (0.2, 0.12), (0.3, 0.08), (0.25, 0.15))]
    runs = {n: mj.gait_batch("vcrw2", ps, nthread=n, warmup=8.0, nsteps=4)
            for n in (1, 2, 3)}
    base = [_strip_wall(r.to_json()) for r in runs[1]]
    assert sum(r["status"] == "walking" for r in base) >= 3
    for n in (2, 3):
        assert [_strip_wall(r.to_json()) for r in runs[n]] == base, f"nthread={n}"
    again = mj.gait_batch("vcrw2", ps, nthread=2, warmup=8.0, nsteps=4)
    assert [_strip_wall(r.to_json()) for r in again] == base


def test_mujoco_simulate_arrays_bit_identical():
    p = make_params("vcrw1")
    a, b = mj.simulate("vcrw1", p, 2.0), mj.simulate("vcrw1", p, 2.0)
    for name in ("t", "q", "qd", "foot_force", "spring_length", "spring_force"):
        x, y = getattr(a.trajectory, name), getattr(b.trajectory, name)
        assert x.shape == y.shape and x.tobytes() == y.tobytes(), name


def _csv_rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        rows = [{k: v for k, v in r.items() if k not in WALL_FIELDS}
                for r in csv.DictReader(f)]
    return sorted(rows, key=lambda r: (float(r["b"]), float(r["slope"])))


@pytest.mark.parametrize("engine,grid", [
    ("reference", ["--b", "0.22,0.28", "--slope", "0.08:0.12:3"]),
    ("mujoco", ["--b", "0.25", "--slope", "0.08,0.12"]),
])
def test_sweep_jobs_2_against_jobs_1(engine, grid, tmp_path):
    """--jobs 2 twice is tests/test_sweep_engines.py's (a killed and resumed sweep
    against an uninterrupted one, both --jobs 2); here --jobs 2 against --jobs 1."""
    tables = []
    for i, jobs in enumerate(("2", "1")):
        out = tmp_path / f"s{i}.csv"
        _vcrw("sweep", "vcrw1", "--engine", engine, *grid, "--jobs", jobs, "--out", str(out),
              cwd=tmp_path)
        tables.append(_csv_rows(out))
    assert tables[0] and len(tables[0]) == len(tables[1])
    assert tables[0] == tables[1], "--jobs 2 against --jobs 1"
    numbers = [v for r in tables[0] for v in r.values()]
    assert any("." in v for v in numbers)      # real numbers were compared
