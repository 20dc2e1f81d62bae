"""Event-aware stepping: MuJoCo's mj_step in a compiled loop, with the timestep chosen
anew before every step (ContactSettings, "Event-aware stepping").

The walkers' dynamics are smooth except at contact events, so a fine step is needed
only around touchdowns and lift-offs. MuJoCo lets the timestep change between steps,
but its batched rollouts fix it per model and cannot stop on a condition, and a Python
loop around mj_step would cost as much as the step. So the loop is compiled (numba,
like the reference solver) and calls MuJoCo's C library directly: each run keeps one
MjData and a ladder of MjModel copies that differ only in opt.timestep (timestep * 2^j),
and every step picks its rung from the contact sensors of the last two samples:

* a tip that is off the floor and coming down limits the step to ``event_fraction`` of
  its predicted time to reach the floor (on uneven ground, its height above the
  profile under it, reference_solver.terrain.height_slope: the height field follows
  the profile to micrometres, vcrw_mj.engine.heightfield);
* in double support, a loaded foot whose normal force is falling limits it to the same
  fraction of its predicted time to reach zero (the rear foot's lift-off; on uneven
  ground the force normal to the profile's surface there);
* for ``event_hold`` after any foot's contact starts or ends, the step is the finest;
* the step grows by at most one rung (a factor 2) per step, and shrinks where it
  would pass the end of the chunk, so that a run ends on the time asked for.

The predictions use sensors one step old (mj_step computes them at the state it
starts from), which the fraction and the one-rung growth absorb. With a single rung
the loop is plain uniform stepping, sample for sample what mujoco.rollout returns.

The loop runs with MuJoCo's profiling timers off (``untimed``): MuJoCo's Python
bindings install a clock for ``MjData.timer`` in every process, read at the start and
the end of each part of every force evaluation, which costs 11-16 % of an RK4 step
(docs/contact_settings.md). The timers only measure; nothing in a step reads them.
"""
from __future__ import annotations

import contextlib
import copy
import ctypes
import glob
import os
import threading
from functools import lru_cache

import mujoco
import numpy as np
from llvmlite import ir
from numba import njit
from numba.core import types as nbtypes
from numba.extending import intrinsic

from reference_solver.terrain import FLAT, Profile, height_slope

from .contact import ContactSettings
from .events import CONTACT_FORCE_EPS
from .names import Layout

#: Slack in the comparisons of times, as a share of the finest step [-].
_SLACK = 1e-9


@intrinsic
def _call(typingctx, address, m, d):
    """Call the C function ``void f(const mjModel*, mjData*)`` at ``address``, the
    pointers as integers of the same width. The address comes in at run time (the
    compiled loop stays cacheable), as a plain integer: numba's first-class function
    objects cost some twenty thousand instructions of Python to unbox at every call."""
    sig = nbtypes.void(nbtypes.intp, nbtypes.intp, nbtypes.intp)

    def codegen(context, builder, signature, args):
        word = context.get_value_type(nbtypes.intp)
        fn = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [word, word]).as_pointer())
        builder.call(fn, args[1:])
        return context.get_dummy_value()
    return sig, codegen


@lru_cache(maxsize=None)
def _library() -> ctypes.CDLL:
    """The MuJoCo library the Python bindings loaded (same file, so the same copy)."""
    folder = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(folder, "libmujoco.so*"))
                   + glob.glob(os.path.join(folder, "libmujoco*.dylib"))
                   + glob.glob(os.path.join(folder, "mujoco.dll")))
    if not found:
        raise RuntimeError(f"MuJoCo's C library not found in {folder}")
    return ctypes.CDLL(found[0])


@lru_cache(maxsize=None)
def _mj_step() -> int:
    """The address of mj_step(const mjModel*, mjData*) in that library."""
    return ctypes.cast(_library().mj_step, ctypes.c_void_p).value


@lru_cache(maxsize=None)
def _timer_callback() -> ctypes.c_void_p:
    """MuJoCo's global timer callback, mjcb_time (NULL: the timers are off)."""
    return ctypes.c_void_p.in_dll(_library(), "mjcb_time")


_UNTIMED_LOCK = threading.Lock()
_untimed_loops = 0                    # loops now running untimed, on all threads
_saved_callback: int | None = None    # the callback to put back after the last


