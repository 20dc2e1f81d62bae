"""Hardening: property-based tests over the parameter space (hypothesis).

1. Any valid parameter set gives, in both engines, either a gait with finite
   descriptors or a failure classified by one of records.FAILURE_REASONS: never an
   exception, a NaN, or a hang (each draw runs under an alarm, ALARM_S, armed only
   after the compiled code is loaded: ``warm``).
   Near Table I the answer is stricter: within 15 % of Table I on slopes 0.09-0.14
   with mu >= 2 every draw walks on a stable cycle (both engines); within a factor of
   about 2 a draw may fail only where the physics says so: ``stopped``/``rolled_back``
   below the band's lower edge (a steeper slope does not stop), ``slip`` where the
   no-slip walk needs more friction than mu (or where the no-slip lift-off has no
   consistent continuation, the documented dip limit), ``flight`` where a plain walk
   leaves the floor.
2. The exact reference conserves energy as the model says: over every step,
   Delta(kinetic + gravity + spring) = - (damper dissipation) - (impact losses),
   with the damper power sum c (dl/dt)^2 integrated from the recorded samples and
   each impact's loss 1/2 dqd^T M dqd (Kelvin's theorem for an inelastic impact
   against workless constraints), to ENERGY_RTOL of the energy turned over.

Budgets are modest (max_examples, deadlines) so the file fits CI on 2 cores.
"""
from __future__ import annotations

import math
import signal
from contextlib import contextmanager

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import energy_terms
from reference_solver import engine as ref
from reference_solver.dynamics import build_system, mechanical_energy
from reference_solver.hybrid import Options
from reference_solver.params import (
    MAX_STANDING_SLOPE,
    ParameterError,
    Params,
    make_params,
)
from reference_solver.records import FAILURE_REASONS
from vcrw_mj import engine as mj
#: Wall-clock limit for one draw [s]: far above the slowest draw seen (about 3 s).
ALARM_S = 60
#: Sample interval for the energy balance [s] (damper_integral: Simpson's rule): at most
#: ENERGY_SAMPLE_DT and an eighth of a limb's damping time m a^2 / (c b^2). A light limb
#: on strong dampers relaxes in tens of microseconds (m = 0.125 kg, a = 0.031 m,
#: c = 8 N s/m, b = 0.5 m: 61 us), where 1e-4 s left 1e-4 of the turnover to the
#: quadrature and an eighth of it 2e-6. Draws that would need less than
#: ENERGY_SAMPLE_MIN are not judged: a quadrature limit, not the model's.
ENERGY_SAMPLE_DT, ENERGY_SAMPLE_MIN = 1e-4, 4e-6
#: Relative tolerance of the energy balance per step, of the energy turned over
#: (dissipation + impact loss), plus ENERGY_ATOL of the walker's mechanical energy
#: (1 J added) for steps with almost none: the integrator's own drift at rtol 1e-10
#: (seen: 1.04e-9 J for a 2 kg walker at g = 6.5 m/s^2 without dampers or impacts).
#: Seen: about 1e-6 at Table I; up to 2e-5 for stiff, light draws with many impacts.
ENERGY_RTOL, ENERGY_ATOL = 1e-4, 1e-9

SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])


