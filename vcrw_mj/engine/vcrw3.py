"""VCRW3 in MuJoCo: the upper body's controller (input-output linearisation) and the
closed-loop walk that the batched runs of vcrw_mj.engine.rollout cannot do.

The torque u depends on the state at every step, so VCRW3 runs its own loop of
mj_step1 / (controller) / mj_step2. The controller is the exact model's law
(docs/model.md): theta5'' = A u - B in the current contact phase, u = (v + B) / A with
v = KP (theta5d - theta5) - KD theta5'. A and B come from MuJoCo's own model (mass
matrix, bias and passive forces, the feet's Jacobians) with the feet of the phase
held rigidly, as the exact model holds them, not from MuJoCo's soft contact solution:
differencing that solution takes A across changes of its active set (a loaded foot
flickering out for a step), and a torque that follows those flickers chatters against
the soft contact. The phase is what the controller senses, with hysteresis
(``Controller``): a foot joins it when it touches the floor (MuJoCo's contact list
after the position stage) and leaves it when it has been off for RELEASE_HOLD_S, or at
once when its tip rises RELEASE_RISE_M, so one-step flickers of a loaded foot do not
change it.
``liftoff="consistent_release"`` also lets a foot in double support go as soon as the
phase without it would lift it (the reference's second reading, docs/vcrw3.md).
theta5'' = qacc[th1] + qacc[th5] because the hinge th5 reads theta5 - theta1.
"""
from __future__ import annotations

import time

import mujoco
import numpy as np

from reference_solver.errors import InputError
from reference_solver.geometry import SPOKES, default_start
from reference_solver.params import Params
from reference_solver.records import GaitResult, Run, Step
from reference_solver.stream import Feed, Recorder, Tee
from reference_solver.vcrw3 import DEFAULT_READING, READINGS, EnergyIntegral, preset_note

from . import model as vm
from . import names
from .contact import CLOSED_LOOP_DEFAULT, ContactSettings
from .events import STEP_TIMEOUT_S, Tracker, impact_window
from .names import Layout
from .rollout import Block
from .stepper import untimed

MODEL = "vcrw3"
#: Samples per block handed to the event tracker.
BLOCK = 4000
#: ``gait`` walks this long from the default start, then averages the next steps [s]
#: (the paper's Figs. 3-4 procedure, docs/cli.md).
SETTLE_S = 100.0
#: VCRW3's contact settings unless told otherwise: mj-contact-4 (implicitfast at
#: 0.5 ms, which splits a step around the controller, mj_step1/2; an impedance that
#: lets an unloading foot's force fade out, contact.CLOSED_LOOP_DEFAULT).
CONTACT = CLOSED_LOOP_DEFAULT
#: Steps averaged by ``gait`` after SETTLE_S: five whole 4-step cycles.
AVERAGED_STEPS = 20
#: A foot leaves the sensed phase when it has been off the floor this long [s] (a
#: loaded foot flickers out of contact for a step or two as it unloads) ...
RELEASE_HOLD_S = 2e-3
#: ... or at once when its tip is this far above the floor [m].
RELEASE_RISE_M = 20e-6
#: The rows of a Jacobian along the slope and normal to it (x, z).
_XZ = np.array([0, 2])