@contextlib.contextmanager
def untimed():
    """Run a block with MuJoCo's profiling timers off (module docstring), and put the
    callback back once no loop on any thread needs them off. The callback is one
    global of MuJoCo's, shared by every thread (making an MjData does not set it);
    whatever sets it meanwhile only times the steps again, and changes none of them."""
    global _untimed_loops, _saved_callback
    callback = _timer_callback()
    with _UNTIMED_LOCK:
        if _untimed_loops == 0:
            _saved_callback, callback.value = callback.value, None
        _untimed_loops += 1
    try:
        yield
    finally:
        with _UNTIMED_LOCK:
            _untimed_loops -= 1
            if _untimed_loops == 0:
                callback.value = _saved_callback


class Ladder:
    """One run's MjData and its models, one per timestep of ``contact.timesteps``, on
    the ground ``floor`` (the profile ``m``'s floor was built from)."""

    def __init__(self, m: mujoco.MjModel, contact: ContactSettings, floor: Profile = FLAT):
        self.dt = np.array(contact.timesteps)
        if abs(m.opt.timestep - self.dt[0]) > _SLACK * self.dt[0]:
            raise ValueError("the model was built with other contact settings")
        self.models = [m]
        for dt in self.dt[1:]:
            c = copy.copy(m)
            c.opt.timestep = dt
            c.geom_solref[:, 1] = contact.smooth_dampratio   # contact geoms only collide
            self.models.append(c)
        self.addresses = np.array([mm._address for mm in self.models], np.int64)
        self.fraction = contact.event_fraction
        self.hold = contact.event_hold
        self.data = mujoco.MjData(m)
        self.floor = tuple(np.ascontiguousarray(a, float) for a in floor.arrays())
        # predictor memory, carried from chunk to chunk (see _advance)
        self.hist_t = np.zeros(2)
        self.hist_z = np.zeros((2, 8))
        self.hist_f = np.zeros((2, 8))
        self.marks = np.array([-np.inf, -np.inf, 0.0, 0.0])  # last on, last off, rung, n


@njit(cache=True, nogil=True)
def _rung(t, dts, hist_t, hist_z, hist_f, marks, fraction, hold):
    """The rung of the next step (module docstring)."""
    top = dts.shape[0] - 1
    if top == 0:
        return 0
    if marks[3] < 2 or t - marks[0] < hold or t - marks[1] < hold:
        want = 0
    else:
        h = hist_t[0] - hist_t[1]
        lead = t - hist_t[0]
        loaded = 0
        for k in range(8):
            if hist_f[0, k] > CONTACT_FORCE_EPS:
                loaded += 1
        limit = np.inf
        for k in range(8):
            if hist_f[0, k] > CONTACT_FORCE_EPS:
                if loaded >= 2:
                    rate = (hist_f[0, k] - hist_f[1, k]) / h
                    if rate < 0:
                        left = max(hist_f[0, k] + rate * lead, 0.0)
                        limit = min(limit, left / -rate)
            else:
                rate = (hist_z[0, k] - hist_z[1, k]) / h
                if rate < 0:
                    left = max(hist_z[0, k] + rate * lead, 0.0)
                    limit = min(limit, left / -rate)
        want = 0
        while want < top and dts[want + 1] <= fraction * limit * (1 + 1e-9):
            want += 1
    return min(want, int(marks[2]) + 1)


