"""Gait events from contact forces (vcrw_mj.engine.events) on synthetic signals whose answer
is known: chatter is ignored, lift-offs are debounced and dated, failures are named."""
from types import SimpleNamespace

import numpy as np
import pytest

from reference_solver.params import Params
from reference_solver.records import FRICTION_RATIO_MIN_WEIGHT_SHARE, friction_ratio_min_force
from vcrw_mj.engine import events as E
DT = 5e-4
P = Params()
W = 40.0       # a normal force well above every threshold [N]


def blank(duration):
    """Samples standing on 1A: every other tip high in the air, wheel turning."""
    t = np.arange(0.0, duration, DT)
    n = len(t)
    tips = np.zeros((n, 8, 2))
    tips[:, :, 1] = 0.2
    tips[:, 0, :] = 0.0
    tips[:, :, 0] += np.arange(8) * 0.2
    force = np.zeros((n, 8, 2))
    force[:, 0, 1] = W
    return SimpleNamespace(t=t, tips=tips, force=force, finite=np.ones(n, bool),
                           limb_rates=np.full((n, 4), 1.5), spring_length=np.full((n, 8), 0.19))


def land(b, k, t_on, t_off=None, x=None):
    """Foot k touches at t_on (tip at z = 0 from then) and leaves at t_off (rising)."""
    on = b.t >= t_on - 1e-12
    if t_off is not None:
        on &= b.t < t_off - 1e-12
        after = b.t >= t_off - 1e-12
        b.tips[after, k, 1] = 0.01 * (b.t[after] - t_off) / 0.01
    b.tips[on, k, 1] = 0.0
    before = b.t < t_on - 1e-12
    b.tips[before, k, 1] = np.maximum(1e-4 * (t_on - b.t[before]) / DT, 0)
    b.force[:, k, 1] = np.where(on, W, 0.0)
    if x is not None:
        b.tips[:, k, 0] = x


def split(b, parts):
    idx = np.array_split(np.arange(len(b.t)), parts)
    return [SimpleNamespace(**{f: v[i] if isinstance(v, np.ndarray) else v
                               for f, v in vars(b).items()}) for i in idx]


def walk(b, parts=1, model="vcrw2"):
    tr = E.Tracker(P, model=model)
    for piece in split(b, parts):
        if tr.feed(piece):
            break
    return tr


def two_steps():
    b = blank(1.2)
    land(b, 0, 0.0, 0.36, x=0.0)
    land(b, 1, 0.30, 0.75, x=0.23)
    land(b, 2, 0.70, None, x=0.46)
    return b


def test_steps_period_length_and_double_support():
    tr = walk(two_steps())
    assert tr.failure is None
    assert len(tr.steps) == 1          # 2A..3A closed; 3A's step is still open
    s = tr.steps[0]
    assert s.stance == "2A"
    assert s.T == pytest.approx(0.40, abs=DT)
    assert s.S == pytest.approx(0.23, abs=1e-12)
    assert s.dls_fraction == pytest.approx(0.06 / 0.40, abs=2 * DT / 0.4)
    assert s.peak_normal_force == pytest.approx(W)
    assert s.flags == []


def test_touchdown_time_is_interpolated_between_samples():
    b = blank(0.6)
    land(b, 1, 0.30, None)
    # the tip crosses zero a quarter step before the first sample with force
    i = int(np.argmax(b.t >= 0.30 - 1e-12))
    b.tips[i - 1, 1, 1] = 1e-6
    b.tips[i, 1, 1] = -3e-6
    tr = walk(b)
    td = [e for e in tr.events if e.kind == "touchdown"]
    assert td[0].t == pytest.approx(b.t[i - 1] + 0.25 * DT, abs=1e-12)


def test_chatter_is_not_a_liftoff_and_the_liftoff_is_dated():
    b = two_steps()
    # 1A flickers: zero for 10 ms at a time (< LIFTOFF_HOLD_S), tip micrometres up
    for start in (0.31, 0.325, 0.34):
        gap = (b.t >= start) & (b.t < start + 0.010)
        b.force[gap, 0, 1] = 0.0
        b.tips[gap, 0, 1] = 2e-6
    tr = walk(b)
    lifts = [e for e in tr.events if e.kind == "liftoff" and e.spoke == "1A"]
    assert len(lifts) == 1
    assert lifts[0].t == pytest.approx(0.36, abs=DT)
    assert tr.steps[0].dls_fraction == pytest.approx(0.06 / 0.40, abs=2 * DT / 0.4)


