"""Event-aware stepping (vcrw_mj.engine.stepper): the compiled loop is MuJoCo's own
mj_step, sample for sample, and its step sizes follow the contact events."""
import threading

import mujoco
import numpy as np
import pytest
from mujoco import rollout as mj_rollout

from reference_solver.params import make_params
from reference_solver.terrain import FLAT, RoughSpec, ground
from vcrw_mj.engine import model as vm
from vcrw_mj.engine import stepper
from vcrw_mj.engine.contact import CONTACT_V2, DEFAULT
from vcrw_mj.engine.events import CONTACT_FORCE_EPS
from vcrw_mj.engine.names import Layout
from vcrw_mj.engine.rollout import STATE_SPEC, initial_state
from vcrw_mj.engine.runs import start_on
from vcrw_mj.engine.stepper import Ladder, Uniform, advance

MODEL = "vcrw2"


def _walk(c, duration, floor=FLAT, predict_on=None):
    """``predict_on``: the ground the stepper predicts events on (default ``floor``)."""
    p = make_params(MODEL)
    m = vm.build(MODEL, p, c, floor)
    lad = Ladder(m, c, floor if predict_on is None else predict_on)
    s0 = initial_state(MODEL, m, *start_on(MODEL, p, floor))
    mujoco.mj_setState(m, lad.data, s0, STATE_SPEC)
    rows = int(duration / c.timestep) + 2
    out, sens = np.empty((rows, 1 + m.nq + m.nv)), np.empty((rows, m.nsensordata))
    n = advance(lad, Layout.of(MODEL, m), duration, out, sens)
    return m, s0, lad, out[:n], sens[:n]


def test_uniform_stepping_is_mujocos_rollout_bit_for_bit():
    """One rung: the samples are exactly those of mujoco.rollout (state before each
    step, the sensors computed at it), and MuJoCo's clock is the samples' time."""
    m, s0, lad, out, sens = _walk(CONTACT_V2, 1.0)
    state, sensor = mj_rollout.rollout(m, mujoco.MjData(m), s0, nstep=len(out))
    np.testing.assert_array_equal(out[1:], state[0, :-1])
    np.testing.assert_array_equal(sens, sensor[0])
    assert lad.data.time == state[0, -1, 0]


def _stepped(floor=FLAT, predict_on=None, duration=3.0):
    m, _, lad, out, sens = _walk(DEFAULT, duration, floor, predict_on)
    lay = Layout.of(MODEL, m)
    dt = np.diff(np.r_[out[:, 0], lad.data.time])
    return out, dt, lay.foot_forces(sens)[:, :, 1]


@pytest.fixture(scope="module")
def adaptive():
    return _stepped()


def _landing_steps(out, dt, fn):
    """The step sizes [s] that took each foot landing (its force rising from zero after
    10 ms without any, unlike the flickers of a loaded foot)."""
    t = out[:, 0]
    loaded = fn > CONTACT_FORCE_EPS
    rises = np.argwhere(loaded[1:] & ~loaded[:-1]) + [1, 0]
    return np.array([dt[i - 1] for i, k in rises
                     if not loaded[np.searchsorted(t, t[i] - 0.01):i, k].any()])


def test_steps_are_rungs_of_the_ladder_and_grow_one_rung_at_a_time(adaptive):
    _, dt, _ = adaptive
    rung = np.log2(dt / DEFAULT.timestep)
    np.testing.assert_allclose(rung, np.round(rung), atol=1e-9)
    rung = np.round(rung)
    assert rung.min() == 0 and rung.max() == len(DEFAULT.timesteps) - 1
    assert np.diff(rung).max() <= 1


def test_every_touchdown_is_taken_at_the_finest_step(adaptive):
    """A foot landing (its force rising from zero after 10 ms without any, unlike the
    flickers of a loaded foot) does so in a step of the finest size: the touchdown and
    its soft impact are resolved at ``timestep``."""
    steps = _landing_steps(*adaptive)
    assert len(steps) >= 6
    np.testing.assert_allclose(steps, DEFAULT.timestep, rtol=1e-9)