@contextmanager
def alarm(seconds: int):
    """Raise TimeoutError if the block runs longer than ``seconds`` (a hang)."""
    def on_alarm(signum, frame):
        raise TimeoutError(f"no answer within {seconds} s")
    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _frac(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def wide_params(draw) -> dict[str, float]:
    """Anywhere in the valid ranges a physical walker could have (SI units)."""
    L = draw(_frac(0.1, 0.6))
    return dict(m=draw(_frac(0.1, 10.0)), a=draw(_frac(0.02, 0.4)), L=L,
                b=draw(_frac(0.05, 1.0)) * L, k=draw(_frac(0.0, 2000.0)),
                c=draw(_frac(0.0, 60.0)), L0=draw(_frac(0.005, 0.5)),
                g=draw(_frac(0.5, 25.0)), mu=draw(_frac(0.0, 5.0)),
                omega0=draw(_frac(-5.0, 8.0)),
                theta1=draw(_frac(-0.9, 0.9)) * math.pi / 8,
                slope=draw(_frac(-0.95, 0.95)) * MAX_STANDING_SLOPE)


@st.composite
def near_table1(draw) -> dict[str, float]:
    """Within a factor of about 2 of Table I on a walking slope: mostly gaits."""
    d = Params()
    f = lambda lo, hi: draw(_frac(lo, hi))
    return dict(m=d.m * f(0.5, 2), a=d.a * f(0.6, 1.5), b=d.b * f(0.64, 1.2),
                k=d.k * f(0.5, 2), c=d.c * f(0.3, 2), L0=d.L0 * f(0.5, 1.5),
                mu=f(1.0, 5.0), omega0=f(0.8, 2.5), slope=f(0.06, 0.2))


@st.composite
def core_table1(draw) -> dict[str, float]:
    """Within 15 % of Table I inside the walking band, with ample friction: all 512
    corners of this box (both walkers, omega0 and slope at their ends, mu = 5) walk
    stably. Not below slope 0.10: the band's lower edge reaches 0.093 inside the box
    (a = b = 0.875, c = L0 = 1.125 of Table I); not below mu = 5: no-slip feet near
    lift-off need a friction ratio up to 3.8 at its corners."""
    d = Params()
    f = lambda: draw(_frac(0.85, 1.15))
    return dict(m=d.m * f(), a=d.a * f(), b=d.b * f(), k=d.k * f(), c=d.c * f(),
                L0=d.L0 * f(), mu=draw(_frac(5.0, 10.0)), omega0=draw(_frac(1.2, 1.8)),
                slope=draw(_frac(0.10, 0.14)))


@pytest.fixture(scope="module", autouse=True)
def warm():
    """Load (or compile, 20-60 s cold) the engines' code before any alarm is armed."""
    for model in ("vcrw1", "vcrw3"):
        ref.gait(model, make_params(model), "cycle")
    mj.gait_batch("vcrw1", [make_params("vcrw1")], nthread=1, warmup=1.0, nsteps=1)
    mj.simulate("vcrw3", make_params("vcrw3"), 0.1)


def _check_gait(res) -> None:
    """The gait or failure contract of one GaitResult."""
    if res.failure is not None:
        assert res.failure.reason in FAILURE_REASONS, res.failure
        assert res.steps == []
        return
    assert res.steps, "walking but no steps"
    for s in res.steps:
        assert s.T > 0 and math.isfinite(s.T) and math.isfinite(s.S), s
        assert math.isfinite(s.dls_fraction) and 0 <= s.dls_fraction <= 1, s
        assert math.isfinite(s.peak_normal_force) and math.isfinite(s.peak_friction_ratio)
    assert math.isfinite(res.speed)
    if res.multipliers is not None:
        assert all(math.isfinite(abs(m)) for m in res.multipliers)


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
@settings(max_examples=60, **SETTINGS)
@given(values=wide_params())
def test_reference_gait_or_classified_failure(model, values):
    p = make_params(model, **values)
    with alarm(ALARM_S):
        res = ref.gait(model, p, "cycle")
    _check_gait(res)


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
@settings(max_examples=40, **SETTINGS)
@given(values=core_table1())
def test_reference_walks_near_table_i(model, values):
    p = make_params(model, **values)
    with alarm(ALARM_S):
        res = ref.gait(model, p, "cycle")
    assert res.failure is None, (res.failure, values)
    _check_gait(res)
    assert res.period == 1 and res.floquet_max < 1, (res.floquet_max, values)


#: Slopes tried above a draw that stopped: the band's lower edge lies below one of
#: them if a steeper slope does not stop [rad].
STEEPER = (0.04, 0.08, 0.14)
#: Friction coefficient standing for "no slip" when a slip is checked.
AMPLE_MU = 1e3


def _stop_is_below_the_band(model, p) -> bool:
    for ds in STEEPER:
        g = ref.gait(model, p.with_values(slope=min(p.slope + ds, 0.25)), "cycle")
        if g.failure is None or g.failure.reason not in ("stopped", "rolled_back"):
            return True
    return False


def _slip_needs_more_friction(model, p, failure) -> bool:
    """The walk without slipping (mu = AMPLE_MU) needs a ratio above mu: in its steady
    gait, or in the steps from the default start (the slip may be the start's)."""
    if "sank" in failure.detail:     # the no-slip lift-off's documented dip limit
        return True
    ample = p.with_values(mu=AMPLE_MU)
    g = ref.gait(model, ample, "cycle")
    if g.failure is None and max(s.peak_friction_ratio for s in g.steps) > p.mu:
        return True
    run = ref.simulate(model, ample, 10.0)
    return any(s.peak_friction_ratio > p.mu for s in run.steps)


def _flight_is_flown(model, p) -> bool:
    """A plain walk from the default start leaves the floor: a step flagged
    ``flight``, or a walk that ends in one."""
    run = ref.simulate(model, p, 10.0)
    return (any("flight" in s.flags for s in run.steps)
            or (run.failure is not None and run.failure.reason == "flight"))


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
@settings(max_examples=50, **SETTINGS)
@given(values=near_table1())
def test_reference_near_table_i_fails_only_where_the_physics_says_so(model, values):
    p = make_params(model, **values)
    with alarm(ALARM_S):
        res = ref.gait(model, p, "cycle")
        _check_gait(res)
        f = res.failure
        if f is None:
            return
        assert f.reason in ("stopped", "rolled_back", "slip", "flight"), (f, values)
        if f.reason == "slip":
            assert _slip_needs_more_friction(model, p, f), (f, values)
        elif f.reason == "flight":
            assert _flight_is_flown(model, p), (f, values)
        else:
            assert _stop_is_below_the_band(model, p), (f, values)


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
@settings(max_examples=15, **SETTINGS)
@given(values=core_table1())
def test_mujoco_walks_near_table_i(model, values):
    p = make_params(model, **values)
    with alarm(ALARM_S):
        res = mj.gait_batch(model, [p], nthread=1, warmup=4.0, nsteps=3)[0]
    assert res.failure is None, (res.failure, values)
    _check_gait(res)


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
@settings(max_examples=25, **SETTINGS)
@given(values=st.one_of(near_table1(), wide_params()))
def test_mujoco_gait_or_classified_failure(model, values):
    """MuJoCo's gait after a short warm-up (4 s, 3 steps: the contract, not the paper's
    100 s average), and the samples of a 3 s walk: finite up to any failure."""
    p = make_params(model, **values)
    with alarm(ALARM_S):
        res = mj.gait_batch(model, [p], nthread=1, warmup=4.0, nsteps=3)[0]
        run = mj.simulate(model, p, 3.0)
    _check_gait(res)
    if run.failure is not None:
        assert run.failure.reason in FAILURE_REASONS
    tr = run.trajectory
    if run.failure is None or run.failure.reason != "numerical":
        for name in ("q", "qd", "foot_force", "spring_length", "spring_force"):
            assert np.isfinite(getattr(tr, name)).all(), name
    for s in run.steps:
        assert s.T > 0 and math.isfinite(s.S)


#: Corners of the valid ranges: no springs, no dampers, no friction, at rest, rolling
#: backwards, uphill, level, b = L, very stiff, steepest standing slope.
CORNERS = {"no_springs": dict(k=0.0), "no_dampers": dict(c=0.0), "frictionless": dict(mu=0.0),
           "at_rest": dict(omega0=0.0), "backwards": dict(omega0=-2.0),
           "uphill": dict(slope=-0.1), "level": dict(slope=0.0), "b_equals_L": dict(b=0.3),
           "stiff": dict(k=2e4, c=0.0), "steep": dict(slope=0.99 * MAX_STANDING_SLOPE),
           "fast": dict(omega0=10.0), "heavy_light": dict(m=100.0, a=0.01)}


@pytest.mark.parametrize("corner", CORNERS)
@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_corners_in_both_engines(model, corner):
    p = make_params(model, **CORNERS[corner])
    with alarm(ALARM_S):
        _check_gait(ref.gait(model, p, "cycle"))
        _check_gait(mj.gait_batch(model, [p], nthread=1, warmup=4.0, nsteps=3)[0])


#: Extreme values inside the ranges, many decades away from Table I.
EXTREMES = {"huge_mass": dict(m=1e300), "huge_k": dict(k=1e300), "huge_c": dict(c=1e300),
            "no_gravity": dict(g=1e-300), "huge_gravity": dict(g=1e300),
            "tiny_inertia": dict(a=1e-300), "tiny_mass": dict(m=1e-300),
            "long_limbs": dict(L=1e6), "long_springs": dict(L0=1e6),
            "huge_friction": dict(mu=1e300)}


@pytest.mark.parametrize("extreme", EXTREMES)
@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_extremes_are_classified(model, extreme):
    """The reference classifies every extreme; MuJoCo either classifies it or refuses
    to build the model (a ParameterError: bad input, exit 2 on the command line)."""
    p = make_params(model, **EXTREMES[extreme])
    with alarm(ALARM_S):
        _check_gait(ref.gait(model, p, "cycle"))
        try:
            res = mj.gait_batch(model, [p], nthread=1, warmup=4.0, nsteps=3)[0]
        except ParameterError as e:
            assert "MuJoCo cannot build" in str(e)
        else:
            _check_gait(res)


@pytest.mark.parametrize("model", ["vcrw3"])
@settings(max_examples=6, **SETTINGS)
@given(theta5d=_frac(0.2, 0.9), KP=_frac(30.0, 300.0), d5=_frac(0.05, 0.3),
       slope=_frac(-0.05, 0.05))
def test_vcrw3_gait_or_classified_failure(model, theta5d, KP, d5, slope):
    """The activated walker in both engines (reference cycle; MuJoCo 3 s walk)."""
    p = make_params(model, theta5d=theta5d, KP=KP, KD=2 * math.sqrt(KP), d5=d5,
                    slope=slope)
    with alarm(ALARM_S):
        _check_gait(ref.gait(model, p, "cycle"))
        run = mj.simulate(model, p, 3.0)
    if run.failure is not None:
        assert run.failure.reason in FAILURE_REASONS


# -- energy balance of the exact model -------------------------------------------------
def energy_sample_dt(p: Params) -> float:
    """The energy balance's sample interval for p [s] (ENERGY_SAMPLE_DT)."""
    if p.c <= 0.0:
        return ENERGY_SAMPLE_DT
    return min(ENERGY_SAMPLE_DT, p.m * p.a ** 2 / (p.c * p.b ** 2) / 8)


def energy_balance(model: str, p: Params, duration: float):
    """(run, per completed step, whole walk up to its end or failure): each a
    (residual, turnover, impact loss) [J] of the energy balance; and the largest
    |mechanical energy| along the walk [J], the scale of its absolute tolerance."""
    run = ref.simulate(model, p, duration, opts=Options(sample_dt=energy_sample_dt(p)))
    tr = run.trajectory
    sys = build_system(model, p)
    E, diss, loss = energy_terms.terms(sys, p, tr.t, tr.q, tr.qd, [e.t for e in tr.events])
    for i in (0, len(tr.t) // 2, len(tr.t) - 1):      # the same as the reference's own
        assert abs(E[i] - mechanical_energy(sys, tr.q[i], tr.qd[i])) <= 1e-12 * (1 + abs(E[i]))
    out = []
    for s in run.steps:
        # just after the impact that starts the step, and the one that ends it
        # (t0 + T may miss the event's time by a rounding error: 1 ns is far below dt)
        i0 = int(np.searchsorted(tr.t, s.t0 + 1e-9, side="right")) - 1
        i1 = int(np.searchsorted(tr.t, s.t0 + s.T + 1e-9, side="right")) - 1
        assert np.isfinite(diss[i0]) and np.isfinite(diss[i1]), "step ends off an event"
        turnover = (diss[i1] - diss[i0]) + (loss[i1] - loss[i0])
        resid = (E[i1] - E[i0]) + turnover
        out.append((resid, turnover, loss[i1] - loss[i0]))
    whole = ((E[-1] - E[0]) + diss[-1] + loss[-1], diss[-1] + loss[-1], loss[-1])
    return run, out, whole, float(np.max(np.abs(E)))


def test_energy_balance_at_table_i():
    """The balance itself, and that both terms matter at Table I (so the check bites)."""
    for model in ("vcrw1", "vcrw2"):
        _, steps, _, scale = energy_balance(model, make_params(model), 2.0)
        assert len(steps) >= 3
        for resid, turnover, impact in steps:
            assert abs(resid) <= ENERGY_RTOL * turnover + ENERGY_ATOL * (1 + scale), \
                (resid, turnover)
            assert 0.05 * turnover < impact < 0.95 * turnover


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
@settings(max_examples=30, **SETTINGS)
@given(values=st.one_of(near_table1(), wide_params()))
def test_energy_balance_over_every_step(model, values):
    p = make_params(model, **values)
    assume(energy_sample_dt(p) >= ENERGY_SAMPLE_MIN)
    with alarm(ALARM_S):
        run, steps, whole, scale = energy_balance(model, p, 1.5)
    # also failing walks, up to their failure; not up to a spring collapse: as a
    # length nears zero its rate dl/dt swings fast and the damper integral converges
    # only slowly with the sample interval (a quadrature limit, not the model's)
    if run.failure is None or run.failure.reason not in ("numerical", "spring_collapse"):
        steps.append(whole)
    for resid, turnover, impact in steps:
        assert impact >= 0.0
        assert abs(resid) <= ENERGY_RTOL * turnover + ENERGY_ATOL * (1 + scale), \
            (resid, turnover, p)
