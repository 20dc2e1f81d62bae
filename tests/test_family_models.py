"""The model family's new walkers: rw8 (rigid wheel) and tw4 (tensegrity walker).

rw8 is held to its closed form (reference_solver.rimless, docs/rw8.md), itself checked
here against a plain integration of the stance pendulum with the impact map; tw4's
limit cycle against the energy it must dissipate per step. MuJoCo: rw8 within 1 % of
the closed form, tw4 within 2 % of the exact cycle, both at default contact settings.
"""
import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reference_solver import engine as ref
from reference_solver import geometry as G
from reference_solver.cycle import walk_from_section
from reference_solver.dynamics import build_system, mechanical_energy, spring_series
from reference_solver.errors import ParameterError
from reference_solver.hybrid import Options
from reference_solver.params import Params, make_params
from reference_solver.rimless import ALPHA, fixed_point, min_slope
from vcrw_mj.engine import gait_batch
from vcrw_mj.engine import model as vm
from vcrw_mj.engine.names import Layout

#: MuJoCo walks this long before averaging here (the gaits' multipliers are below 0.85
#: per step: the start has decayed below 1e-6 by then).
WARMUP_S = 30.0


# -- rw8's closed form, against an integration that shares none of its formulas -------
def _pendulum_gait(p: Params, steps: int = 60):
    """Step period and rates of rw8 by integrating J psi'' = M g L sin(psi + phi) over
    each swing and applying conservation of angular momentum about the new foot."""
    M, I = 4 * p.m, 4 * p.m * p.a ** 2
    J = I + M * p.L ** 2

    def f(t, y):
        return [y[1], M * p.g * p.L / J * math.sin(y[0] + p.slope)]

    def reach(t, y):
        return y[0] - ALPHA
    reach.terminal, reach.direction = True, 1
    w = 2.0
    for _ in range(steps):
        sol = solve_ivp(f, (0, 10), [-ALPHA, w], events=reach, rtol=1e-12, atol=1e-13)
        T, w_minus = sol.t_events[0][0], sol.y_events[0][0][1]
        # angular momentum about the new foot: J w+ = (I + M L^2 cos(2 alpha)) w-
        w = (I + M * p.L ** 2 * math.cos(2 * ALPHA)) / J * w_minus
    return T, w_minus, w


@pytest.mark.parametrize("slope", [0.06, 0.1, 0.2])
def test_rw8_closed_form_matches_the_integrated_pendulum(slope):
    p = make_params("rw8", slope=slope)
    g = fixed_point(p)
    T, w_minus, w_plus = _pendulum_gait(p)
    assert g.step_period == pytest.approx(T, rel=1e-9)
    assert g.omega_minus == pytest.approx(w_minus, rel=1e-9)
    assert g.omega_plus == pytest.approx(w_plus, rel=1e-9)
    assert g.step_length == pytest.approx(2 * p.L * math.sin(math.pi / 8), rel=1e-15)
    assert g.floquet == pytest.approx(g.eta ** 2, rel=1e-15)


def test_rw8_lowest_slope_is_where_the_hub_just_passes_over():
    p = make_params("rw8")
    phi = min_slope(p)
    # at phi_min the rate at the vertical is zero, just above it positive
    from reference_solver.rimless import omega_squared
    at = fixed_point(p.with_values(slope=phi * (1 + 1e-9)))
    assert omega_squared(p.with_values(slope=at.slope), -at.slope, at.omega_plus) \
        == pytest.approx(0.0, abs=1e-7)
    with pytest.raises(ValueError):
        fixed_point(p.with_values(slope=0.9 * phi))
    assert 0.05 < phi < 0.055      # Table I: 0.0528 rad (docs/rw8.md)


#: The reference against the closed form (issue: 1e-6; measured about 1e-9, the map's
#: integrator tolerance and the Jacobian's difference quotient).
REF_TOL = 1e-6


@pytest.mark.parametrize("slope", [0.06, 0.1, 0.2])
def test_rw8_reference_cycle_is_the_closed_form(slope):
    """The exact engine's limit cycle (its one-number section: theta1' just after the
    impact, the fore foot held) against docs/rw8.md: T, S, the rates before and after
    the impact, the Floquet multiplier, the impulse and the energy the impact takes."""
    from reference_solver.cycle import find_cycle
    from vcrw_mj.studies.family import impact_numbers
    p = make_params("rw8", slope=slope)
    g = fixed_point(p)
    c = find_cycle("rw8", p)
    assert c.converged and c.period == 1
    assert c.z[0] == pytest.approx(g.omega_plus, rel=REF_TOL)
    st = c.steps[0]
    assert st.T == pytest.approx(g.step_period, rel=REF_TOL)
    assert st.S == pytest.approx(g.step_length, rel=REF_TOL)
    assert st.flags == [] and st.dls_fraction == 0.0      # one foot down at a time
    assert len(c.multipliers) == 1
    assert abs(c.multipliers[0]) == pytest.approx(g.floquet, rel=REF_TOL)
    r = walk_from_section(build_system("rw8", p), p, c.z, 1, record=True)
    at = np.flatnonzero(r.samples["t"] == r.touchdowns[-1].t)   # before, then after
    assert r.samples["qd"][at[0]][2] == pytest.approx(g.omega_minus, rel=REF_TOL)
    assert r.samples["qd"][at[-1]][2] == pytest.approx(g.omega_plus, rel=REF_TOL)
    hit = impact_numbers("rw8", p, c)
    assert hit.impulse == pytest.approx(g.impulse, rel=REF_TOL)
    assert hit.ke_lost_fraction == pytest.approx(g.energy_loss_fraction, rel=REF_TOL)


