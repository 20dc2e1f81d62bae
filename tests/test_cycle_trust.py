"""Limit cycles near bifurcations (reference_solver/cycle.py): the minimal period, the
stability verdict, period doubling, and difference stencils that straddle a
contact-mode border.

The period-doubling logic is checked on a synthetic map whose doubled orbit is known in
closed form: no stable period-2 gait was found in the walkers' physical range (VCRW2's
multiplier passes -1 at low damping, but the growing oscillation ends in a slip rather
than settling onto a 2-cycle; checked below), so only the synthetic map has one.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from reference_solver.cycle import (FD_STEP, MapValue, ReturnMap, find_cycle, minimal_period,
                                    periodic_orbit, solve, touchdown_to_reduced)
from reference_solver.cycle import section_state
from reference_solver.dynamics import build_system
from reference_solver.hybrid import STEP_TIMEOUT, walk
from reference_solver.params import make_params
from reference_solver.records import Step


def _step(flags=()):
    return Step(0.0, 1.0, 1.0, 0.0, 0.0, 0.0, flags=list(flags))


class FlipMap:
    """x' = -(1 + mu) x + cubic x^3, y' = y / 2. For mu > 0 the fixed point 0 has the
    multiplier -(1 + mu) (unstable). With cubic = 1 (a supercritical flip) the 2-cycle
    x = +-sqrt(mu) has multipliers (2 mu - 1)^2 and 1/4 (stable for 0 < mu < 1); with
    cubic = -1 (subcritical) |x'| > |x| everywhere: no other orbit exists."""

    model, names = "synthetic", ("x", "y")

    def __init__(self, mu: float, cubic: float = 1.0):
        self.mu, self.cubic = mu, cubic

    def __call__(self, z, n: int = 1) -> MapValue:
        x, y = np.asarray(z, float)
        for _ in range(n):
            x, y = -(1 + self.mu) * x + self.cubic * x ** 3, 0.5 * y
        return MapValue(np.array([x, y]), [_step() for _ in range(n)], None)


class SaddleMap:
    """z' = diag(1.5, 0.5) z: the fixed point 0 is unstable, with no flip."""

    model, names = "synthetic", ("x", "y")

    def __call__(self, z, n: int = 1) -> MapValue:
        z = np.asarray(z, float) * np.array([1.5, 0.5]) ** n
        return MapValue(z, [_step() for _ in range(n)], None)


class BorderMap:
    """z' = A z with A = diag(0.5, 0.3) where x <= border (steps unflagged), and
    diag(across, 0.3) beyond it (steps flagged immediate_liftoff): the fixed point 0
    lies within one difference step of the border."""

    model, names = "synthetic", ("x", "y")

    def __init__(self, border: float, across: float = 0.8):
        self.border, self.across = border, across

    def __call__(self, z, n: int = 1) -> MapValue:
        z = np.asarray(z, float)
        steps = []
        for _ in range(n):
            beyond = z[0] > self.border
            steps.append(_step(["immediate_liftoff"] if beyond else []))
            z = np.array([(self.across if beyond else 0.5) * z[0], 0.3 * z[1]])
        return MapValue(z, steps, None)


# -- synthetic maps ----------------------------------------------------------------------
def test_newton_on_the_two_step_map_near_a_period_one_orbit_reports_period_one():
    pmap = FlipMap(-0.1)                     # before the flip: 0 is stable (-0.9)
    raw = solve(pmap, [0.05, 0.1], 2)        # Newton alone: "a 2-cycle" at 0
    assert raw.converged and raw.period == 2 and np.max(np.abs(raw.z)) < 1e-9
    assert minimal_period(pmap, raw.z, 2) == 1
    c, _ = periodic_orbit(pmap, [0.05, 0.1], periods=[2])
    assert c.converged and c.period == 1 and c.stable
    np.testing.assert_allclose(sorted(c.multipliers.real), [-0.9, 0.5], atol=1e-8)
    assert "minimal period 1" in c.notes[0]


