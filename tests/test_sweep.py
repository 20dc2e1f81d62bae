"""vcrw sweep's machinery (grid, rows, resume, Parquet, plot, bad input) on a stand-in
engine, so these checks are fast and do not depend on the physics. The real engines
are exercised in test_sweep_engines.py."""
from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
from types import SimpleNamespace

import pyarrow.parquet as pq
import pytest

from reference_solver.params import DEFAULT_B_GRID
from reference_solver.records import Failure, GaitResult, Step
from vcrw_mj import cli
from vcrw_mj.studies import sweep
from vcrw_mj.studies import sweep_store
from waiting import HANG_S

#: Stand-in band: the fake walker walks for slope >= this [rad].
FAKE_EDGE = 0.05


def _fake_gait(model, p, engine, method):
    if p.slope < FAKE_EDGE:
        return GaitResult(model, engine, method, p.as_dict(model), [],
                          Failure("stopped", 1.0, 0, detail="fake\nengine"))
    T = 0.3 + p.b + 0.001 * p.k / 200
    step = Step(0.0, T, 2 * p.L * math.sin(math.pi / 8), 0.1, 10.0, 0.5, flags=["fore_lift"])
    mult = [complex(0.5 + p.slope, 0.1)] if engine == "reference" else None
    return GaitResult(model, engine, method, p.as_dict(model), [step], multipliers=mult)


def _log_call():
    """Each stand-in call appends how many rows the CSV held when it started (the
    log path and CSV come from the environment, so pool and Dask workers write it too)."""
    out = os.environ["FAKE_SWEEP_CSV"]
    n = max(0, len(open(out).read().splitlines()) - 1) if os.path.exists(out) else 0
    with open(os.environ["FAKE_SWEEP_LOG"], "a") as f:
        f.write(f"{n}\n")


def fake_curve(model, base, axis, values, friction="no_slip"):
    _log_call()
    results = [_fake_gait(model, base.with_values(**{axis: v}), "reference", "cycle")
               for v in values]
    edge = SimpleNamespace(name=axis, value=FAKE_EDGE, kind="exists_until", side="above",
                           detail="fake")
    return results, [edge]


def fake_points(model, base, axis, values, friction="no_slip"):
    return [_fake_gait(model, base.with_values(**{axis: v}), "reference", "cycle")
            for v in values]


def fake_curve_that_raises_at_b_03(model, base, axis, values, friction="no_slip"):
    if base.b == 0.3:
        raise TypeError("broken continuation")
    return fake_curve(model, base, axis, values)


def fake_batch(model, params, nthread):
    _log_call()
    return [_fake_gait(model, p, "mujoco", "simulate") for p in params]


class Calls:
    def __init__(self, path):
        self.path = path

    def get(self) -> list[int]:
        if not os.path.exists(self.path):
            return []
        return [int(x) for x in open(self.path).read().split()]

    def clear(self):
        if os.path.exists(self.path):
            os.remove(self.path)


@pytest.fixture
def fake_engines(monkeypatch, tmp_path):
    """Both engines replaced by stand-ins; returns the log of their calls."""
    monkeypatch.setitem(sweep.ENGINE_CALLS, "reference", fake_curve)
    monkeypatch.setitem(sweep.ENGINE_CALLS, "mujoco", fake_batch)
    monkeypatch.setitem(sweep.ENGINE_CALLS, "reference_points", fake_points)
    monkeypatch.setenv("VCRW_PROGRESS", "0")
    monkeypatch.setenv("FAKE_SWEEP_CSV", str(tmp_path / "s.csv"))
    monkeypatch.setenv("FAKE_SWEEP_LOG", str(tmp_path / "calls.log"))
    return Calls(tmp_path / "calls.log")


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_rows_stream_and_outputs(fake_engines, tmp_path):
    out = tmp_path / "s.csv"
    rc = cli.main(["sweep", "vcrw1", "--b", "0.2,0.25", "--slope", "0.02:0.1:5",
                   "--jobs", "1", "--out", str(out)])
    assert rc == 0
    rows = _read_csv(out)
    assert len(rows) == 10
    # each curve's call saw the rows of the curves before it already on disk
    assert fake_engines.get() == [0, 5]
    assert {(float(r["b"]), float(r["slope"])) for r in rows} == {
        (b, 0.02 + 0.02 * i) for b in (0.2, 0.25) for i in range(5)}
    failed = [r for r in rows if r["status"] == "failed"]
    assert {float(r["slope"]) for r in failed} == {0.02, 0.04}
    assert all(r["failure_reason"] == "stopped" and r["failure_detail"] == "fake engine"
               for r in failed)
    # Parquet holds the same table as the CSV
    table = pq.read_table(tmp_path / "s.parquet").to_pylist()
    assert len(table) == len(rows)
    for pr, cr in zip(table, rows):
        for col, text in cr.items():
            val = pr[col]
            assert (text == "") == (val is None), col
            if text != "":
                assert (val == text) if isinstance(val, str) else (val == float(text)), col
    edges = _read_csv(tmp_path / "s.edges.csv")
    assert len(edges) == 2 and {float(e["b"]) for e in edges} == {0.2, 0.25}
    for ext in ("png", "pdf"):
        assert (tmp_path / f"s.{ext}").stat().st_size > 1000


