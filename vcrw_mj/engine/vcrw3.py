"""VCRW3 in MuJoCo: the upper body's controller (input-output linearisation) and the
closed-loop walk that the batched rollouts of vcrw_mj.engine.rollout cannot do.

The torque u depends on the state at every step, so VCRW3 runs its own loop of
mj_step1 / (controller) / mj_step2. The controller takes A and B of
theta5'' = A u - B from MuJoCo's own constrained dynamics, contacts included:
after mj_step1 (positions, velocities), the acceleration stage is evaluated twice
(mj_forwardSkip from the velocity stage) with ctrl = u_prev and ctrl = u_prev + 1;
theta5'' is affine in u for a fixed contact solution, so the difference is A and the
intercept gives B. Then u = (v + B) / A with the stable PD law
v = KP (theta5d - theta5) - KD theta5' (docs/model.md), and mj_step2 integrates with it.
theta5'' = qacc[th1] + qacc[th5] because the hinge th5 reads theta5 - theta1.
"""
from __future__ import annotations

import time

import mujoco
import numpy as np

from reference_solver.geometry import default_start
from reference_solver.params import Params
from reference_solver.records import GaitResult, Run, Step
from reference_solver.stream import Feed, Recorder, Tee
from reference_solver.vcrw3 import EnergyIntegral, preset_note

from . import model as vm
from .contact import DEFAULT, ContactSettings
from .events import STEP_TIMEOUT_S, Tracker
from .names import Layout
from .rollout import Block

MODEL = "vcrw3"
#: Samples per block handed to the event tracker.
BLOCK = 4000
#: ``gait`` walks this long from the default start, then averages the next steps [s]
#: (the paper's Figs. 3-4 procedure, docs/cli.md).
SETTLE_S = 100.0
#: VCRW3's contact settings unless told otherwise: implicitfast at 0.5 ms (splits a
#: step around the controller, mj_step1/2) with the contact time constant at two
#: timesteps; the cross-validation of docs/vcrw3.md was measured with these.
CONTACT = DEFAULT.with_values(timestep=5e-4, timeconst=1e-3, integrator="implicitfast")
#: Steps averaged by ``gait`` after SETTLE_S: five whole 4-step cycles.
AVERAGED_STEPS = 20


class Controller:
    """theta5 -> theta5d by input-output linearisation on MuJoCo's dynamics.

    Impacts: the exact model's impact is instantaneous and carries no torque impulse
    (u stays finite through it, theta5' jumps with frame 1's velocity). MuJoCo's
    impact lasts a few timesteps; linearising through it would cancel the impact on the
    upper body with a torque of hundreds of N m on limb 1. So for ``impact_hold`` after
    a foot enters MuJoCo's contact set (default: the contact time constant, solref[0],
    over which MuJoCo's impact is done) the torque is held at its last value, and the
    linearisation resumes on the state the impact left. Holds from 0.5 to 2 ms give
    the same gait within 0.2 % (docs/vcrw3.md); 0 reproduces the impulsive torque.
    """

    def __init__(self, m: mujoco.MjModel, layout: Layout, p: Params, impact_hold: float):
        self.m, self.p = m, p
        self.i1 = layout.qvel["th1"]
        self.i5 = layout.qvel["th5"]
        self.j5 = layout.qpos["th5"]
        self.a = layout.motor
        self.feet = {int(g) for g in layout.foot}
        self.hold = impact_hold
        self.u = 0.0
        self.down: set[int] = set()
        self.hold_until = -1.0

    def theta5(self, d: mujoco.MjData) -> tuple[float, float]:
        """(theta5, theta5') from the root and hinge joints."""
        return (float(d.qpos[2] + d.qpos[self.j5]),
                float(d.qvel[self.i1] + d.qvel[self.i5]))

    def coefficients(self, d: mujoco.MjData) -> tuple[float, float]:
        """(A, B) of theta5'' = A u - B at the current positions and velocities.

        Needs the position and velocity stages done (mj_step1 or mj_forward)."""
        acc = []
        for u in (self.u, self.u + 1.0):
            d.ctrl[self.a] = u
            mujoco.mj_forwardSkip(self.m, d, mujoco.mjtStage.mjSTAGE_VEL, 1)
            acc.append(d.qacc[self.i1] + d.qacc[self.i5])
        A = acc[1] - acc[0]
        return A, A * self.u - acc[0]

    def _feet_down(self, d: mujoco.MjData) -> set[int]:
        n = d.ncon
        c = d.contact
        return ({int(g) for g in c.geom1[:n]} | {int(g) for g in c.geom2[:n]}) & self.feet

    def torque(self, d: mujoco.MjData) -> float:
        """u = (v + B) / A, written to ctrl (held through impacts, see the class doc)."""
        if self.hold > 0:
            now = self._feet_down(d)
            if now - self.down and d.time > 0:
                self.hold_until = d.time + self.hold
            self.down = now
            if d.time < self.hold_until:
                d.ctrl[self.a] = self.u
                return self.u
        A, B = self.coefficients(d)
        th5, w5 = self.theta5(d)
        v = self.p.KP * (self.p.theta5d - th5) - self.p.KD * w5
        self.u = (v + B) / A
        d.ctrl[self.a] = self.u
        return self.u


def _spring_force(p: Params, length: np.ndarray, rate: np.ndarray) -> np.ndarray:
    return p.k * (length - p.L0) + p.c * rate