@pytest.mark.parametrize("mu", [0.002, 0.02])
def test_past_a_flip_the_stable_doubled_orbit_is_followed(mu):
    pmap = FlipMap(mu)
    c, _ = periodic_orbit(pmap, [0.01, 0.1])
    assert c.converged and c.period == 2 and c.stable
    assert abs(c.z[0]) == pytest.approx(math.sqrt(mu), abs=1e-9)
    assert abs(c.z[1]) < 1e-9
    np.testing.assert_allclose(sorted(abs(c.multipliers)), [0.25, (2 * mu - 1) ** 2],
                               atol=1e-7)
    assert any("past a period doubling" in n for n in c.notes)
    assert f"{-(1 + mu):.6g}" in c.notes[0]          # the flipped multiplier, named


def test_past_a_subcritical_flip_the_unstable_cycle_says_so():
    """No doubled orbit to follow: the period-1 orbit is reported with its verdict."""
    c, _ = periodic_orbit(FlipMap(0.05, cubic=-1.0), [0.01, 0.1])
    assert c.converged and not c.stable and c.period == 1
    assert any("no stable period-2 orbit" in n for n in c.notes)
    assert any(n.startswith("unstable period-1 orbit") for n in c.notes)


def test_an_unstable_cycle_without_a_flip_says_so():
    c, _ = periodic_orbit(SaddleMap(), [0.01, 0.1])
    assert c.converged and not c.stable and c.period == 1
    assert not c.flip and not any("doubling" in n for n in c.notes)
    assert any(n.startswith("unstable period-1 orbit") and "1.5" in n for n in c.notes)


def test_a_stencil_across_a_mode_border_is_one_sided_on_each_side():
    c = solve(BorderMap(0.5 * FD_STEP), [0.01, 0.01], 1)
    assert c.converged and np.max(np.abs(c.z)) < 1e-12
    fl = c.floquet
    assert fl.method == "one-sided" and fl.crossed == ("x",)
    np.testing.assert_allclose(sorted(fl.multipliers.real), [0.3, 0.5], atol=1e-9)
    np.testing.assert_allclose(sorted(fl.across.real), [0.3, 0.8], atol=1e-9)
    assert fl.mode == ((),) and fl.across_mode == (("immediate_liftoff",),)
    assert any("one-sided" in n and "along x" in n for n in c.notes)
    assert c.stable
    beyond = solve(BorderMap(0.5 * FD_STEP, across=1.2), [0.01, 0.01], 1)
    assert not beyond.stable            # unstable across the border: not stable


def test_a_stencil_inside_one_mode_is_central():
    c = solve(BorderMap(1.0), [0.01, 0.01], 1)
    assert c.floquet.method == "central" and c.floquet.across is None
    assert not any("one-sided" in n for n in c.notes)


# -- the walkers ------------------------------------------------------------------------
def test_vcrw2_two_step_newton_near_the_gait_reports_period_one():
    p = make_params("vcrw2")
    one = find_cycle("vcrw2", p)
    c = find_cycle("vcrw2", p, z0=one.z + 1e-3, period=2)
    assert c.converged and c.period == 1 and len(c.steps) == 1
    assert np.max(np.abs(c.z - one.z)) < 1e-9
    assert "minimal period 1" in " ".join(c.notes)


def _walk_touchdowns(model, p, z, steps):
    """Reduced states of ``steps`` touchdowns walked from the section state z (the
    plain simulation, not the Poincare map)."""
    sys = build_system(model, p)
    q, qd = section_state(model, p, z)
    d = z[4] if model == "vcrw2" else z[2]
    r = walk(sys, p, q, qd, contacts=[(0, 0.0), (1, d)], lead=1,
             t_end=(steps + 1) * STEP_TIMEOUT, stop_after=steps)
    return [touchdown_to_reduced(model, p, td) for td in r.touchdowns], r


