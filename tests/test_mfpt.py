"""vcrw mfpt: the censored estimator and its interval, the study's tables (streamed,
resumable, SIGKILL included), its refusals, and the Markov chain against Monte Carlo."""
from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from reference_solver.records import Failure, Run, Step
from vcrw_mj import cli
from vcrw_mj.studies import mfpt

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# -- the estimator ---------------------------------------------------------------------
def test_without_censoring_the_estimate_is_the_mean():
    steps = [0, 3, 7, 12, 40, 5]
    est = mfpt.censored_mfpt(steps, [True] * len(steps))
    assert est.mfpt == pytest.approx(np.mean(steps), rel=1e-15)
    assert est.low < est.mfpt < est.high


def test_interval_covers_the_true_mfpt_at_its_level():
    # geometric failures (per-step probability p), censored at 30 steps: the 95 %
    # interval must cover (1 - p) / p in at least 95 % of 600 repetitions, less the
    # binomial scatter of that count (3 sd: 2.7 %)
    rng = np.random.default_rng(7)
    p, n, cap = 0.05, 150, 30
    truth = (1 - p) / p
    covered = 0
    reps = 600
    for _ in range(reps):
        k = rng.geometric(p, n) - 1          # steps completed before the failure
        failed = k < cap
        est = mfpt.censored_mfpt(np.minimum(k, cap).tolist(), failed.tolist())
        covered += est.low <= truth <= est.high
    assert covered / reps >= 0.95 - 3 * math.sqrt(0.95 * 0.05 / reps)


def test_no_failure_gives_a_lower_bound_only():
    est = mfpt.censored_mfpt([100] * 20, [False] * 20)
    assert est.mfpt == math.inf and est.high == math.inf
    # 2000 steps without a failure: the per-step failure probability is below
    # 1 - 0.025^(1/2000) at 97.5 %, so the MFPT is above about 540 steps
    assert est.low == pytest.approx((1 - (1 - 0.025 ** (1 / 2000))) / (1 - 0.025 ** (1 / 2000)),
                                    rel=1e-6)


# -- the study's machinery on a stand-in engine ----------------------------------------
def fake_trials(model, params, terrains, max_steps, nthread):
    """Geometric walks: the seed fixes the failure step (per-step probability sigma x
    10 / m), so results are known and independent of where a task runs."""
    out = []
    for p, spec in zip(params, terrains):
        rng = np.random.default_rng(spec.seed)
        k = int(rng.geometric(min(1.0, spec.sigma * 10)) - 1)
        steps = [Step(0.0, 0.5, 0.23, 0.1, 40.0, 0.5)] * min(k, max_steps)
        fail = Failure("stopped", 1.0, k) if k < max_steps else None
        out.append(Run(model, "reference", p.as_dict(model), None, steps, fail, 1.0, 0.0))
    if os.environ.get("FAKE_MFPT_SLOW"):
        time.sleep(float(os.environ["FAKE_MFPT_SLOW"]))
    return out


@pytest.fixture
def fake_engine(monkeypatch):
    monkeypatch.setitem(mfpt.ENGINE_CALLS, "reference", fake_trials)
    monkeypatch.setenv("VCRW_PROGRESS", "0")


def _rows(path, drop=("wall_time_s",)):
    with open(path, newline="") as f:
        return sorted(({k: v for k, v in r.items() if k not in drop}
                       for r in csv.DictReader(f)), key=lambda r: tuple(r.values()))


ARGS = ["mfpt", "vcrw2", "--sigma", "0.004,0.008", "--trials", "40", "--max-steps", "25"]


def test_tables_and_plot(fake_engine, tmp_path):
    out = tmp_path / "m.csv"
    assert cli.main([*ARGS, "--jobs", "1", "--out", str(out)]) == 0
    trials = _rows(tmp_path / "m.trials.csv")
    assert len(trials) == 80
    summary = _rows(out)
    assert [(r["sigma"], r["method"]) for r in summary] == [("0.004", "monte_carlo"),
                                                            ("0.008", "monte_carlo")]
    for r in summary:
        mine = [t for t in trials if t["sigma"] == r["sigma"]]
        steps = [int(t["steps"]) for t in mine]
        failed = [t["status"] == "failed" for t in mine]
        est = mfpt.censored_mfpt(steps, failed)
        assert float(r["mfpt_steps"]) == est.mfpt
        assert int(float(r["trials"])) == 40 and int(float(r["failures"])) == sum(failed)
        assert float(r["ci_low"]) <= float(r["mfpt_steps"]) <= float(r["ci_high"])
    assert (tmp_path / "m.png").stat().st_size > 0 and (tmp_path / "m.pdf").exists()