@pytest.mark.parametrize("parts", [1, 3, 7, 50])
def test_blocks_of_any_length_give_the_same_answer(parts):
    b = two_steps()
    for start in (0.32, 0.335):
        gap = (b.t >= start) & (b.t < start + 0.010)
        b.force[gap, 0, 1] = 0.0
    whole, pieces = walk(b), walk(b, parts)
    assert [s.to_json() for s in pieces.steps] == [s.to_json() for s in whole.steps]
    assert [(e.t, e.kind, e.spoke) for e in pieces.events] == \
        [(e.t, e.kind, e.spoke) for e in whole.events]


@pytest.mark.parametrize("parts", [1, 4])
def test_slide_is_measured_within_the_stance(parts):
    """A foot's slide runs from its touchdown to its lift-off, not to where it is loaded
    again a turn later in the same block (steep slopes walk a turn in under a second:
    MuJoCo's steps reported 1.87 m, one turn, where the feet slid 0.2 mm)."""
    T, S, landings = 0.1, 0.23, 9             # 1A stands at the start and lands again
    b = blank(landings * T)
    b.tips[:, 0, 1] = 0.2
    b.force[:, 0, 1] = 0.0
    for j in range(landings):                  # 20 ms of double support
        k, on = j % 8, (b.t >= j * T - 0.02 - 1e-12) & (b.t < (j + 1) * T - 1e-12)
        b.tips[on, k, 1] = 0.0
        b.tips[on, k, 0] = j * S
        b.force[on, k, 1] = W
    first = b.t < T - 1e-12
    b.tips[first, 0, 0] = 1e-3 * b.t[first] / T          # 1A slides 1 mm in its stance
    tr = walk(b, parts)
    assert tr.failure is None and len(tr.steps) == landings - 2
    assert tr.steps[0].slide_distance == pytest.approx(1e-3, rel=0.01)
    assert [s.slide_distance for s in tr.steps[1:]] == [0.0] * (landings - 3)


def test_wrong_tip():
    b = blank(0.6)
    land(b, 2, 0.30, None)          # 3A lands while 2A is the next in the ring
    tr = walk(b)
    assert tr.failure.reason == "wrong_tip"
    assert tr.failure.t == pytest.approx(0.30, abs=DT)
    assert "3A" in tr.failure.detail


@pytest.mark.parametrize("case, steps", [("single support", 0), ("flight", 0),
                                         ("fore lifted", 1)])
def test_the_foot_behind_the_stance_foot_touching_is_rolled_back(case, steps):
    """The foot behind the foremost foot down landing is the wheel turning back:
    ``rolled_back`` as in the exact solver (hybrid.touchdown) and docs/model.md, on 2A
    alone, after a short flight (2A up as well: behind the last foot to land in turn),
    and on 2A after the next foot 3A landed and lifted again (fore_lift)."""
    b = blank(0.8)
    land(b, 0, 0.0, 0.36, x=0.0)
    land(b, 1, 0.30, 0.45 if case == "flight" else None, x=0.23)
    if case == "fore lifted":
        land(b, 2, 0.42, 0.47, x=0.46)
    again = b.t >= 0.5 - 1e-12           # 1A, up since 0.36 s, comes down again
    b.tips[again, 0, 1] = 0.0
    b.force[again, 0, 1] = W
    f = walk(b, model="tw4").failure
    assert (f.reason, f.step) == ("rolled_back", steps)
    assert f.t == pytest.approx(0.5, abs=DT)
    assert "1A behind the stance foot 2A" in f.detail


def test_a_turn_back_just_after_a_landing_is_judged_on_the_fore_foot():
    """The wheel turns back in double support while the rear foot 1A still carries most
    of the weight and its limb is past the vertical over 1A, the new fore foot 2A's limb
    not past 2A: ``stopped``, the wheel did not get over the foot it must pass next (the
    exact solver's lead limb), not ``rolled_back``."""
    b = blank(1.0)
    land(b, 1, 0.30, None, x=0.23)
    b.force[b.t >= 0.30, 1, 1] = 0.1 * W
    # 1A's limb (other tip 1B at x = 0.8) leans ahead of 1A at x = 0; 2A's (2B at
    # x = 0.1) behind 2A at x = 0.23
    b.tips[:, 5, :] = [0.1, 0.4]
    b.limb_rates[b.t >= 0.32] = -0.5
    f = walk(b).failure
    assert (f.reason, f.step) == ("stopped", 0)
    assert "foot 2A" in f.detail