def test_resume_skips_done_points_and_repairs_torn_line(fake_engines, tmp_path):
    out = tmp_path / "s.csv"
    argv = ["sweep", "vcrw2", "--engine", "mujoco", "--b", "0.2", "--slope",
            "0.06:0.12:4", "--jobs", "1", "--out", str(out)]
    assert cli.main(argv) == 0
    full = out.read_text()
    lines = full.splitlines(keepends=True)
    out.write_text("".join(lines[:3]) + lines[3][:10])  # two rows kept, a torn third
    fake_engines.clear()
    assert cli.main(argv) == 0
    assert fake_engines.get() == [2]      # one batch, started with the two rows kept
    assert sorted(out.read_text().splitlines()[1:]) == sorted(full.splitlines()[1:])
    fake_engines.clear()
    assert cli.main(argv) == 0      # complete: nothing left to run
    assert fake_engines.get() == []


def test_grid_of_another_parameter(fake_engines, tmp_path):
    out = tmp_path / "s.csv"
    assert cli.main(["sweep", "vcrw1", "--grid", "k=100,300", "--slope", "0.1",
                     "--set", "b=0.22", "--jobs", "1", "--out", str(out)]) == 0
    rows = _read_csv(out)
    assert sorted(float(r["k"]) for r in rows) == [100.0, 300.0]
    assert all(float(r["b"]) == 0.22 and float(r["slope"]) == 0.1 for r in rows)


def test_default_grid():
    plan = sweep.build_plan("vcrw1")
    assert plan.axes["b"] == list(DEFAULT_B_GRID) and len(plan.axes["slope"]) == 16
    assert plan.axis == "slope" and len(plan.points()) == 8 * 16


def test_refuses_file_of_other_sweep(fake_engines, tmp_path, capsys):
    out = tmp_path / "s.csv"
    base = ["sweep", "vcrw1", "--b", "0.2", "--slope", "0.1", "--jobs", "1", "--out", str(out)]
    assert cli.main(base) == 0
    capsys.readouterr()
    for extra, word in ((["--set", "k=150"], "k=200"), (["--engine", "mujoco"], "engine")):
        assert cli.main(base + extra) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and word in err[0] and "another --out" in err[0]
    assert cli.main(["sweep", "vcrw3", "--b", "0.2", "--jobs", "1", "--out", str(out)]) == 2
    assert "other columns" in capsys.readouterr().err