class Controller:
    """theta5 -> theta5d by input-output linearisation on the contact phase it senses.

    ``u = controller(d)`` with positions and velocities computed (after mj_step1, or
    mj_fwdPosition and mj_fwdVelocity): it reads the feet touching the floor from the
    position stage's contacts, updates the phase, writes u to ``d.ctrl`` and returns it.
    """

    def __init__(self, m: mujoco.MjModel, layout: Layout, p: Params,
                 liftoff: str = DEFAULT_READING):
        if liftoff not in READINGS:
            raise InputError(f"unknown lift-off reading {liftoff!r}; known: {', '.join(READINGS)}")
        self.m, self.p, self.layout, self.liftoff = m, p, layout, liftoff
        self.i1 = layout.qvel["th1"]
        self.i5 = layout.qvel["th5"]
        self.j5 = layout.qpos["th5"]
        self.a = layout.motor
        self.site = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, names.foot_site(s))
                     for s in SPOKES]
        self.body = [int(m.site_bodyid[i]) for i in self.site]
        self._site_at = np.array(self.site)
        self._feet = [int(g) for g in layout.foot]
        self.e = _unit_torque(m, self.a)
        self.u = 0.0
        self.held: list[int] = [0]          # the default start stands on 1A
        self.off_since: dict[int, float] = {}
        self._M = np.zeros((m.nv, m.nv))
        self._jac = np.zeros((3, m.nv))
        self._jacdot = np.zeros((3, m.nv))
        self._systems: dict[int, tuple[np.ndarray, ...]] = {}   # by foot rows

    def theta5(self, d: mujoco.MjData) -> tuple[float, float]:
        """(theta5, theta5') from the root and hinge joints."""
        return (float(d.qpos[2] + d.qpos[self.j5]),
                float(d.qvel[self.i1] + d.qvel[self.i5]))

    def sense(self, d: mujoco.MjData) -> list[int]:
        """Update the phase (the feet held) from the contacts MuJoCo's position stage
        found: the state alone, so any loop that has run that stage can call it."""
        n = d.ncon
        geoms = set(d.contact.geom[:n].ravel().tolist()) if n else set()
        touching = [k for k, g in enumerate(self._feet) if g in geoms]
        released = any(k not in touching for k in self.held)   # heights only then
        heights = d.site_xpos[self._site_at, 2].tolist() if released else None
        held = self.update(float(d.time), touching, heights)
        if self.liftoff == "consistent_release" and len(held) == 2:
            self.held = [k for k in held if not self._lifts(d, [j for j in held if j != k], k)]
        return self.held

    def update(self, t: float, touching: list[int], heights: list[float] | None) -> list[int]:
        """The hysteresis of the phase: a foot touching the floor at time t is held; a
        held foot that stopped touching stays held until it has been off for
        RELEASE_HOLD_S or its tip is RELEASE_RISE_M up (``heights``: the tips' heights,
        read only for such a foot)."""
        held = []
        for k in range(8):
            if k in touching:
                self.off_since.pop(k, None)
                held.append(k)
            elif k in self.held:
                since = self.off_since.setdefault(k, t)
                if t - since < RELEASE_HOLD_S and heights[k] < RELEASE_RISE_M:
                    held.append(k)
        self.held = held
        return held

    def _rows(self, d: mujoco.MjData, feet: list[int], J: np.ndarray, Jdqd: np.ndarray) -> None:
        """J (2 per foot, nv) and J' qd of the feet's tips along x and z, written in
        place (phase_accel writes J straight into its linear system)."""
        for i, k in enumerate(feet):
            mujoco.mj_jacSite(self.m, d, self._jac, None, self.site[k])
            mujoco.mj_jacDot(self.m, d, self._jacdot, None, d.site_xpos[self.site[k]],
                             self.body[k])
            J[2 * i:2 * i + 2] = self._jac[::2]               # rows x, z
            # a contiguous copy of the rows: the product is the BLAS call it always was
            Jdqd[2 * i:2 * i + 2] = self._jacdot[_XZ] @ d.qvel

    def _system(self, nc: int) -> tuple[np.ndarray, ...]:
        """The linear system of phase_accel for nc foot rows, [[M, J^T], [J, 0]] and its
        right-hand sides, kept per nc with views of its blocks (K, rhs, M, J, J^T, the
        free column's upper and lower parts, a J' qd buffer): what is not rewritten at
        each call (the zero block, the unit torque's column) stays as it was made."""
        if nc not in self._systems:
            nv = self.m.nv
            K, rhs = np.zeros((nv + nc, nv + nc)), np.zeros((nv + nc, 2))
            rhs[:nv, 1] = self.e
            self._systems[nc] = (K, rhs, K[:nv, :nv], K[nv:, :nv], K[:nv, nv:],
                                 rhs[:nv, 0], rhs[nv:, 0], np.empty(nc))
        return self._systems[nc]

    def phase_accel(self, d: mujoco.MjData, feet: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """(qacc with u = 0, qacc per unit u) with the feet ``feet`` held rigidly."""
        K, rhs, M, J, JT, f, f_feet, Jdqd = self._system(2 * len(feet))
        mujoco.mj_fullM(self.m, d, self._M)
        M[:] = self._M
        self._rows(d, feet, J, Jdqd)
        JT[:] = J.T
        np.subtract(d.qfrc_passive, d.qfrc_bias, out=f)
        np.negative(Jdqd, out=f_feet)
        sol = np.linalg.solve(K, rhs)
        nv = self.m.nv
        return sol[:nv, 0], sol[:nv, 1]

    def coefficients(self, d: mujoco.MjData, feet: list[int] | None = None) -> tuple[float, float]:
        """(A, B) of theta5'' = A u - B with ``feet`` (default: the phase) held."""
        qdd0, per_u = self.phase_accel(d, self.held if feet is None else feet)
        return (float(per_u[self.i1] + per_u[self.i5]),
                -float(qdd0[self.i1] + qdd0[self.i5]))

    def _u(self, d: mujoco.MjData, qdd0: np.ndarray, per_u: np.ndarray) -> float:
        """The law's torque from phase_accel's accelerations."""
        A = per_u[self.i1] + per_u[self.i5]
        B = -(qdd0[self.i1] + qdd0[self.i5])
        th5, w5 = self.theta5(d)
        return float((self.p.KP * (self.p.theta5d - th5) - self.p.KD * w5 + B) / A)

    def law(self, d: mujoco.MjData, feet: list[int]) -> tuple[float, np.ndarray]:
        """(u, qacc) of the closed loop with ``feet`` held."""
        qdd0, per_u = self.phase_accel(d, feet)
        u = self._u(d, qdd0, per_u)
        return u, qdd0 + u * per_u

    def _lifts(self, d: mujoco.MjData, others: list[int], k: int) -> bool:
        """Whether foot k, released from the phase, would accelerate off the floor."""
        _, qdd = self.law(d, others)
        J, Jdqd = np.empty((2, self.m.nv)), np.empty(2)
        self._rows(d, [k], J, Jdqd)
        return float(J[1] @ qdd + Jdqd[1]) > 0.0

    def __call__(self, d: mujoco.MjData) -> float:
        """u for the sensed phase, written to ctrl."""
        self.u = self._u(d, *self.phase_accel(d, self.sense(d)))
        d.ctrl[self.a] = self.u
        return self.u

    torque = __call__


def _unit_torque(m: mujoco.MjModel, a: int) -> np.ndarray:
    """The generalized force of ctrl = 1 on motor a: gear x gain on its joint's dof
    (read from the model, not by a forward pass, which a control callback would see)."""
    if (m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT
            or m.actuator_gaintype[a] != mujoco.mjtGain.mjGAIN_FIXED
            or m.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_NONE
            or m.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_NONE):
        raise ValueError("the upper-body actuator must be a motor on a joint")
    e = np.zeros(m.nv)
    e[m.jnt_dofadr[m.actuator_trnid[a, 0]]] = m.actuator_gear[a, 0] * m.actuator_gainprm[a, 0]
    return e


def _spring_force(p: Params, length: np.ndarray, rate: np.ndarray) -> np.ndarray:
    return p.k * (length - p.L0) + p.c * rate


def walk(p: Params, duration: float, contact: ContactSettings | None = None,
         record: bool = True, stop_after: tuple[float, int] | None = None,
         sink=None, liftoff: str = DEFAULT_READING) -> Run:
    """Walk VCRW3 from the default start for ``duration`` s (or, with stop_after =
    (t, n), until n steps have closed after time t). Steps carry energy_input.
    ``sink`` (reference_solver.stream) is handed the samples, events and steps block
    by block; ``record=False`` keeps no samples (Run.trajectory None). ``liftoff``:
    the phase reading of the controller (Controller)."""
    wall = time.perf_counter()
    contact = CONTACT if contact is None else contact
    m = vm.build(MODEL, p, contact, physics=True)
    rk4 = m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    d = mujoco.MjData(m)
    lay = Layout.of(MODEL, m)
    q0, qd0 = default_start(MODEL, p)
    vm.set_paper_state(MODEL, m, d, q0, qd0)
    ctl = Controller(m, lay, p, liftoff)
    tracker = Tracker(p, impact_window=impact_window(contact), model=MODEL)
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
    covered = 0.0                        # time of the last sample kept [s]

    def flush(k: int) -> bool:
        """The block's first k samples to the tracker, the energy and the sinks, up to
        a failure it reveals; whether the walk is over."""
        nonlocal covered
        sl = slice(0, k)
        state = np.column_stack([blk_t[sl], blk_qpos[sl], blk_qvel[sl]])
        b = Block(MODEL, lay, p.d5, nq, nv, state, blk_sens[sl].copy())
        done = tracker.feed(b)
        rows = slice(None) if tracker.failure is None else b.t <= tracker.failure.t
        t, u = b.t[rows], blk_u[sl][rows].copy()
        covered = float(t[-1]) if len(t) else covered
        # the hinge rate is theta5' - theta1': power |u (theta1' - theta5')|
        energy.add(t, np.abs(u * b.qvel[rows, i5]))
        ready = energy.fill(tracker.steps)
        if feed is not None:
            length = b.spring_length[rows]
            feed.chunk(t, b.q[rows], b.qd[rows], b.force[rows], length,
                       _spring_force(p, length, b.spring_rate[rows]), u=u,
                       events=tracker.events, steps=tracker.steps, steps_ready=ready)
        if stop_after is not None:
            t_after, n_after = stop_after
            done = done or sum(1 for s in tracker.steps if s.t0 >= t_after) >= n_after
        return done

    done = False
    k = 0
    n_done = 0
    with untimed():                     # MuJoCo's profiling clock off (stepper)
        while n_done < nstep and not done:
            blk_t[k] = d.time
            blk_qpos[k] = d.qpos
            blk_qvel[k] = d.qvel
            try:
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
            except np.linalg.LinAlgError:
                # the controller's held feet give no solution (a third foot down holds
                # a frame twice): the samples so far, then the failure if they show none
                if k:
                    flush(k)
                tracker.fail("numerical", float(d.time), "singular constraint matrix of the "
                             f"controller's held feet {', '.join(SPOKES[j] for j in ctl.held)}")
                break
            k += 1
            n_done += 1
            if k == BLOCK or n_done == nstep or not np.isfinite(d.qacc).all():
                done = flush(k)
                k = 0
    tracker.finish(covered if tracker.failure is not None else float(d.time))
    energy.fill(tracker.steps, final=True)
    if feed is not None:
        feed.finish(tracker.events, tracker.steps, tracker.failure)
    traj = rec.trajectory(MODEL, "mujoco", tracker.events) if rec is not None else None
    return Run(MODEL, "mujoco", p.as_dict(MODEL), traj, tracker.steps, tracker.failure,
               covered if tracker.failure is not None else float(d.time),
               time.perf_counter() - wall, contact=contact.as_dict())


def simulate(p: Params, duration: float, contact: ContactSettings | None = None, *,
             sink=None, keep_trajectory: bool = True,
             liftoff: str = DEFAULT_READING) -> Run:
    """``vcrw simulate vcrw3 --engine mujoco``: the walk, its samples kept
    (``keep_trajectory``) and/or streamed to ``sink``. Energy input per step: the
    integral of |u (theta1' - theta5')| [J] by the rectangle rule on the timestep grid,
    the rule MuJoCo's own integration uses."""
    return walk(p, duration, contact, record=keep_trajectory, sink=sink, liftoff=liftoff)


def specific_resistance(steps: list[Step], p: Params) -> float:
    """SR = p / (M g V) over whole steps: sum(energy) / (M g sum(S))."""
    return (sum(s.energy_input for s in steps)
            / (p.total_mass(MODEL) * p.g * sum(s.S for s in steps)))


def gait(p: Params, method: str = "simulate", contact: ContactSettings | None = None,
         settle: float = SETTLE_S, n_steps: int = AVERAGED_STEPS,
         liftoff: str = DEFAULT_READING) -> GaitResult:
    """The steady gait: walk ``settle`` s, then average ``n_steps`` whole steps."""
    if method != "simulate":
        raise ValueError("MuJoCo finds gaits by simulation only (method 'simulate')")
    wall = time.perf_counter()
    # the walk's length is only a bound: it stops once n_steps have closed after settle
    run = walk(p, settle + (n_steps + 2) * STEP_TIMEOUT_S, contact, record=False,
               stop_after=(settle, n_steps), liftoff=liftoff)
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
        res.notes.append(f"mean of {len(steps)} steps after {settle:g} s of walking; "
                         "period 4: the torque acts on limb 1 only (docs/vcrw3.md)")
    res.notes.append(f"controller's contact phase: lift-off reading {liftoff}")
    if run.failure is None:
        res.notes.append("Floquet multipliers not estimated: the four-step map's dominant "
                         "multiplier (0.06-0.09) shrinks a perturbation below the scatter "
                         "of MuJoCo's own cycle (docs/vcrw3.md)")
    return res
