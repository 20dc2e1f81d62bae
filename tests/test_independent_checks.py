"""Results checked against something other than the code that computed them.

* Floquet multipliers (finite differences of the Poincare map) against the decay of a
  small perturbation in a plain walk;
* VCRW3's specific resistance (the controller's input power, integrated) against the
  energy balance of the cycle (dampers + impacts, from the samples alone);
* the `walk_min` presets (found by bisection on the cycle) against walks from the
  default start at and just below them;
* the controller against the closed-loop response it promises: a step in theta5d
  tracked as a critically damped double pole at -10 rad/s.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import energy_terms
from reference_solver import vcrw3 as r3
from reference_solver.cycle import (CYCLE_ATOL, CYCLE_RTOL, find_cycle, section_state,
                                    touchdown_to_reduced)
from reference_solver.dynamics import build_system
from reference_solver.geometry import default_start
from reference_solver.hybrid import STEP_TIMEOUT, Options, walk
from reference_solver.params import PAPER_VCRW3_SR, make_params

#: Size of the push off the fixed point (max-norm of the reduced state) and the steps
#: over which its decay is fitted: past the faster modes (|lambda_2| < 0.01 |lambda_1|
#: after 6 steps) and above the integrator's noise (the push is then 4e-9).
PUSH, FIT_STEPS = 1e-4, (6, 21)
#: The fitted decay rate per step against max |multiplier| (relative).
DECAY_RTOL = 0.01
#: The controller's promise (docs/vcrw3.md): theta5 - theta5d obeys a critically damped
#: double pole at -POLE (KP = POLE^2, KD = 2 POLE).
POLE = 10.0


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
@pytest.mark.parametrize("seed", [1, 2])
def test_floquet_multiplier_is_the_decay_rate_of_a_perturbation(model, seed):
    p = make_params(model)
    c = find_cycle(model, p)
    assert c.converged and c.period == 1
    rng = np.random.default_rng(seed)
    dz = rng.standard_normal(len(c.z))
    z = c.z + PUSH * dz / np.max(np.abs(dz))
    q, qd = section_state(model, p, z)
    d = z[4] if model == "vcrw2" else z[2]
    n = FIT_STEPS[1]
    r = walk(build_system(model, p), p, q, qd, contacts=[(0, 0.0), (1, d)], lead=1,
             t_end=(n + 1) * STEP_TIMEOUT, stop_after=n,
             opts=Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL))
    assert r.failure is None and len(r.touchdowns) >= n
    dist = np.array([np.max(np.abs(touchdown_to_reduced(model, p, td) - c.z))
                     for td in r.touchdowns[:n]])
    k = np.arange(*FIT_STEPS)
    rate = math.exp(np.polyfit(k, np.log(dist[k - 1]), 1)[0])
    assert rate == pytest.approx(c.floquet_max, rel=DECAY_RTOL)


@pytest.fixture(scope="module")
def vcrw3_cycle():
    p = make_params("vcrw3")                 # the default preset, paper_sr
    c = r3.find_cycle(p)
    assert c.converged
    steps, samples = r3.cycle_steps(p, c.z)
    return p, c, steps, samples


def test_vcrw3_sr_equals_the_energy_balance_of_the_cycle(vcrw3_cycle):
    """Over one cycle the mechanical energy returns (level ground), so the input work
    equals what the dampers and the impacts take; the controller's power is positive
    throughout, so SR's |power| is the power itself. SR to 1e-4 (relative) of
    (dissipation + impact losses) / (M g S), and the paper's SR = 0.1054 to its digits."""
    p, c, steps, s = vcrw3_cycle
    assert p.slope == 0.0
    sys = r3.build_system(p)
    t, q, qd = s["t"], s["q"], s["qd"]
    events = [t[0], *[st.t0 + st.T for st in steps]]
    E, diss, loss = energy_terms.terms(sys, p, t, q, qd, events)
    assert abs(E[-1] - E[0]) < 1e-8 * (diss[-1] + loss[-1])       # a closed cycle
    power = s["u"] * (qd[:, 2] - qd[:, 14])                       # u (theta1' - theta5')
    assert power.min() > 0
    dist = sum(st.S for st in steps)
    sr_energy = (diss[-1] + loss[-1]) / (p.total_mass("vcrw3") * p.g * dist)
    assert 0.1 * diss[-1] < loss[-1] < 0.9 * diss[-1]               # both terms matter
    assert r3.specific_resistance(steps, p) == pytest.approx(sr_energy, rel=1e-4)
    assert round(sr_energy, 4) == PAPER_VCRW3_SR


@pytest.mark.parametrize("preset", ["walk_min", "walk_min_d5_half"])
def test_walk_min_walks_and_just_below_it_stops(preset):
    """The smallest theta5d that walks (docs/vcrw3.md, to 1e-4 rad): a minute of walking
    from the default start at the preset, a stop within seconds 2e-3 rad below."""
    p = make_params("vcrw3", preset=preset)
    assert r3.find_cycle(p).stable
    at, _, _ = r3.run_walk(p, 60.0, sample_dt=1e-2)
    assert at.failure is None and len(at.steps) >= 40
    below, _, _ = r3.run_walk(p.with_values(theta5d=p.theta5d - 2e-3), 60.0, sample_dt=1e-2)
    assert below.failure is not None and below.failure.reason == "stopped"
    assert below.failure.t < 20.0


def test_theta5_tracks_a_step_in_theta5d_as_a_double_pole():
    """From the default start with the upper body upright and not turning (theta5 = 0,
    theta5' = 0), theta5d is a step of size theta5d at t = 0: until the first contact
    change, theta5 - theta5d = e0 (1 + POLE t) exp(-POLE t)."""
    p = make_params("vcrw3")
    assert p.KP == pytest.approx(POLE ** 2) and p.KD == pytest.approx(2 * POLE)
    q, qd = default_start("vcrw3", p)
    qd[12:14] = qd[0:2]        # the upper body translates with its hinge (limb 1's centre)
    qd[14] = 0.0
    r = walk(r3.build_system(p), p, q, qd, contacts=[(0, 0.0)], lead=0, t_end=1.0,
             opts=Options(sample_dt=1e-3), record=True)
    t, th5 = r.samples["t"], r.samples["q"][:, 14]
    t1 = next(e.t for e in r.events if e.kind in ("touchdown", "liftoff"))
    m = t < t1 - 1e-9
    assert t1 > 0.2 and m.sum() > 150                  # a long first phase
    e0 = th5[0] - p.theta5d
    expected = e0 * (1 + POLE * t[m]) * np.exp(-POLE * t[m])
    assert np.max(np.abs(th5[m] - p.theta5d - expected)) < 1e-8 * abs(e0)
