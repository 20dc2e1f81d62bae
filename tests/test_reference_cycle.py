"""The limit cycle: Newton on the Poincare map against long simulations and trends."""
import math
import subprocess
import sys as _sys
import json
from pathlib import Path

import numpy as np
import pytest

from reference_solver import engine
from reference_solver.continuation import follow
from reference_solver.cycle import (CYCLE_ATOL, CYCLE_RTOL, find_cycle, reduce, relabel,
                                    section_state, touchdown_to_reduced)
from reference_solver.dynamics import build_system, jacobian
from reference_solver.geometry import default_start
from reference_solver.hybrid import STEP_TIMEOUT, Options, walk
from reference_solver.params import make_params
from waiting import HANG_S

VCRW = Path(_sys.executable).with_name("vcrw")


@pytest.fixture(scope="module")
def cycles():
    return {m: find_cycle(m, make_params(m)) for m in ("vcrw1", "vcrw2")}


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_period_one_cycle_converges_from_the_default_start(cycles, model):
    c = cycles[model]
    assert c.converged and c.period == 1
    # a plain one-step walk from the fixed point returns to it (not Newton's residual)
    p = make_params(model)
    q, qd = section_state(model, p, c.z)
    d = c.z[4] if model == "vcrw2" else c.z[2]
    r = walk(build_system(model, p), p, q, qd, contacts=[(0, 0.0), (1, d)], lead=1,
             t_end=2 * STEP_TIMEOUT, stop_after=1, open_step=True,
             opts=Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL))
    assert np.max(np.abs(touchdown_to_reduced(model, p, r.touchdowns[0]) - c.z)) < 1e-9
    assert r.steps[0].T == pytest.approx(c.steps[0].T, rel=1e-10)
    assert len(c.z) == (5 if model == "vcrw1" else 9)
    assert c.floquet_max < 1                       # stable, as the paper reports
    assert len(c.steps) == 1 and c.steps[0].flags == []
    s = c.steps[0]
    assert 0 < s.dls_fraction < 0.2 and s.S > 0 and s.peak_normal_force > 0


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_section_state_round_trips_and_satisfies_the_double_support_constraints(cycles, model):
    p = make_params(model)
    z = cycles[model].z
    q, qd = section_state(model, p, z)
    assert np.allclose(reduce(model, p, q, qd), z, atol=1e-14)
    sys = build_system(model, p)
    d = z[4] if model == "vcrw2" else z[2]
    J, _, phi = jacobian(sys, q, qd, [(0, 0.0), (1, d)])
    assert np.max(np.abs(phi)) < 1e-14 and np.max(np.abs(J @ qd)) < 1e-13
    # relabelling eight times is a full turn of the ring: every angle less 2 pi
    q8, qd8 = relabel(q, qd, 7)
    q8, qd8 = relabel(q8, qd8, 1)
    assert np.allclose(q8[2::3], q[2::3] - 2 * np.pi) and np.allclose(q8[0::3], q[0::3])


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_newton_fixed_point_equals_the_state_after_a_long_walk(cycles, model):
    p = make_params(model)
    sys = build_system(model, p)
    q, qd = default_start(model, p)
    r = walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0, t_end=100.0)
    assert r.failure is None
    assert r.max_drift < 1e-9      # constraint residual met before any projection
    z_sim = touchdown_to_reduced(model, p, r.touchdowns[-1])
    assert np.max(np.abs(z_sim - cycles[model].z)) < 1e-8
    g = engine.gait(model, p, "simulate")
    assert g.failure is None and len(g.steps) == 20 and g.period == 1
    assert abs(g.step_period - cycles[model].steps[0].T) < 1e-8
    assert abs(g.step_length - cycles[model].steps[0].S) < 1e-8


def test_vcrw2_cycle_keeps_neighbour_angles_near_a_quarter_pi(cycles):
    th = cycles["vcrw2"].z[:4]
    assert np.max(np.abs(-np.diff(th) - math.pi / 4)) < 0.05        # rad


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_step_period_falls_and_speed_rises_with_slope(model):
    slopes = [0.08, 0.1, 0.14]
    res, edges = follow(model, make_params(model), "slope", slopes)
    assert all(r.failure is None for r in res) and edges == []
    T = [r.step_period for r in res]
    V = [r.speed for r in res]
    assert T[0] > T[1] > T[2] and V[0] < V[1] < V[2]


def test_continuation_locates_the_lower_slope_limit():
    res, edges = follow("vcrw2", make_params("vcrw2"), "slope", [0.1, 0.07], tol=1e-3)
    assert res[0].failure is None and res[1].failure is not None
    (e,) = edges
    assert e.kind == "exists_until" and e.side == "above" and 0.07 < e.value < 0.1
    # just above the edge a cycle exists, just below none does
    assert find_cycle("vcrw2", make_params("vcrw2", slope=e.value)).converged
    assert not find_cycle("vcrw2", make_params("vcrw2", slope=e.value - 2e-3)).converged


def test_cli_gait_json_and_simulate_method():
    out = subprocess.run([str(VCRW), "gait", "vcrw2", "--json"], capture_output=True,
                         text=True, timeout=HANG_S)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["status"] == "walking" and d["method"] == "cycle" and d["floquet_max"] < 1
    out = subprocess.run([str(VCRW), "gait", "vcrw2", "--method", "simulate"],
                         capture_output=True, text=True, timeout=HANG_S)
    assert out.returncode == 0, out.stderr
    assert "walking" in out.stdout and "step period" in out.stdout
    out = subprocess.run([str(VCRW), "gait", "vcrw1", "--slope", "0.01", "--json"],
                         capture_output=True, text=True, timeout=HANG_S)
    assert out.returncode == 3 and json.loads(out.stdout)["failure"]["reason"] == "stopped"


def test_continuation_locates_a_loss_of_stability_in_the_damping():
    """With weaker dampers (c) the cycle survives but its largest Floquet multiplier
    crosses 1 (about c = 0.48 N s/m at slope 0.1); reached from c = 3."""
    seed = find_cycle("vcrw2", make_params("vcrw2", c=3.0))
    res, edges = follow("vcrw2", make_params("vcrw2"), "c", [0.6, 0.35], tol=2e-3, seed=seed)
    assert [r.failure for r in res] == [None, None]
    assert res[0].floquet_max < 1 < res[1].floquet_max
    (e,) = edges
    assert e.kind == "stability" and e.side == "above" and 0.35 < e.value < 0.6