def walk(p: Params, duration: float, contact: ContactSettings | None = None,
         record: bool = True, stop_after: tuple[float, int] | None = None,
         sink=None) -> Run:
    """Walk VCRW3 from the default start for ``duration`` s (or, with stop_after =
    (t, n), until n steps have closed after time t). Steps carry energy_input.
    ``sink`` (reference_solver.stream) is handed the samples, events and steps block
    by block; ``record=False`` keeps no samples (Run.trajectory None)."""
    wall = time.perf_counter()
    contact = CONTACT if contact is None else contact
    m = vm.build(MODEL, p, contact)
    rk4 = m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    d = mujoco.MjData(m)
    lay = Layout.of(MODEL, m)
    q0, qd0 = default_start(MODEL, p)
    vm.set_paper_state(MODEL, m, d, q0, qd0)
    ctl = Controller(m, lay, p, impact_hold=contact.timeconst)
    tracker = Tracker(p, model=MODEL)
    dt = m.opt.timestep
    nstep = int(round(duration / dt))
    nq, nv, ns = m.nq, m.nv, m.nsensordata
    blk_t = np.empty(BLOCK)
    blk_qpos, blk_qvel = np.empty((BLOCK, nq)), np.empty((BLOCK, nv))
    blk_sens, blk_u = np.empty((BLOCK, ns)), np.empty(BLOCK)
    rec = Recorder() if record else None
    feed = Feed(Tee(rec, sink)) if record or sink is not None else None
    energy = EnergyIntegral("rectangle", dt)
    i5 = lay.qvel["th5"]
    done = False
    k = 0
    n_done = 0
    while n_done < nstep and not done:
        blk_t[k] = d.time
        blk_qpos[k] = d.qpos
        blk_qvel[k] = d.qvel
        if rk4:      # mj_step1/2 cannot split RK4: the torque is held over the step
            mujoco.mj_fwdPosition(m, d)
            mujoco.mj_fwdVelocity(m, d)
            blk_u[k] = ctl.torque(d)
            mujoco.mj_forwardSkip(m, d, mujoco.mjtStage.mjSTAGE_VEL, 0)
            blk_sens[k] = d.sensordata
            mujoco.mj_step(m, d)
        else:
            mujoco.mj_step1(m, d)
            blk_u[k] = ctl.torque(d)
            mujoco.mj_step2(m, d)
            blk_sens[k] = d.sensordata     # sensors of the state before the step
        k += 1
        n_done += 1
        if k == BLOCK or n_done == nstep or not np.isfinite(d.qacc).all():
            sl = slice(0, k)
            state = np.column_stack([blk_t[sl], blk_qpos[sl], blk_qvel[sl]])
            b = Block(MODEL, lay, p.d5, nq, nv, state, blk_sens[sl].copy())
            done = tracker.feed(b)
            # the hinge rate is theta5' - theta1': power |u (theta1' - theta5')|
            energy.add(b.t, np.abs(blk_u[sl] * b.qvel[:, i5]))
            ready = energy.fill(tracker.steps)
            if feed is not None:
                length = b.spring_length
                feed.chunk(b.t, b.q, b.qd, b.force, length,
                           _spring_force(p, length, b.spring_rate), u=blk_u[sl].copy(),
                           events=tracker.events, steps=tracker.steps, steps_ready=ready)
            if stop_after is not None:
                t_after, n_after = stop_after
                if sum(1 for s in tracker.steps if s.t0 >= t_after) >= n_after:
                    done = True
            k = 0
    tracker.finish(float(d.time))
    energy.fill(tracker.steps, final=True)
    if feed is not None:
        feed.finish(tracker.events, tracker.steps, tracker.failure)
    traj = rec.trajectory(MODEL, "mujoco", tracker.events) if rec is not None else None
    return Run(MODEL, "mujoco", p.as_dict(MODEL), traj, tracker.steps, tracker.failure,
               float(d.time), time.perf_counter() - wall, contact=contact.as_dict())


def simulate(p: Params, duration: float, contact: ContactSettings | None = None, *,
             sink=None, keep_trajectory: bool = True) -> Run:
    """``vcrw simulate vcrw3 --engine mujoco``: the walk, its samples kept
    (``keep_trajectory``) and/or streamed to ``sink``. Energy input per step: the
    integral of |u (theta1' - theta5')| [J] by the rectangle rule on the timestep grid,
    the rule MuJoCo's own integration uses."""
    return walk(p, duration, contact, record=keep_trajectory, sink=sink)


def specific_resistance(steps: list[Step], p: Params) -> float:
    """SR = p / (M g V) over whole steps: sum(energy) / (M g sum(S))."""
    return (sum(s.energy_input for s in steps)
            / (p.total_mass(MODEL) * p.g * sum(s.S for s in steps)))


def gait(p: Params, method: str = "simulate", contact: ContactSettings | None = None,
         settle: float = SETTLE_S, n_steps: int = AVERAGED_STEPS) -> GaitResult:
    """The steady gait: walk ``settle`` s, then average ``n_steps`` whole steps."""
    if method != "simulate":
        raise ValueError("MuJoCo finds gaits by simulation only (method 'simulate')")
    wall = time.perf_counter()
    # the walk's length is only a bound: it stops once n_steps have closed after settle
    run = walk(p, settle + (n_steps + 2) * STEP_TIMEOUT_S, contact, record=False,
               stop_after=(settle, n_steps))
    steps = [s for s in run.steps if s.t0 >= settle][:n_steps]
    res = GaitResult(MODEL, "mujoco", "simulate", p.as_dict(MODEL), steps, run.failure,
                     period=4, wall_time_s=time.perf_counter() - wall)
    note = preset_note(p)
    if note:
        res.notes.append(note)
    if run.failure is None and len(steps) < n_steps:
        res.notes.append(f"only {len(steps)} steps after {settle:g} s")
    if steps and run.failure is None:
        res.sr = specific_resistance(steps, p)
    res.notes.append(f"mean of {len(steps)} steps after {settle:g} s of walking; period 4: "
                     "the torque acts on limb 1 only (docs/vcrw3.md)")
    return res