def test_rw8_reference_lowest_slope_is_the_closed_form():
    """Following the cycle down the slope, the reference loses it where the closed form
    says, and below that the wheel stops before its hub passes over the foot."""
    from reference_solver.continuation import follow
    p = make_params("rw8")
    phi = min_slope(p)
    _, edges = follow("rw8", p, "slope", [0.06, 0.05], tol=1e-8)
    assert len(edges) == 1 and edges[0].kind == "exists_until" and edges[0].side == "above"
    assert edges[0].value == pytest.approx(phi, abs=REF_TOL)
    run = ref.simulate("rw8", p.with_values(slope=0.9 * phi), 20.0)
    assert run.failure is not None and run.failure.reason == "stopped"


def test_rw8_has_no_spring_parameters():
    for name in ("k", "c", "b", "L0"):
        with pytest.raises(ParameterError, match="no spring-dampers"):
            make_params("rw8", **{name: 1.0})
    assert set(make_params("rw8").as_dict("rw8")) == {
        "m", "a", "L", "g", "mu", "omega0", "theta1", "slope"}


def test_rw8_system_is_one_rigid_body_without_springs():
    p = make_params("rw8")
    sys = build_system("rw8", p)
    assert np.all(sys.sysa[5] == 0) and np.all(sys.sysa[6] == 0)   # k = c = 0
    q, qd = G.default_start("rw8", p)
    from reference_solver.dynamics import jacobian
    J, _, phi = jacobian(sys, q, qd, [(0, 0.0)])
    assert np.linalg.matrix_rank(J) == 11          # 12 coordinates, 1 degree of freedom
    np.testing.assert_allclose(phi, 0.0, atol=1e-15)
    np.testing.assert_allclose(J @ qd, 0.0, atol=1e-14)


def test_rw8_mujoco_within_one_percent_of_the_closed_form():
    ps = [make_params("rw8", slope=s) for s in (0.1, 0.2)]
    for p, g in zip(ps, gait_batch("rw8", ps, nthread=1, warmup=WARMUP_S)):
        c = fixed_point(p)
        assert g.failure is None, g.failure
        assert g.step_period == pytest.approx(c.step_period, rel=0.01)
        assert g.step_length == pytest.approx(c.step_length, rel=0.01)
        assert g.speed == pytest.approx(c.speed, rel=0.01)


def test_rw8_mujoco_floquet_multiplier_is_the_closed_form_one():
    """MuJoCo's return map of rw8 (vcrw_mj.engine.floquet; its section the wheel's rate
    and centre velocity as a foot lands): the dominant multiplier within 0.05 of the
    closed form's (docs/rw8.md), as the validation rows claim; the centre velocity's
    two, which the impact removes, near zero."""
    from vcrw_mj.engine import floquet
    ps = [make_params("rw8", slope=s) for s in (0.1, 0.2)]
    for p, g in zip(ps, gait_batch("rw8", ps, nthread=1, warmup=WARMUP_S,
                                   multipliers=True)):
        assert g.failure is None and g.floquet_method == floquet.METHOD
        assert g.floquet_max == pytest.approx(fixed_point(p).floquet, abs=0.05)
        assert len(g.multipliers) == 3 and sorted(abs(m) for m in g.multipliers)[1] < 0.1


# -- tw4 ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tw4_cycle():
    from reference_solver.cycle import find_cycle
    p = make_params("tw4")
    return p, find_cycle("tw4", p)


def test_tw4_walks_at_its_default_with_a_stable_period_one_cycle(tw4_cycle):
    p, c = tw4_cycle
    assert c.converged and c.period == 1
    assert len(c.multipliers) == 17
    assert c.floquet_max < 1.0
    st = c.steps[0]
    assert st.flags == []
    # twelve free coordinates: the four centres are not pinned together
    centres = c.q.reshape(4, 3)[:, :2]
    assert np.ptp(centres[:, 1]) > 0.01