def test_slip_beyond_the_stated_distance():
    b = blank(0.6)
    b.tips[:, 0, 0] = np.where(b.t > 0.2, (b.t - 0.2) * 0.1, 0.0)   # 0.1 m/s slide
    tr = walk(b)
    assert tr.failure.reason == "slip"
    assert tr.failure.t == pytest.approx(0.2 + E.SLIP_DISTANCE_M / 0.1, abs=2 * DT)


def test_flight_limit_is_the_references():
    from reference_solver.hybrid import FLIGHT_MAX
    assert E.FLIGHT_MAX_S == FLIGHT_MAX


def test_short_flight_is_flagged_long_flight_fails():
    b = two_steps()
    b.force[(b.t >= 0.25), 0, 1] = 0.0           # 1A leaves early: 20 ms of flight ...
    b.tips[(b.t >= 0.25), 0, 1] = 0.01
    land(b, 1, 0.27, 0.75, x=0.23)
    tr = walk(b)
    assert tr.failure is None
    assert "flight" in tr.steps[0].flags or "flight" in tr.step_flags
    b = blank(0.6)
    b.force[(b.t >= 0.2), 0, 1] = 0.0            # ... and one that never lands
    b.tips[(b.t >= 0.2), 0, 1] = 0.01
    tr = walk(b)
    assert tr.failure.reason == "flight"
    assert tr.failure.t == pytest.approx(0.2 + E.FLIGHT_MAX_S, abs=2 * DT)


def test_rolling_back_stopping_and_numerical_trouble():
    b = blank(1.0)
    b.limb_rates[b.t >= 0.4] = -0.5
    assert walk(b).failure.reason == "rolled_back"
    b = blank(1.0)
    b.limb_rates[b.t >= 0.2] = 0.0
    f = walk(b).failure
    assert f.reason == "stopped" and f.t == pytest.approx(0.2 + E.STOP_HOLD_S, abs=2 * DT)
    b = blank(1.0)
    b.finite[b.t >= 0.3] = False
    assert walk(b).failure.reason == "numerical"
    b = blank(1.0)
    b.spring_length[b.t >= 0.3, 3] = 0.0
    assert walk(b).failure.reason == "spring_collapse"


def test_friction_ratio_ignores_an_unloading_foot():
    b = two_steps()
    b.force[:, 0, 0] = 0.5 * W                    # ratio 0.5 while loaded
    tail = (b.t > 0.355) & (b.t < 0.36)
    b.force[tail, 0, 1] = 0.5 * friction_ratio_min_force(P, "vcrw2")   # ratio huge
    tr = walk(b)
    assert tr.steps[0].peak_friction_ratio == pytest.approx(0.5)


def test_friction_ratio_counts_from_the_same_force_as_the_reference():
    """One definition in both engines: 10 % of the whole walker's weight, VCRW3's upper
    body included (a foot at 0.45 m g counts for VCRW2's 4 m, not VCRW3's 5 m)."""
    assert FRICTION_RATIO_MIN_WEIGHT_SHARE == 0.10
    assert E.Tracker(P).ratio_min_force == pytest.approx(0.1 * 4 * P.m * P.g, rel=1e-15)
    assert E.Tracker(P, model="vcrw3").ratio_min_force == pytest.approx(
        0.1 * (4 * P.m + P.m5) * P.g, rel=1e-15)
    for model, counted in (("vcrw2", True), ("vcrw3", False)):
        b = two_steps()
        b.force[:, 0, 0] = 0.5 * W
        tail = (b.t > 0.355) & (b.t < 0.36)
        b.force[tail, 0, 1] = 0.45 * P.m * P.g          # between 0.4 m g and 0.5 m g
        b.force[tail, 0, 0] = 0.45 * P.m * P.g * 3.0     # ratio 3 there
        tr = walk(b, model=model)
        assert tr.steps[0].peak_friction_ratio == pytest.approx(3.0 if counted else 0.5)


def test_a_mujoco_warning_ends_the_walk():
    b = blank(0.5)
    b.warnings = ("mjWARN_BADQACC",)
    f = walk(b).failure
    assert f.reason == "numerical" and "mjWARN_BADQACC" in f.detail