def test_vcrw2_low_damping_flip_is_reported_unstable_and_grows_as_its_multiplier():
    """Below c = 0.477 N s/m (slope 0.1) VCRW2's cycle has a real multiplier below -1.
    A walk from the cycle plus a small push alternates step by step and grows by
    |multiplier| a step (within 1 %), and does not settle: no stable 2-cycle."""
    p3 = make_params("vcrw2", c=3.0)
    seed = find_cycle("vcrw2", p3)
    for c_value in (1.0, 0.6, 0.45):       # follow the branch down from c = 3
        seed = find_cycle("vcrw2", make_params("vcrw2", c=c_value), z0=seed.z, period=1)
    p = make_params("vcrw2", c=0.4)
    c = find_cycle("vcrw2", p, z0=seed.z, period=1)
    assert c.converged and c.period == 1 and not c.stable
    lam = min(c.multipliers, key=lambda m: m.real)
    assert abs(lam.imag) == 0 and -1.1 < lam.real < -1.0
    assert any("past a period doubling" in n for n in c.notes)
    ev, vec = np.linalg.eig(c.jacobian)
    v = np.real(vec[:, np.argmin(ev.real)])
    zs, _ = _walk_touchdowns("vcrw2", p, c.z + 1e-5 * v / np.max(np.abs(v)), 60)
    dev = np.array([(z - c.z) @ v for z in zs[:60]])
    assert np.all(np.sign(dev[1:]) != np.sign(dev[:-1]))        # alternates
    k = np.arange(20, 60)
    rate = math.exp(np.polyfit(k, np.log(np.abs(dev[20:60])), 1)[0])
    assert rate == pytest.approx(abs(lam.real), rel=0.01)
    assert np.all(np.abs(dev[40:60]) > np.abs(dev[20:40]))       # still growing


def test_vcrw2_border_of_zero_length_double_support_is_detected():
    """b = 0.16: double support shrinks to zero length between slopes 0.14 and 0.18
    (flag immediate_liftoff), and the dominant multiplier jumps there. Bisecting onto
    the border, a cycle whose difference stencil straddles it is found, and its
    one-sided multipliers on each side equal those of cycles a little way inside
    each mode (where the stencil is central)."""
    base = make_params("vcrw2", b=0.16)
    lo, hi = 0.14, 0.18
    c_lo, c_hi = find_cycle("vcrw2", base.with_values(slope=lo)), \
        find_cycle("vcrw2", base.with_values(slope=hi))
    assert c_lo.steps[0].flags == [] and c_hi.steps[0].flags == ["immediate_liftoff"]
    straddling = None
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        c = find_cycle("vcrw2", base.with_values(slope=mid), z0=c_lo.z, period=1)
        assert c.converged
        if c.floquet.method == "one-sided":
            straddling = c
            break
        if c.steps[0].flags:
            hi, c_hi = mid, c
        else:
            lo, c_lo = mid, c
    assert straddling is not None, "no stencil straddled the border"
    fl = straddling.floquet
    assert {fl.mode, fl.across_mode} == {((),), (("immediate_liftoff",),)}
    inside = {}
    for s in (mid - 1e-4, mid + 1e-4):
        c = find_cycle("vcrw2", base.with_values(slope=s), z0=straddling.z, period=1)
        assert c.floquet.method == "central"
        inside[tuple(c.steps[0].flags)] = c.floquet_max
    own = tuple(straddling.steps[0].flags)
    other = () if own else ("immediate_liftoff",)
    here, across = fl.multipliers, fl.across
    assert np.max(np.abs(here)) == pytest.approx(inside[own], abs=2e-3)
    assert np.max(np.abs(across)) == pytest.approx(inside[other], abs=2e-3)
    assert abs(inside[()] - inside[("immediate_liftoff",)]) > 5e-3      # a real jump
    assert any("one-sided" in n for n in straddling.notes)