@njit(cache=True, nogil=True)
def _advance(step, addresses, dts, daddr, qpos, qvel, qacc, sens, ix, ifx, t, t_stop,
             hist_t, hist_z, hist_f, marks, fraction, hold, out, out_sens, tx, tz, tdz):
    """Step from time t until t_stop (or the buffer is full, or qacc is not finite).
    Row i of ``out`` holds (t, qpos, qvel) before step i, ``out_sens`` the sensors at
    that state; returns (rows, t). ``step``: mj_step's address (_mj_step), called
    on the models at ``addresses`` and the data at ``daddr``. ``ix``, ``ifx``: each
    tip's x sensor (z two after it) and each foot's contact force along x (z two
    after it); ``tx, tz, tdz``: the ground's knots (none: flat)."""
    flat = tx.shape[0] == 0
    predict = dts.shape[0] > 1          # one rung: nothing to predict, no memory kept
    nq, nv = qpos.shape[0], qvel.shape[0]
    n = 0
    while n < out.shape[0] and t < t_stop - _SLACK * dts[0]:
        j = _rung(t, dts, hist_t, hist_z, hist_f, marks, fraction, hold)
        while j > 0 and t + dts[j] > t_stop + _SLACK * dts[0]:   # end on t_stop
            j -= 1
        out[n, 0] = t
        out[n, 1:1 + nq] = qpos
        out[n, 1 + nq:1 + nq + nv] = qvel
        _call(step, addresses[j], daddr)
        out_sens[n] = sens
        if predict:   # the predictor's memory: the sensors just read are of time t
            hist_t[1] = hist_t[0]
            hist_t[0] = t
            for k in range(8):
                f = -sens[ifx[k] + 2]        # floor force on the foot (Layout.foot_forces)
                z = sens[ix[k] + 2]
                if not flat:                 # above, and normal to, the profile under the tip
                    h, sl = height_slope(tx, tz, tdz, sens[ix[k]])
                    z -= h
                    f = (f + sl * sens[ifx[k]]) / np.sqrt(1.0 + sl * sl)
                was = hist_f[0, k] > CONTACT_FORCE_EPS
                now = f > CONTACT_FORCE_EPS
                if now and not was:
                    marks[0] = t
                elif was and not now:
                    marks[1] = t
                hist_f[1, k] = hist_f[0, k]
                hist_f[0, k] = f
                hist_z[1, k] = hist_z[0, k]
                hist_z[0, k] = z
            marks[2] = j
            marks[3] = min(marks[3] + 1, 2)
        t = t + dts[j]
        n += 1
        bad = False
        for i in range(nv):
            if not np.isfinite(qacc[i]):
                bad = True
        if bad:
            break
    return n, t


def advance(ladder: Ladder, layout: Layout, t_stop: float, out: np.ndarray,
            out_sens: np.ndarray) -> int:
    """Step ``ladder.data`` until ``t_stop``, or until ``out`` is full; the rows written.
    Releases the GIL, so runs on separate threads step in parallel."""
    d = ladder.data
    with untimed():
        n, t = _advance(_mj_step(), ladder.addresses, ladder.dt, d._address, d.qpos,
                        d.qvel, d.qacc, d.sensordata, layout.tip, layout.contact + 1,
                        float(d.time), float(t_stop), ladder.hist_t, ladder.hist_z,
                        ladder.hist_f, ladder.marks, ladder.fraction, ladder.hold, out,
                        out_sens, *ladder.floor)
    d.time = t          # MuJoCo advanced it by the same sums; kept exact here
    return int(n)


class Uniform:
    """Plain ``mj_step`` of one MjData at its model's own timestep through the compiled
    loop (a ladder of one rung: no event prediction), recorded as ``advance`` records:
    for loops that hold the controls between calls, such as the Gymnasium
    environment's frame_skip steps, where a Python loop around mj_step would cost a
    third as much again as the steps."""

    def __init__(self, m: mujoco.MjModel, d: mujoco.MjData, layout: Layout):
        self.m, self.d = m, d
        self.addresses = np.array([m._address], np.int64)
        self.dts = np.array([m.opt.timestep])
        # d's arrays, fetched once (views of its memory, which stays where it is)
        self._arrays = (d.qpos, d.qvel, d.qacc, d.sensordata)
        self.ix, self.ifx = layout.tip, layout.contact + 1
        self.floor = tuple(np.ascontiguousarray(a, float) for a in FLAT.arrays())
        # the predictor's memory, which one rung never reads
        self.hist_t, self.hist_z, self.hist_f = np.zeros(2), np.zeros((2, 8)), np.zeros((2, 8))
        self.marks = np.zeros(4)

    def record(self, out: np.ndarray, out_sens: np.ndarray) -> None:
        """``len(out)`` steps: row i of ``out`` holds (t, qpos, qvel) before step i,
        ``out_sens`` the sensors at that state (what mj_step computes them at)."""
        d = self.d
        self.dts[0] = self.m.opt.timestep
        n = 0
        while n < len(out):      # the loop stops early after a non-finite qacc: go on
            with untimed():
                k, t = _advance(_mj_step(), self.addresses, self.dts, d._address,
                                *self._arrays, self.ix, self.ifx, float(d.time), np.inf,
                                self.hist_t, self.hist_z, self.hist_f, self.marks, 0.0,
                                0.0, out[n:] if n else out,
                                out_sens[n:] if n else out_sens, *self.floor)
            d.time = t           # the same sums as MuJoCo's own
            n += int(k)