def test_on_rough_ground_touchdowns_are_predicted_above_the_profile():
    """On uneven ground a tip reaches the floor at the profile's height under it, not
    at z = 0: every landing is still taken at the finest step. Predicting on the flat
    floor instead, on the same ground, lets some landing on a rise (which comes sooner
    than z = 0) be taken at a coarser step; that is what the terrain-aware
    prediction prevents."""
    p = make_params(MODEL)
    floor = ground(RoughSpec(0.003, 0.1, 0), p.L, duration=3.0)
    steps = _landing_steps(*_stepped(floor))
    assert len(steps) >= 6
    np.testing.assert_allclose(steps, DEFAULT.timestep, rtol=1e-9)
    blind = _landing_steps(*_stepped(floor, predict_on=FLAT))
    assert blind.max() > 1.5 * DEFAULT.timestep


def test_single_support_runs_at_the_coarsest_step(adaptive):
    """Most of the simulated time is in single support, at ``timestep_max``."""
    _, dt, fn = adaptive
    share = dt[np.isclose(dt, DEFAULT.timestep_max)].sum() / dt.sum()
    assert share > 0.8


def test_uniform_recording_is_a_python_mj_step_loop_bit_for_bit():
    """stepper.Uniform (the Gymnasium environment's frame_skip steps): the same rows as
    mj_getState / mj_step / sensordata in Python, over blocks, the clock included."""
    p = make_params(MODEL)
    m = vm.build(MODEL, p, CONTACT_V2)
    s0 = initial_state(MODEL, m, *start_on(MODEL, p, FLAT))
    d_ref, d = mujoco.MjData(m), mujoco.MjData(m)
    for x in (d_ref, d):
        mujoco.mj_setState(m, x, s0, STATE_SPEC)
    uni = Uniform(m, d, Layout.of(MODEL, m))
    for block in (1, 7, 40, 40):
        out, sens = np.empty((block, 1 + m.nq + m.nv)), np.empty((block, m.nsensordata))
        uni.record(out, sens)
        for k in range(block):
            row = np.empty(1 + m.nq + m.nv)
            mujoco.mj_getState(m, d_ref, row, STATE_SPEC)
            mujoco.mj_step(m, d_ref)
            np.testing.assert_array_equal(out[k], row)
            np.testing.assert_array_equal(sens[k], d_ref.sensordata)
        assert d.time == d_ref.time
        np.testing.assert_array_equal(d.qvel, d_ref.qvel)


def _step_timer(d) -> tuple[int, float]:
    tm = d.timer[mujoco.mjtTimer.mjTIMER_STEP]
    return int(tm.number), float(tm.duration)


def test_the_loop_steps_with_mujocos_timers_off_and_switches_them_back_on():
    """The compiled loop's steps are counted by MuJoCo's step timer but not timed (no
    clock read: the cost stepper.untimed takes off), and the clock is back for steps
    after it. The bit-for-bit tests above compare the loop with timed steps."""
    clock = stepper._timer_callback().value
    assert clock, "MuJoCo's bindings install a clock in every process"
    _, _, lad, out, _ = _walk(CONTACT_V2, 0.2)
    assert _step_timer(lad.data) == (len(out), 0.0)
    assert stepper._timer_callback().value == clock
    mujoco.mj_step(lad.models[0], lad.data)
    assert _step_timer(lad.data)[1] > 0.0


def test_loops_on_several_threads_leave_the_clock_on_only_after_the_last():
    clock = stepper._timer_callback().value
    inside, leave = threading.Barrier(3), [threading.Event(), threading.Event()]

    def loop(k):
        with stepper.untimed():
            inside.wait()
            leave[k].wait()

    threads = [threading.Thread(target=loop, args=(k,)) for k in range(2)]
    for th in threads:
        th.start()
    inside.wait()                               # both inside
    assert stepper._timer_callback().value is None
    leave[0].set()
    threads[0].join()
    assert stepper._timer_callback().value is None   # the other is still stepping
    leave[1].set()
    threads[1].join()
    assert stepper._timer_callback().value == clock
