"""Behaviours the README and docs describe, checked against the physics they name:
the zero-length double support (flag ``immediate_liftoff``), the friction check that
counts only while a foot carries 10 % of the weight, spring collapse, the released
foot's dip, and VCRW3's two lift-off readings in the reference (docs/vcrw3.md)."""
from __future__ import annotations

import numpy as np
import pytest

from reference_solver import engine as ref
from reference_solver import vcrw3 as r3
from reference_solver.cycle import CYCLE_ATOL, CYCLE_RTOL, find_cycle, section_state
from reference_solver.dynamics import build_system, solve_accel
from reference_solver.geometry import spring_lengths
from reference_solver.hybrid import STEP_TIMEOUT, Options, walk
from reference_solver.params import make_params

#: The friction ratio is checked only while the foot's normal force exceeds this share
#: of the walker's weight (README "Friction near lift-off").
CHECKED_SHARE = 0.10
#: A spring shorter than this has collapsed (README "Why a walk failed") [m].
COLLAPSE_M = 1e-4


@pytest.mark.parametrize("slope, flagged", [(0.14, False), (0.18, True)])
def test_immediate_liftoff_is_where_the_rear_foot_would_pull_on_the_floor(slope, flagged):
    """VCRW2, b = 0.16: at slope 0.18 the rear foot's normal force right after the
    impact (both feet held) is negative, so it leaves at once: zero-length double
    support and the flag; at 0.14 it is positive and the double support lasts."""
    p = make_params("vcrw2", b=0.16, slope=slope)
    c = find_cycle("vcrw2", p)
    assert c.converged
    (step,) = c.steps
    sys = build_system("vcrw2", p)
    _, lam = solve_accel(sys, c.q, c.qd, [(0, 0.0), (1, float(c.z[4]))])
    rear_normal = lam[1]
    if flagged:
        assert step.flags == ["immediate_liftoff"] and step.dls_fraction == 0.0
        assert rear_normal < 0
    else:
        assert step.flags == [] and step.dls_fraction > 0.01
        assert rear_normal > 0


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_friction_is_checked_only_above_a_tenth_of_the_weight(model):
    """The reported peak ratio is the largest |F_t/F_n| while F_n > 10 % of M g (from
    dense samples of one cycle, independently, to 1e-3: VCRW1's peak lies where the
    rear foot's load crosses 10 %, VCRW2's inside the fore foot's stance, where the
    reported value is 1.5e-4 low); below that share the ratio grows far larger as the
    rear foot unloads, and is not held against mu: mu just above the peak walks, just
    below it slips."""
    p = make_params(model)
    c = find_cycle(model, p)
    peak = c.steps[0].peak_friction_ratio
    sys = build_system(model, p)
    d = c.z[4] if model == "vcrw2" else c.z[2]
    r = walk(sys, p, c.q, c.qd, contacts=[(0, 0.0), (1, d)], lead=1,
             t_end=2 * STEP_TIMEOUT, stop_after=1, open_step=True, record=True,
             opts=Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL, sample_dt=2e-5))
    f = r.samples["foot_force"]                       # (N, 8, 2): tangential, normal
    fx, fz = f[..., 0].ravel(), f[..., 1].ravel()
    weight = p.total_mass(model) * p.g
    checked = fz > CHECKED_SHARE * weight
    sampled = np.max(np.abs(fx[checked] / fz[checked]))
    assert sampled == pytest.approx(peak, rel=1e-3)
    loaded = fz > 0
    assert np.max(np.abs(fx[loaded] / fz[loaded])) > 2 * peak
    above = find_cycle(model, p.with_values(mu=peak * 1.002), z0=c.z)
    below = find_cycle(model, p.with_values(mu=peak * 0.998), z0=c.z)
    assert above.converged
    assert not below.converged and below.failure.reason == "slip"


def test_spring_collapse_is_reported_where_a_spring_reaches_a_tenth_of_a_millimetre():
    """A walker without spring stiffness and with the springs close to the frame
    centres (b = L / 8) folds: a spring shrinks to nothing. The walk ends there as
    spring_collapse, and the spring lengths of the samples (from the geometry, not the
    solver) fall steadily to 0.1 mm at the reported time."""
    p = make_params("vcrw2", m=0.1, a=1 / 3, L=0.2439, b=0.03107, k=0.0, c=2.397,
                    L0=0.1783, g=19.13, mu=2.683, omega0=2.397, theta1=0.1928, slope=0.0)
    run = ref.simulate("vcrw2", p, 3.0)
    f = run.failure
    assert f is not None and f.reason == "spring_collapse", f
    assert "spring" in f.detail and "0.0001 m" in f.detail
    tr = run.trajectory
    shortest = spring_lengths(tr.q, p).min(axis=1)
    assert tr.t[-1] == pytest.approx(f.t, abs=1e-12)
    assert shortest[-1] == pytest.approx(COLLAPSE_M, rel=1e-6)
    last = shortest[tr.t > f.t - 0.01]
    assert np.all(np.diff(last) < 0) and last[0] > 10 * COLLAPSE_M
    assert np.all(shortest[:-1] > COLLAPSE_M)


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_released_foot_dips_about_two_hundredths_of_a_millimetre(model):
    """README/hybrid: the released rear foot sinks about 0.02 mm at Table I."""
    c = find_cycle(model, make_params(model))
    assert 1e-5 < c.max_dip < 3e-5


#: docs/vcrw3.md, the reference columns of the VCRW3 validation table: (T [s], S [m],
#: V [m/s], SR) of the 4-step cycle under each lift-off reading, to their 5 digits.
VCRW3_TABLE = {
    ("paper_sr", "consistent_release"): (0.48242, 0.22251, 0.46123, 0.10580),
    ("paper_sr", "normal_force"): (0.44821, 0.22296, 0.49744, 0.10540),
    ("paper_sr_d5_half", "consistent_release"): (0.47127, 0.22065, 0.46821, 0.10594),
    ("paper_sr_d5_half", "normal_force"): (0.44354, 0.22113, 0.49855, 0.10540),
}


@pytest.mark.parametrize("preset, reading", list(VCRW3_TABLE))
def test_vcrw3_reference_cycles_are_the_documented_ones(preset, reading):
    """The reference side of docs/vcrw3.md's table (T under docs/model.md's rule is
    5.9 % shorter than under consistent_release's, for both presets)."""
    g = r3.gait(make_params("vcrw3", preset=preset), "cycle", reading=reading)
    assert g.failure is None and g.period == 4
    got = (g.step_period, g.step_length, g.speed, g.sr)
    for value, documented in zip(got, VCRW3_TABLE[preset, reading]):
        assert abs(value - documented) <= 5e-6, (got, VCRW3_TABLE[preset, reading])