def test_tw4_cycle_dissipates_what_gravity_gives(tw4_cycle):
    """Over one step the impact's loss and the dampers' work add up to M g S sin(phi)."""
    p, c = tw4_cycle
    sys = build_system("tw4", p)
    r = walk_from_section(sys, p, c.z, 1, Options(sample_dt=1e-4), record=True)
    s = r.samples
    t_td = r.touchdowns[-1].t
    at = np.flatnonzero(s["t"] == t_td)
    q, qd = s["q"], s["qd"]
    impact = mechanical_energy(sys, q[at[0]], qd[at[0]]) - mechanical_energy(
        sys, q[at[-1]], qd[at[-1]])
    ln, f = spring_series(sys, q, qd)
    keep = np.concatenate([[True], np.diff(s["t"]) > 0])   # drop duplicate event times
    rate = np.gradient(ln[keep], s["t"][keep], axis=0)
    damped = np.trapezoid(np.sum(p.c * rate ** 2, axis=1), s["t"][keep])
    gravity = p.total_mass("tw4") * p.g * c.steps[0].S * math.sin(p.slope)
    assert impact > 0 and damped > 0
    assert impact + damped == pytest.approx(gravity, rel=2e-3)


def test_tw4_folds_when_its_springs_are_soft():
    run = ref.simulate("tw4", make_params("tw4", k=50.0), 5.0)
    assert run.failure is not None and run.failure.reason == "fold"
    assert "limb centres" in run.failure.detail


@pytest.mark.parametrize("terrain, values, reason", [
    ("rough:sigma=0.004,seed=1", {}, "rolled_back"),   # the rear foot 1A lands again
    (None, {"omega0": 0.3}, "stopped"),   # 2A's limb knocked back at its landing
])
def test_tw4_failures_have_the_same_name_in_both_engines(terrain, values, reason):
    """docs/model.md's failure table, read on the same walk by both engines: the foot
    behind the stance foot touching is ``rolled_back``; a wheel turning back in double
    support before its fore limb passed the vertical over the fore foot is ``stopped``,
    however much weight the rear foot still carries."""
    import vcrw_mj
    for engine in ("reference", "mujoco"):
        f = vcrw_mj.simulate("tw4", 1.0, engine=engine, slope=0.037, terrain=terrain,
                             keep_trajectory=False, **values).failure
        assert f is not None and (f.reason, f.step) == (reason, 0), (engine, f)


def test_tw4_mujoco_within_two_percent_of_the_exact_cycle(tw4_cycle):
    """T, S, V within 2 % and MuJoCo's |Floquet| max (its own return map, the free
    limbs' states in its section) within 0.05 of the exact cycle's."""
    p, c = tw4_cycle
    g = gait_batch("tw4", [p], nthread=1, warmup=WARMUP_S, multipliers=True)[0]
    assert g.floquet_max == pytest.approx(c.floquet_max, abs=0.05)
    assert g.failure is None, g.failure
    st = c.steps[0]
    assert g.step_period == pytest.approx(st.T, rel=0.02)
    assert g.step_length == pytest.approx(st.S, rel=0.02)
    assert g.speed == pytest.approx(st.V, rel=0.02)


# -- the MJCF files --------------------------------------------------------------------
ODD = Params(m=1.3, a=0.12, b=0.21, L=0.34, k=150.0, c=7.0, L0=0.08, g=9.7, mu=1.5,
             slope=0.05)


@pytest.mark.parametrize("model", ["rw8", "tw4"])
def test_mjcf_geometry_mass_and_mapping(model):
    m = vm.build(model, ODD)
    d = mujoco.MjData(m)
    lay = Layout.of(model, m)
    assert m.nq == {"rw8": 3, "tw4": 12}[model]
    assert sum(m.body_mass) == pytest.approx(4 * ODD.m, abs=1e-12)
    assert sum(m.body_inertia[:, 1]) == pytest.approx(4 * ODD.inertia, abs=1e-12)
    rng = np.random.default_rng(5)
    q, qd = G.default_start(model, ODD)
    if model == "tw4":
        q, qd = q + rng.normal(0, 0.1, 12), qd + rng.normal(0, 0.5, 12)
    else:
        q[2::3] += 0.4
    vm.set_paper_state(model, m, d, q, qd)
    np.testing.assert_allclose(lay.tips(d.sensordata), G.feet(q, ODD), atol=1e-12)
    np.testing.assert_allclose(lay.spring_lengths(d.sensordata), G.spring_lengths(q, ODD),
                               atol=1e-12)
    q2, qd2 = vm.paper_from_state(model, m, d)
    np.testing.assert_allclose(q2, q, atol=1e-14)
    np.testing.assert_allclose(qd2, qd, atol=1e-14)
    stiff = m.tendon_stiffness
    assert np.all(stiff == (0.0 if model == "rw8" else ODD.k))