def test_plot_draws_one_curve_per_slope(monkeypatch, tmp_path):
    # the same walker at two slopes (a speed-matched comparison) is two curves, each
    # named by its slope and holding its own rows
    from vcrw_mj.studies import mfpt_plot, sweep_plot
    figs = []
    monkeypatch.setattr(sweep_plot, "save", lambda fig, paths: figs.append(fig) or paths)

    def rows(slope, scale):
        return [dict(model="rw8", engine="reference", method="monte_carlo", slope=slope,
                     corr=0.1, sigma=s, mfpt_steps=scale / s, ci_low=0.5 * scale / s,
                     ci_high=2 * scale / s) for s in (0.004, 0.008)]
    mfpt_plot.plot_mfpt([rows(0.1, 1.0), rows(0.0725, 0.1)], [str(tmp_path / "p.png")])
    lines = {ln.get_label(): ln for ln in figs[0].axes[0].get_lines()
             if not ln.get_label().startswith("_")}
    assert sorted(lines) == ["rw8 reference (monte carlo), slope 0.0725",
                             "rw8 reference (monte carlo), slope 0.1"]
    assert list(lines["rw8 reference (monte carlo), slope 0.1"].get_ydata()) == [250, 125]
    assert list(lines["rw8 reference (monte carlo), slope 0.0725"].get_ydata()) == [25, 12.5]


def test_plot_shows_lower_bounds_inside_the_axes(monkeypatch, tmp_path):
    # a sigma with no failure has only a lower bound: its marker and arrow must lie
    # inside the axes even where no finite point is near (annotations do not autoscale)
    from vcrw_mj.studies import mfpt_plot, sweep_plot
    figs = []
    monkeypatch.setattr(sweep_plot, "save", lambda fig, paths: figs.append(fig) or paths)
    rows = [dict(model="vcrw1", engine="reference", method="monte_carlo", slope=0.1,
                 corr=0.1, sigma=0.002, mfpt_steps=math.inf, ci_low=2710.0,
                 ci_high=math.inf),
            dict(model="vcrw1", engine="reference", method="monte_carlo", slope=0.1,
                 corr=0.1, sigma=0.006, mfpt_steps=25.0, ci_low=20.0, ci_high=31.0)]
    mfpt_plot.plot_mfpt([rows], [str(tmp_path / "p.png")])
    ax = figs[0].axes[0]
    assert ax.get_xlim()[0] < 2 < ax.get_xlim()[1]
    assert ax.get_ylim()[1] >= 3 * 2710


def test_resume_repairs_a_torn_line_and_runs_only_what_is_missing(fake_engine, tmp_path):
    out = tmp_path / "m.csv"
    assert cli.main([*ARGS, "--jobs", "1", "--out", str(out)]) == 0
    whole = _rows(tmp_path / "m.trials.csv")
    lines = (tmp_path / "m.trials.csv").read_text().splitlines(keepends=True)
    (tmp_path / "m.trials.csv").write_text("".join(lines[:31]) + lines[31][:17])  # torn
    assert cli.main([*ARGS, "--jobs", "1", "--out", str(out)]) == 0
    assert _rows(tmp_path / "m.trials.csv") == whole