def test_refuses_a_table_of_another_grid(fake_engines, tmp_path, capsys):
    """Another grid at the same --out is another sweep (it was merged into the table,
    its plot and its Parquet); the table stays as it was."""
    out = tmp_path / "s.csv"
    base = ["sweep", "vcrw2", "--b", "0.2", "--jobs", "1", "--out", str(out)]
    assert cli.main([*base, "--slope", "0.1,0.12"]) == 0
    before = out.read_bytes()
    capsys.readouterr()
    for slope in ("0.15", "0.1"):         # a disjoint grid, and a part of the old one
        assert cli.main([*base, "--slope", slope]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "holds another sweep" in err[0] and "slope=0.1" in err[0]
        assert out.read_bytes() == before


@pytest.mark.parametrize("argv, word", [
    (["--grid", "bogus=1,2"], "unknown parameter 'bogus'"),
    (["--grid", "k"], "malformed --grid"),
    (["--b", "0.2,,0.3"], "malformed list"),
    (["--slope", "0.1:0.2"], "malformed range"),
    (["--slope", "0.1:0.2:x"], "must be an integer"),
    (["--b", "0.2,0.2"], "repeats a value"),
    (["--b", "0.5"], "b=0.5 must lie in"),
    (["--grid", "KP=1,2"], "applies only to vcrw3"),
    (["--b", "0.2", "--grid", "b=0.3"], "swept twice"),
    (["--set", "k=100", "--grid", "k=1,2"], "both swept and fixed"),
    (["--jobs", "0"], "--jobs must be at least 1"),
    (["--jobs", "two"], "invalid int value"),
    (["--out", "/no/such/folder/s.csv"], "does not exist"),
])
def test_bad_input_one_line_exit_2(argv, word, tmp_path, capsys):
    out = tmp_path / "s.csv"
    assert cli.main(["sweep", "vcrw1", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err
    assert not out.exists()


def test_bad_input_from_the_shell(tmp_path):
    vcrw = os.path.join(os.path.dirname(sys.executable), "vcrw")
    r = subprocess.run([vcrw, "sweep", "vcrw1", "--grid",
                        "mass=1,2", "--out", str(tmp_path / "s.csv")],
                       capture_output=True, text=True, timeout=HANG_S)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        r.stderr.strip()] and "unknown parameter 'mass'" in r.stderr


def test_store_round_trip(tmp_path):
    t = sweep_store.Table(str(tmp_path / "t.csv"), ["model", "x", "failure_detail"])
    t.open()
    t.append({"model": "vcrw1", "x": 0.1 + 0.2, "failure_detail": 'a, "quoted"'})
    t.append({"model": "vcrw1", "x": None, "failure_detail": None})
    t.close()
    assert t.read() == [{"model": "vcrw1", "x": 0.1 + 0.2, "failure_detail": 'a, "quoted"'},
                        {"model": "vcrw1", "x": None, "failure_detail": None}]


def test_store_reads_fields_longer_than_csvs_default_limit(tmp_path):
    """A Markov pilot walk's landings are one field (0.5 MB for tw4's 4000 steps);
    csv's default limit is 128 kB, and the process-wide limit is set back after."""
    import csv
    before = csv.field_size_limit(128 * 1024)      # csv's default, whatever ran before
    try:
        t = sweep_store.Table(str(tmp_path / "t.csv"), ["model", "failure_detail"])
        t.open()
        t.append({"model": "tw4", "failure_detail": "x" * 300_000})
        t.close()
        assert t.read() == [{"model": "tw4", "failure_detail": "x" * 300_000}]
    finally:
        csv.field_size_limit(before)


@pytest.mark.parametrize("engine", ["reference", "mujoco"])
def test_process_pool_and_dask_give_the_same_rows(fake_engines, tmp_path, engine):
    def run(name, *extra):
        out = tmp_path / f"{name}.csv"
        assert cli.main(["sweep", "vcrw1", "--engine", engine, "--b", "0.2,0.22,0.24",
                         "--slope", "0.04:0.1:4", "--out", str(out), *extra]) == 0
        return sorted(out.read_text().splitlines())
    serial = run("serial", "--jobs", "1")
    assert run("pool", "--jobs", "2") == serial
    assert run("dask", "--jobs", "2", "--executor", "dask") == serial


def test_pool_workers_take_the_environment_of_their_study(monkeypatch):
    """The pool's workers are forked from a forkserver that keeps the environment of
    its own start; a study started later in the same process must still see its own
    (model folder, progress switch, ...)."""
    import multiprocessing

    from vcrw_mj.studies.executors import ProcessExecutor
    with multiprocessing.get_context("forkserver").Pool(1) as early:   # the server starts
        early.apply(os.getpid)
    monkeypatch.setenv("VCRW_TEST_STUDY_ENV", "this study")
    pool = ProcessExecutor(2)
    try:
        assert list(pool.map_unordered(os.getenv, ["VCRW_TEST_STUDY_ENV"] * 2)) == [
            "this study"] * 2
    finally:
        pool.close()


def test_dask_scheduler_address(fake_engines, tmp_path):
    from dask.distributed import LocalCluster
    with LocalCluster(n_workers=1, processes=False, dashboard_address=":0") as cluster:
        out = tmp_path / "s.csv"
        assert cli.main(["sweep", "vcrw1", "--b", "0.2,0.3", "--slope", "0.04,0.08",
                         "--executor", "dask", "--scheduler", cluster.scheduler_address,
                         "--out", str(out)]) == 0
    assert len(_read_csv(out)) == 4


def test_reference_curve_cut_short_is_followed_again_once(fake_engines, tmp_path):
    out = tmp_path / "s.csv"
    argv = ["sweep", "vcrw1", "--b", "0.2,0.3", "--slope", "0.02:0.1:5", "--jobs", "1",
            "--out", str(out)]
    assert cli.main(argv) == 0
    full = sorted(out.read_text().splitlines())
    lines = out.read_text().splitlines(keepends=True)
    out.write_text("".join(lines[:8]))  # the second curve cut after 2 of its 5 points
    fake_engines.clear()
    assert cli.main(argv) == 0
    assert fake_engines.get() == [7]    # only the second curve, followed again whole
    assert sorted(out.read_text().splitlines()) == full
    edges = _read_csv(tmp_path / "s.edges.csv")
    assert sorted(float(e["b"]) for e in edges) == [0.2, 0.3]  # not written twice
    assert len(pq.read_table(tmp_path / "s.edges.parquet")) == 2


def test_curve_whose_continuation_raises_is_solved_point_by_point(
        fake_engines, monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sweep.ENGINE_CALLS, "reference", fake_curve_that_raises_at_b_03)
    out = tmp_path / "s.csv"
    assert cli.main(["sweep", "vcrw1", "--b", "0.2,0.3", "--slope", "0.02:0.1:5",
                     "--jobs", "1", "--out", str(out)]) == 0
    rows = _read_csv(out)
    assert len(rows) == 10 and all(r["status"] in ("walking", "failed") for r in rows)
    assert sum(r["status"] == "walking" and r["b"] == "0.3" for r in rows) == 3
    edges = _read_csv(tmp_path / "s.edges.csv")
    assert sorted((e["b"], e["kind"]) for e in edges) == [("0.2", "exists_until"),
                                                           ("0.3", "continuation_error")]
    assert "broken continuation" in edges[-1]["detail"]
    assert "continuation raised on 1 curve" in capsys.readouterr().err