def test_refuses_a_file_of_another_study(fake_engine, tmp_path, capsys):
    out = tmp_path / "m.csv"
    assert cli.main([*ARGS, "--jobs", "1", "--out", str(out)]) == 0
    assert cli.main([*ARGS, "--corr", "0.2", "--jobs", "1", "--out", str(out)]) == 2
    assert "corr" in capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["--sigma", "-0.01"], "must not be negative"),
    (["--sigma", "0.01", "--corr", "-1"], "must be positive"),
    (["--sigma", "0.01", "--trials", "0"], "positive integer"),
    (["--sigma", "0.01", "--max-steps", "-5"], "positive integer"),
    (["--sigma", "0.01,0.01"], "repeats"),
    (["--sigma", "0.01", "--engine", "mujoco", "--method", "markov"], "--engine reference"),
    (["--sigma", "0.01", "--trials", "100000000"], "would take about"),
    (["--sigma", "0.01", "--set", "timestep=1e-4"], "contact settings"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, argv, words):
    out = tmp_path / "m.csv"
    assert cli.main(["mfpt", "vcrw2", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("engine", ["reference", "mujoco"])
def test_vcrw3_is_refused_before_any_file(tmp_path, capsys, engine):
    """The batched trials walk the passive walkers only: one line, no header-only
    tables left to block the next study at the same path."""
    assert cli.main(["mfpt", "vcrw3", "--engine", engine, "--sigma", "0.006",
                     "--trials", "3", "--out", str(tmp_path / "m.csv")]) == 2
    err = capsys.readouterr().err
    assert "does not take vcrw3" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["mfpt", "basin"])
def test_help_lists_only_the_models_the_study_takes(capsys, command):
    with pytest.raises(SystemExit):
        cli.main([command, "--help"])
    line = next(s for s in capsys.readouterr().out.splitlines() if "MODEL  " in s)
    assert line.split()[1:] == ["vcrw1,", "vcrw2,", "rw8,", "tw4"]


def test_a_csv_that_is_not_this_study_is_left_alone(tmp_path, capsys):
    out = tmp_path / "m.csv"
    out.write_text("name,score\nalice,1\n")
    assert cli.main(["mfpt", "vcrw2", "--sigma", "0.006", "--trials", "3",
                     "--max-steps", "10", "--jobs", "1", "--out", str(out)]) == 2
    assert "other columns" in capsys.readouterr().err
    assert out.read_text() == "name,score\nalice,1\n"
    assert list(tmp_path.iterdir()) == [out]


def test_too_large_studies_are_refused_at_once(tmp_path):
    t0 = time.perf_counter()
    for argv in (["sweep", "vcrw2", "--slope", "0.1:0.2:100000000"],
                 ["basin", "vcrw2", "--x=-0.3:0.3:100000", "--y", "0.5:3:100000"],
                 ["mfpt", "vcrw2", "--sigma", "0.001:0.01:1000", "--trials", "100000"]):
        r = subprocess.run([sys.executable, "-m", "vcrw_mj", *argv, "--out",
                            str(tmp_path / "x.csv")], capture_output=True, text=True,
                           cwd=tmp_path)
        assert r.returncode == 2, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
        assert "would take about" in r.stderr or "more than the" in r.stderr
    assert time.perf_counter() - t0 < 60          # refused before any work
    assert sorted(os.listdir(tmp_path)) == []


# -- real engines ----------------------------------------------------------------------
REAL = ["mfpt", "vcrw2", "--sigma", "0.008,0.01", "--trials", "30", "--max-steps", "40",
        "--jobs", "1"]


def test_sigkill_then_resume_gives_the_uninterrupted_table(tmp_path):
    env = {**os.environ, "VCRW_PROGRESS": "0", "PYTHONPATH": ROOT}
    whole = tmp_path / "whole.csv"
    assert cli.main([*REAL, "--out", str(whole)]) == 0
    cut = tmp_path / "cut.csv"
    proc = subprocess.Popen([sys.executable, "-m", "vcrw_mj", *REAL, "--out", str(cut)],
                            env=env, cwd=tmp_path, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    trials_file = tmp_path / "cut.trials.csv"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if trials_file.exists() and len(trials_file.read_text().splitlines()) > 20:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the study finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(trials_file.read_text().splitlines()) - 1
    assert 0 < done < 60
    assert cli.main([*REAL, "--out", str(cut)]) == 0
    assert _rows(tmp_path / "cut.trials.csv") == _rows(tmp_path / "whole.trials.csv")
    assert _rows(cut) == _rows(whole)


def test_markov_chain_agrees_with_monte_carlo(tmp_path, monkeypatch):
    """At sigma = 9 mm (MFPT of a few steps): each estimate lies in the other's
    interval. Reduced sizes (the defaults are measured in docs/robustness.md)."""
    from vcrw_mj.studies import markov
    monkeypatch.setenv("VCRW_PROGRESS", "0")
    monkeypatch.setattr(markov, "PILOT_TRIALS", 150)
    monkeypatch.setattr(markov, "BINS", 36)
    monkeypatch.setattr(markov, "SAMPLES_PER_BIN", 40)
    out = tmp_path / "k.csv"
    assert cli.main(["mfpt", "vcrw2", "--sigma", "0.009", "--trials", "300", "--max-steps",
                     "100", "--method", "both", "--jobs", "2", "--out", str(out)]) == 0
    rows = {r["method"]: r for r in _rows(out)}
    mc, mk = rows["monte_carlo"], rows["markov"]
    assert float(mc["ci_low"]) <= float(mk["mfpt_steps"]) <= float(mc["ci_high"])
    assert float(mk["ci_low"]) <= float(mc["mfpt_steps"]) <= float(mk["ci_high"])
    assert "eigenvalue" in mk["detail"]


# -- the Markov chain's parts ------------------------------------------------------------
def test_bins_are_the_occupied_cells():
    # states on a V (P2 = |P1|): the 3 x 3 grid of quantiles leaves cells empty, and
    # each bin must hold pilot states (an empty one got no transitions, so the chain
    # was never complete and never estimated)
    from vcrw_mj.studies.markov import Bins
    t = np.linspace(-1, 1, 301)
    F = np.column_stack([t, np.abs(t)])
    bins = Bins.from_features(F, 9, 2)
    assert bins.count < 9
    assert sorted(set(bins.of(F).tolist())) == list(range(bins.count))


SMALL_CHAIN = ["mfpt", "vcrw1", "--sigma", "0.01", "--method", "markov", "--trials", "1",
               "--max-steps", "5", "--jobs", "1"]


@pytest.fixture(scope="module")
def small_chain(tmp_path_factory):
    """A whole chain at reduced sizes (24 pilot walks of 5 steps, 9 bins x 6): its
    summary and its transitions' file."""
    from vcrw_mj.studies import markov
    out = tmp_path_factory.mktemp("chain") / "c.csv"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("VCRW_PROGRESS", "0")
        mp.setattr(markov, "PILOT_TRIALS", 24)
        mp.setattr(markov, "BINS", 9)
        mp.setattr(markov, "SAMPLES_PER_BIN", 6)
        assert cli.main([*SMALL_CHAIN, "--out", str(out)]) == 0
    return out


def _chain_rows(path):
    from vcrw_mj.studies import markov, sweep_store
    return sweep_store.Table(str(path), markov._columns("vcrw1"), text_cols=markov.TEXT).read()


def test_the_interval_does_not_depend_on_the_transitions_order(small_chain):
    # rows arrive in the order tasks finish (--jobs, resumes): the same rows in
    # another order must give the same estimate and interval, to the bit
    from reference_solver.params import make_params
    from vcrw_mj.studies import markov
    rows = _chain_rows(small_chain.with_suffix(".markov.csv"))
    pilot = [r for r in rows if r["kind"] == "pilot"]
    steps = [r for r in rows if r["kind"] == "step"]
    assert len(steps) > 20 and any(r["status"] == "failed" for r in steps)
    p = make_params("vcrw1")
    a = markov.estimate(pilot, steps, "vcrw1", p, 0.95)
    b = markov.estimate(pilot, steps[::-1], "vcrw1", p, 0.95)
    assert (a.mfpt, a.low, a.high) == (b.mfpt, b.low, b.high)


def test_the_chains_mfpt_is_the_expected_steps_before_absorption():
    """Two bins: from the start (all in bin 0) the walker stays with 0.5, moves to bin
    1 with 0.4 and fails with 0.1; bin 1 fails with 0.2 and goes back with 0.8. The
    steps from bin i up to the failing one, n = (I - Q)^-1 1: n0 = 1 + 0.5 n0 + 0.4 n1
    and n1 = 1 + 0.8 n0, so n0 = 1.4 / 0.18; the MFPT counts the steps before it."""
    from vcrw_mj.studies import markov
    Q = np.array([[0.5, 0.4], [0.8, 0.0]])
    mfpt, lam = markov.solve(Q, 0.0, np.array([1.0, 0.0]))
    assert mfpt == pytest.approx(1.4 / 0.18 - 1, rel=1e-12)
    assert lam == pytest.approx(max(abs(np.linalg.eigvals(Q))), rel=1e-12)
    assert markov.solve(Q, 0.25, np.array([1.0, 0.0]))[0] == pytest.approx(0.75 * mfpt)


#: Transition counts of three bins that never fail, for which numpy's solver does not
#: see that I - Q is singular (it returns -2.5e16 for every bin).
_NEVER_FAILING = np.array([[6.0, 4.0, 6.0], [3.0, 4.0, 6.0], [5.0, 4.0, 3.0]])


@pytest.mark.parametrize("Q", [np.array([[0.5, 0.4], [0.0, 1.0]]),        # 1 holds
                               np.array([[0.9, 0.1, 0.0], [0.0, 0.5, 0.5],
                                         [0.0, 0.5, 0.5]]),              # 1-2 cycle
                               _NEVER_FAILING / _NEVER_FAILING.sum(axis=1, keepdims=True)])
def test_a_chain_that_can_stay_for_good_has_an_infinite_mfpt(Q):
    """A bootstrap draw of few transitions that never fail: I - Q is singular, and
    numpy's solver may return 1e16 of either sign instead of saying so."""
    from vcrw_mj.studies import markov
    start = np.eye(len(Q))[0]
    assert markov.solve(Q, 0.0, start)[0] == math.inf
    Q_unreached = np.array([[0.5, 0.0], [0.0, 1.0]])     # bin 1 not reachable: finite
    assert markov.solve(Q_unreached, 0.0, np.array([1.0, 0.0]))[0] == pytest.approx(1.0)


def test_an_interval_with_infinite_draws_is_made_of_order_statistics():
    from vcrw_mj.studies import markov
    boots = [float(x) for x in range(1, 96)] + [math.inf] * 5
    lo, hi = markov._interval(boots, 0.95)
    assert (lo, hi) == (3.0, math.inf)
    assert markov._interval(list(range(1, 101)), 0.9) == pytest.approx(
        tuple(np.quantile(range(1, 101), [0.05, 0.95])), rel=1e-12)


def test_a_chain_file_that_does_not_match_is_refused(small_chain, tmp_path, monkeypatch,
                                                    capsys):
    # a transition of no bin (a file of another version): one line, exit 2, not an
    # estimate from the wrong counts, nor none at all
    import shutil
    from vcrw_mj.studies import markov
    (summary,) = _rows(small_chain)
    bins, steps = (int(w) for w in summary["detail"].split(" transitions")[0].split(" bins, "))
    assert summary["method"] == "markov" and steps == 6 * bins
    out = tmp_path / "c.csv"
    shutil.copy(small_chain.with_suffix(".markov.csv"), tmp_path / "c.markov.csv")
    lines = (tmp_path / "c.markov.csv").read_text().splitlines(keepends=True)
    fields = next(ln for ln in lines[1:] if ",step," in ln).split(",")
    fields[markov.COLUMNS.index("bin")] = "99"
    (tmp_path / "c.markov.csv").write_text("".join(lines) + ",".join(fields))
    monkeypatch.setenv("VCRW_PROGRESS", "0")
    monkeypatch.setattr(markov, "PILOT_TRIALS", 24)
    monkeypatch.setattr(markov, "BINS", 9)
    monkeypatch.setattr(markov, "SAMPLES_PER_BIN", 6)
    assert cli.main([*SMALL_CHAIN, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "1 of no bin" in err


def _landings(model: str, walks: int, steps: int) -> list:
    """The section states of ``walks`` walks of up to ``steps`` steps at sigma = 10 mm
    (seeds 0, 1, ...)."""
    from reference_solver.params import make_params
    from reference_solver.terrain import RoughSpec
    from reference_solver.trials import trials
    p = make_params(model)
    sections = []
    trials(model, [p] * walks, [RoughSpec(0.01, 0.1, i) for i in range(walks)], steps,
           sections=sections)
    return [s for walk in sections for s in walk if s is not None]


def test_rw8_steps_from_its_section():
    # rw8's rear foot is released at its impact: a transition holding both feet of its
    # one rigid body had singular constraints (a FloatingPointError, the study's end).
    # From a real walk's landings, on new ground, it steps on.
    from reference_solver.params import make_params
    from reference_solver.terrain import RoughSpec
    from reference_solver.trials import step_from
    p = make_params("rw8")
    states = _landings("rw8", 4, 4)
    assert len(states) >= 3
    outcomes = []
    for k, s in enumerate(states[:3]):
        floor = RoughSpec(0.01, 0.1, 100 + k).conditioned(-1.0, s.fore_x + 2.0, s.feet())
        nxt, failure = step_from("rw8", p, s, floor, 0.01)
        outcomes.append(failure.reason if failure else "next")
        if nxt is not None:       # the next landing: the fore foot a step ahead
            assert 0.5 * s.fore_x < nxt.fore_x < 1.5 * s.fore_x
    assert "next" in outcomes and "numerical" not in outcomes


def test_a_numerical_breakdown_is_a_failed_transition(monkeypatch):
    from reference_solver import trials as rs_trials
    from reference_solver.params import make_params
    from reference_solver.terrain import RoughSpec
    from vcrw_mj.studies import markov
    p = make_params("vcrw1")
    sections = []
    rs_trials.trials("vcrw1", [p], [RoughSpec(0.01, 0.1, 0)], 2, sections=sections)
    state = next(s for s in sections[0] if s is not None)

    def singular(*args, **kwargs):
        raise FloatingPointError("singular constraint matrix J M^-1 J^T")
    monkeypatch.setattr(rs_trials, "step_from", singular)
    task = markov.StepTask("vcrw1", p, 0.01, 0.1, ((0, 0, 0, 7, state.to_list()),))
    (row,) = markov.execute(task)["rows"]
    assert (row["status"], row["failure_reason"], row["states"]) == ("failed", "numerical", None)


def _early_slips(states, p, points) -> int:
    """Transitions of tw4 from ``states`` that fail 'slip' within 5 ms, each on new
    ground conditioned on ``points(state)``."""
    from reference_solver.terrain import RoughSpec
    from reference_solver.trials import step_from
    n = 0
    for k, s in enumerate(states):
        floor = RoughSpec(0.01, 0.1, 5_000_000 + k).conditioned(-1.0, s.fore_x + 2.0,
                                                                points(s))
        _, failure = step_from("tw4", p, s, floor, 0.01)
        n += failure is not None and failure.reason == "slip" and failure.t < 0.005
    return n


def test_tw4s_transitions_keep_the_ground_under_its_trailing_foot():
    # tw4's trailing foot 4B hangs just above the ground behind the rear foot: new
    # ground conditioned on the two held feet alone sank it (a 'slip' within 5 ms);
    # conditioned on the near feet too, none is (docs/robustness.md)
    from reference_solver.params import make_params
    p = make_params("tw4")
    states = _landings("tw4", 20, 50)
    assert len(states) > 900 and sum(1 for s in states if s.near) > len(states) / 2
    assert _early_slips(states, p, lambda s: s.feet()[:2]) >= 5
    assert _early_slips(states, p, lambda s: s.feet()) == 0


def test_a_transition_passes_through_the_ground_under_the_near_feet(monkeypatch):
    # tw4's near feet go through the table's JSON into the transition's new ground
    import json
    from reference_solver.params import make_params
    from vcrw_mj.studies import markov
    p = make_params("tw4")
    pilot = markov.PilotTask("tw4", p, 0.01, 0.1, (markov.PILOT_SEED,), 10)
    (row,) = markov.execute(pilot)["rows"]
    vec = next(v for v in json.loads(row["states"]) if v and isinstance(v[-1], list))
    floors = []

    def record(task, state, floor):
        floors.append(floor)
        return None, Failure("slip", 0.0, 0, (), "")
    monkeypatch.setattr(markov, "_step", record)
    markov.execute(markov.StepTask("tw4", p, 0.01, 0.1, ((0, 0, 0, markov.STEP_SEED, vec),)))
    near = [pt for pt in vec if isinstance(pt, list)]
    h, s = floors[0].evaluate([x for x, _, _ in near])
    assert np.allclose(h, [z for _, z, _ in near], atol=1e-12)
    assert np.allclose(s, [d for _, _, d in near], atol=1e-10)


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2", "rw8"])
def test_only_tw4_has_feet_near_the_ground(model):
    # their chains are the ones measured before near feet were kept
    states = _landings(model, 20, 50)
    assert len(states) > 100 and not any(s.near for s in states)


def test_a_section_state_reads_the_form_written_before_near_feet():
    from reference_solver.trials import SectionState
    old = [*np.arange(24.0), 0.001, -0.002, 0.23, 0.05, -0.04]
    state = SectionState.from_list(old)
    assert state.near == () and state.to_list() == old and len(state.feet()) == 2
    new = SectionState.from_list([*old, [-0.2, 0.003, 0.02]])
    assert new.near == ((-0.2, 0.003, 0.02),) and new.feet()[2] == (-0.2, 0.003, 0.02)
    assert new.to_list() == [*old, [-0.2, 0.003, 0.02]]
