"""VCRW3 in the exact rigid-impact model: the 15-coordinate walker, its steps with the
input energy, its limit cycle and Floquet multipliers, and the engine interface.

The walker is VCRW2's four limbs plus body 4 = (x5, z5, theta5), the upper body,
pinned to limb 1's centre: x5 - d5 sin th5 = x1, z5 - d5 cos th5 = z1 (a point
constraint of the shared core: the hinge lies at r = d5 along the body's
(-sin, -cos) axis). The torque u acts +u on limb 1 and -u on the upper body; it is
computed inside the constrained dynamics of the current contact phase (control.py),
so the hybrid walker (hybrid.walk: events, impacts, flags, failures) and its
integrator are the same code as for VCRW1/2.

Limit cycle. The torque acts on limb 1 alone and the upper body sits on frame 1, so
the VCRW2 relabelling by one spoke (or two) does not map the VCRW3 equations onto
themselves; the smallest relabelling that does is four spokes: every limb keeps its
number and turns by pi (theta_i - pi, i = 1..4; theta5 unchanged), which swaps the
A and B ends (1B -> 1A). The Poincare map is therefore taken over four steps, from
just after the touchdown of 1A (rear 4B) to just after that of 1B (rear 4A). Reduced
state on the section (11 numbers): z = (theta1..theta5, d, theta1'..theta5'), d = x
of foot 1A minus x of foot 4B. Whether the four steps repeat in pairs (the paper's
"period-2") is reported from the cycle's own steps (``pair_difference``).

Lift-off: the torque depends on the contact phase, so a loaded foot in double support
can have two consistent continuations (docs/vcrw3.md). ``READINGS`` names the two
rules: docs/model.md's (held until lambda_z = 0, the default) and release as soon as the
released phase is consistent (release.py), which is what a compliant contact does.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from .jit import njit

from . import control
from .errors import InputError
from .cycle import MapValue, map_jacobian, off_section_slide
from .dynamics import FREE, HELD, System, accel, spring_series
from .geometry import FRAMES, SPRINGS, coordinate_count, default_start, spoke_limb, spoke_sign
from .hybrid import STEP_TIMEOUT, Options, walk
from .params import Params
from .records import FLOQUET_POINCARE_JACOBIAN as FLOQUET_METHOD
from .records import Failure, GaitResult, Run, Step
from .stream import Feed, Recorder, Tee, check_memory

MODEL = "vcrw3"
#: Body index of the upper body; coordinates of theta1 and theta5.
UPPER = 4
TH1, TH5 = 2, 14
#: Section of the 4-step Poincare map: rear foot 4B (spoke 7), fore foot 1A (spoke 0).
REAR, FORE = 7, 0
#: Steps of the Poincare map (see the module docstring).
MAP_STEPS = 4
#: Integrator tolerances of the map and its differencing.
CYCLE_RTOL, CYCLE_ATOL = 1e-11, 1e-13
#: Sample interval for the energy integral [s]: the trapezoid rule between samples and
#: the event instants (impacts, lift-offs) is then accurate to about 2e-5 of the energy.
ENERGY_SAMPLE_DT = 2e-4
#: Steps walked from the default start before Newton (a first guess).
WARMUP_STEPS = 40
NEWTON_TOL, NEWTON_MAX_IT = 1e-10, 15


#: Lift-off readings (docs/vcrw3.md): docs/model.md's (held until lambda_z = 0), and release
#: as soon as the released phase is consistent (release.py; what MuJoCo does).
READINGS = ("normal_force", "consistent_release")
#: docs/model.md's rule is the project's default reading.
DEFAULT_READING = READINGS[0]


def build_system(p: Params, reading: str = "normal_force") -> System:
    """The VCRW3 walker with its controller for the shared core."""
    if reading not in READINGS:
        raise InputError(f"unknown lift-off reading {reading!r}; known: {', '.join(READINGS)}")
    nq = coordinate_count(MODEL)
    mass = np.array([p.m] * 4 + [p.m5])
    minv = np.empty(nq)
    for b in range(4):
        minv[3 * b:3 * b + 3] = (1 / p.m, 1 / p.m, 1 / p.inertia)
    minv[12:15] = (1 / p.m5, 1 / p.m5, 1 / p.I5)
    grav = np.array([p.g * math.sin(p.slope), -p.g * math.cos(p.slope)])
    ns = len(SPRINGS)
    sp_body = np.array([[spoke_limb(i), spoke_limb(j)] for i, j in SPRINGS], np.int64)
    sp_r = np.array([[spoke_sign(i) * p.b, spoke_sign(j) * p.b] for i, j in SPRINGS])
    tau = control.encode(nq, torque_direction(), p.KP, p.KD, p.theta5d, TH5,
                         release=reading == "consistent_release")
    sysa = (minv, mass, grav, sp_body, sp_r, np.full(ns, p.k), np.full(ns, p.c),
            np.full(ns, p.L0), tau)
    pin_body = np.array(list(FRAMES) + [(0, UPPER)], np.int64)
    pin_r = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, p.d5]])
    foot_body = np.array([spoke_limb(k) for k in range(8)], np.int64)
    foot_r = np.array([spoke_sign(k) * p.L for k in range(8)])
    return System(MODEL, nq, sysa, pin_body, pin_r, np.zeros((0, 2), np.int64),
                  np.zeros(0), foot_body, foot_r)


def torque_direction() -> np.ndarray:
    """e: the generalized force of a unit torque, +1 on theta1, -1 on theta5."""
    e = np.zeros(coordinate_count(MODEL))
    e[TH1], e[TH5] = 1.0, -1.0
    return e


def _open_loop(sys: System, tau: np.ndarray) -> tuple:
    return sys.sysa[:8] + (tau,)


@njit(cache=True)
def _io_series(q, qd, n_held, sysa0, sysa1, con_b, con_r, con_x, con_s, lb, lo, out):
    """A, B (columns 1, 2 of out) at each sample by two open-loop evaluations of the
    constrained dynamics (tau = 0 and tau = e)."""
    nq = q.shape[1]
    qdd0 = np.empty(nq)
    qdd1 = np.empty(nq)
    for i in range(q.shape[0]):
        nc = n_held[i]
        cb = con_b[i, :nc + 3]
        cr = con_r[i, :nc + 3]
        cx = con_x[i, :nc + 3]
        con = (cb, cr, cx, lb, lo, con_s[i, :nc + 3])
        n = 2 * (nc + 3)
        lam = np.empty(n)
        accel(q[i], qd[i], sysa0, con, qdd0, lam)
        accel(q[i], qd[i], sysa1, con, qdd1, lam)
        out[i, 1] = qdd1[TH5] - qdd0[TH5]
        out[i, 2] = -qdd0[TH5]


def io_coefficients(sys: System, p: Params, q, qd, ff, slide=None) -> np.ndarray:
    """(N, 3): u, A, B of theta5'' = A u - B at samples (q, qd, floor forces ff), the
    contact set read from the forces (a foot with a nonzero force is down; ``slide``
    (N, 8), each foot's sliding mode, else every foot down is held), A and B from two
    open-loop evaluations of the constrained dynamics (tau = 0, tau = e)."""
    q, qd = np.atleast_2d(q), np.atleast_2d(qd)
    ff = np.asarray(ff).reshape(len(q), 8, 2)
    slide = np.zeros((len(q), 8), np.int64) if slide is None else np.asarray(slide)
    N = len(q)
    held = np.abs(ff).sum(axis=2) > 0
    nc = held.sum(axis=1)
    width = 2 + 3
    cb = np.zeros((N, width, 2), np.int64)
    cr = np.zeros((N, width, 2))
    cx = np.zeros((N, width))
    cs = np.zeros((N, width, 2))
    for i in range(N):
        ks = np.flatnonzero(held[i])
        rows = [(sys.foot_body[k], -1) for k in ks] + [tuple(b) for b in sys.pin_body]
        cb[i, :len(rows)] = rows
        cr[i, :len(ks), 0] = sys.foot_r[ks]
        cr[i, len(ks):len(rows)] = sys.pin_r
        cs[i, :len(ks), 0] = slide[i, ks]
        cs[i, :len(ks), 1] = p.mu * slide[i, ks]
    e = torque_direction()
    nq = sys.nq
    s0 = _open_loop(sys, np.zeros(nq))
    s1 = _open_loop(sys, e)
    out = np.zeros((N, 3))
    _io_series(np.ascontiguousarray(q), np.ascontiguousarray(qd), nc.astype(np.int64),
               s0, s1, cb, cr, cx, cs, sys.lock_body, sys.lock_off, out)
    v = p.KP * (p.theta5d - q[:, TH5]) - p.KD * qd[:, TH5]
    out[:, 0] = (v + out[:, 2]) / out[:, 1]
    return out


def input_power(sys: System, p: Params, q, qd, ff, slide=None) -> tuple[np.ndarray, np.ndarray]:
    """(u, |u (theta1' - theta5')|) at samples (``slide``: see io_coefficients)."""
    u = io_coefficients(sys, p, q, qd, ff, slide)[:, 0]
    return u, np.abs(u * (qd[:, TH1] - qd[:, TH5]))


class EnergyIntegral:
    """The integral of the input power over samples that come in chunks, and each
    step's share of it (Step.energy_input). ``rule``: "trapezoid" between samples (this
    engine; samples at equal times, both sides of an impact, bound zero-width
    intervals) or "rectangle", each sample's power held over the timestep ``dt`` after
    it (MuJoCo's, whose integration holds the torque so). Only the samples since the
    end of the last step filled are kept (the next step starts there), so a stream of
    any length takes bounded memory."""

    def __init__(self, rule: str = "trapezoid", dt: float | None = None):
        self.rule, self.dt = rule, dt
        self.t = np.zeros(0)           # sample times since the last filled step's end
        self.at = np.zeros(0)          # integral from the start to each of them [J]
        self.after = 0.0               # ... and past the last one (rectangle rule)
        self._last: tuple[float, float] | None = None   # last sample: t, power
        self._sum = 0.0                # running sum (rectangle: of the powers)
        self.filled = 0                # steps filled so far

    def add(self, t: np.ndarray, power: np.ndarray) -> None:
        if not len(t):
            return
        if self.rule == "rectangle":   # sum of the powers before each sample, times dt
            s = np.cumsum(np.concatenate(([self._sum], power)))
            at, self.after = s[:-1] * self.dt, s[-1] * self.dt
            self._sum = float(s[-1])
        elif self._last is None:
            at = np.cumsum(np.concatenate(([0.0], 0.5 * (power[1:] + power[:-1])
                                           * np.diff(t))))
        else:
            t0, p0 = self._last
            seg = (0.5 * (power + np.concatenate(([p0], power[:-1])))
                   * np.diff(np.concatenate(([t0], t))))
            at = np.cumsum(np.concatenate(([self._sum], seg)))[1:]
        if self.rule != "rectangle":
            self._sum = float(at[-1])
        self._last = (float(t[-1]), float(power[-1]))
        self.t = np.concatenate([self.t, t])
        self.at = np.concatenate([self.at, at])

    def _integral(self, i: int) -> float:
        return float(self.at[i]) if i < len(self.at) else self.after

    def fill(self, steps: list[Step], final: bool = False) -> int:
        """Fill the energy of the steps whose samples are all in (every step when
        ``final``); returns how many steps are filled."""
        while self.filled < len(steps):
            s = steps[self.filled]
            t1 = s.t0 + s.T
            if not final and not (len(self.t) and self.t[-1] > t1):
                break
            a = int(np.searchsorted(self.t, s.t0, side="left"))
            if self.rule == "rectangle":
                b = int(np.searchsorted(self.t, t1, side="left"))
            else:
                b = int(np.searchsorted(self.t, t1, side="right")) - 1
            s.energy_input = self._integral(b) - self._integral(a)
            self.filled += 1
            keep = int(np.searchsorted(self.t, t1, side="left"))
            self.t, self.at = self.t[keep:], self.at[keep:]
        return self.filled


def fill_energy(steps: list[Step], t: np.ndarray, power: np.ndarray) -> None:
    """Step.energy_input of every step from all its samples at once (EnergyIntegral)."""
    e = EnergyIntegral()
    e.add(t, power)
    e.fill(steps, final=True)


def specific_resistance(steps: list[Step], p: Params) -> float:
    """SR = p / (M g V) over whole steps = sum(energy) / (M g sum(S))."""
    return (sum(s.energy_input for s in steps)
            / (p.total_mass(MODEL) * p.g * sum(s.S for s in steps)))


# -- walking from the default start ---------------------------------------------------
def run_walk(p: Params, duration: float, sample_dt: float = ENERGY_SAMPLE_DT,
             opts: Options | None = None, reading: str = "normal_force", *,
             sink=None, record: bool = True):
    """(WalkResult, System, u at the samples): walk from the default start, every
    step's energy_input filled. ``sink`` (reference_solver.stream) is handed the
    samples with u and the spring series, the events and the steps as the walk goes;
    ``record=False`` keeps no samples (WalkResult.samples and u None)."""
    sys = build_system(p, reading)
    opts = (opts or Options()).with_values(sample_dt=sample_dt)
    q, qd = default_start(MODEL, p)
    energy = EnergyIntegral()
    feed = Feed(sink) if sink is not None else None
    us: list[np.ndarray] = []

    def on_samples(t, q, qd, ff, events, steps, slide):
        u, power = input_power(sys, p, q, qd, ff, slide)
        energy.add(t, power)
        ready = energy.fill(steps)
        if record:
            us.append(u)
        if feed is not None:
            feed.chunk(t, q, qd, ff, *spring_series(sys, q, qd), u=u, events=events,
                       steps=steps, steps_ready=ready)
    r = walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0, t_end=duration, opts=opts,
             record=record, on_samples=on_samples)
    energy.fill(r.steps, final=True)
    if feed is not None:
        feed.finish(r.events, r.steps, r.failure)
    u = (np.concatenate(us) if us else np.zeros(0)) if record else None
    return r, sys, u


def simulate(p: Params, duration: float, reading: str = DEFAULT_READING,
             opts: Options | None = None, *, sink=None, keep_trajectory: bool = True) -> Run:
    """``simulate`` of the engine interface for VCRW3 (Run.trajectory with u); ``opts``,
    ``sink`` and ``keep_trajectory`` as in reference_solver.engine.simulate."""
    check_memory(MODEL, duration, 1.0 / ENERGY_SAMPLE_DT if keep_trajectory else None)
    wall = time.perf_counter()
    rec = Recorder() if keep_trajectory else None
    r, _, _ = run_walk(p, duration, opts=opts, reading=reading, sink=Tee(rec, sink),
                       record=False)
    traj = rec.trajectory(MODEL, "reference", r.events) if rec is not None else None
    return Run(MODEL, "reference", p.as_dict(MODEL), traj, r.steps, r.failure,
               float(r.t), time.perf_counter() - wall)


# -- the Poincare map over four steps -------------------------------------------------
def section_state(p: Params, z) -> tuple[np.ndarray, np.ndarray]:
    """Full post-impact state of reduced z: foot 4B at x = 0, foot 1A at x = d."""
    th, d, w = np.asarray(z[0:5], float), float(z[5]), np.asarray(z[6:11], float)
    L = p.L
    q, qd = np.zeros(15), np.zeros(15)
    g2 = -L * np.array([math.sin(th[3]), math.cos(th[3])])            # from foot 4B
    v2 = L * w[3] * np.array([-math.cos(th[3]), math.sin(th[3])])
    g1 = np.array([d + L * math.sin(th[0]), L * math.cos(th[0])])     # from foot 1A
    v1 = L * w[0] * np.array([math.cos(th[0]), -math.sin(th[0])])
    g5 = g1 + p.d5 * np.array([math.sin(th[4]), math.cos(th[4])])
    v5 = v1 + p.d5 * w[4] * np.array([math.cos(th[4]), -math.sin(th[4])])
    for b, (g, v) in enumerate((( g1, v1), (g2, v2), (g1, v1), (g2, v2), (g5, v5))):
        q[3 * b:3 * b + 3] = (g[0], g[1], th[b])
        qd[3 * b:3 * b + 3] = (v[0], v[1], w[b])
    return q, qd


def foot_x(sys: System, q, k: int) -> float:
    b = sys.foot_body[k]
    return float(q[3 * b] - sys.foot_r[k] * math.sin(q[3 * b + 2]))


def reduce(sys: System, q, qd, fore: int) -> np.ndarray:
    """Reduced state of a post-impact state whose fore foot is 1A (fore = 0) or 1B
    (fore = 4: relabelled by four spokes, theta_i - pi for the limbs)."""
    q = np.array(q, float)
    rear = (fore - 1) % 8
    d = foot_x(sys, q, fore) - foot_x(sys, q, rear)
    th = q[2::3].copy()
    if fore == 4:
        th[:4] -= math.pi
    th[:4] -= 2 * math.pi * math.floor((th[0] + math.pi) / (2 * math.pi))
    return np.concatenate([th, [d], np.asarray(qd, float)[2::3]])


def poincare(sys: System, p: Params, z, opts: Options | None = None) -> MapValue:
    """P(z): four steps from the section state z, relabelled back onto the section."""
    opts = opts or Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL)
    q, qd = section_state(p, z)
    r = walk(sys, p, q, qd, contacts=[(REAR, 0.0), (FORE, float(z[5]))], lead=FORE,
             t_end=(MAP_STEPS + 1) * STEP_TIMEOUT, stop_after=MAP_STEPS, opts=opts,
             open_step=True)
    if r.failure is not None or len(r.touchdowns) < MAP_STEPS:
        return MapValue(None, r.steps, r.failure or Failure(
            "timeout", r.t, len(r.steps), (), "fewer than four steps"))
    td = r.touchdowns[-1]
    if td.fore != 4 or td.rear != 3:
        return MapValue(None, r.steps, Failure(
            "flight", td.t, len(r.steps), (), "the fourth step did not end with 1B landing "
            "while 4A stood (off the Poincare section)"))
    if any(m != HELD for m in td.modes):
        return MapValue(None, r.steps, off_section_slide(td, len(r.steps)))
    return MapValue(reduce(sys, td.q, td.qd, 4), r.steps, None)


@dataclass
class Cycle3:
    """A fixed point of the 4-step map (see the module docstring)."""

    converged: bool
    z: np.ndarray | None = None
    multipliers: np.ndarray | None = None
    steps: list[Step] = field(default_factory=list)
    residual: float = math.inf
    iterations: int = 0
    failure: Failure | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def floquet_max(self) -> float | None:
        return None if self.multipliers is None else float(np.max(np.abs(self.multipliers)))

    @property
    def stable(self) -> bool:
        return self.converged and self.floquet_max is not None and self.floquet_max < 1.0


def warmup(p: Params, steps: int = WARMUP_STEPS, opts: Options | None = None,
           reading: str = "normal_force"):
    """Walk from the default start; (last section state reached, WalkResult)."""
    sys = build_system(p, reading)
    opts = opts or Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL)
    q, qd = default_start(MODEL, p)
    r = walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0,
             t_end=(steps + 2) * STEP_TIMEOUT, stop_after=steps, opts=opts)
    zs = [reduce(sys, td.q, td.qd, td.fore) for td in r.touchdowns
          if td.fore in (0, 4) and td.rear == (td.fore - 1) % 8]
    return (zs[-1] if zs else None), r


def find_cycle(p: Params, z0=None, multipliers: bool = True,
               opts: Options | None = None, reading: str = "normal_force") -> Cycle3:
    """Newton on P(z) = z from z0 (default: the state after WARMUP_STEPS steps from the
    default start), with the Floquet multipliers from a central-difference Jacobian."""
    sys = build_system(p, reading)
    opts = opts or Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL)
    if z0 is None:
        z0, r = warmup(p, opts=opts, reading=reading)
        if z0 is None or r.failure is not None:
            return Cycle3(False, failure=r.failure, steps=r.steps,
                          notes=["the walk from the default start failed during the "
                                 "warm-up"])
    z = np.array(z0, float)
    eye = np.eye(len(z))
    v = poincare(sys, p, z, opts)
    res = math.inf
    for it in range(NEWTON_MAX_IT + 1):
        if v.z is None:
            return Cycle3(False, z, failure=v.failure, steps=v.steps, iterations=it,
                          notes=[f"the map failed at Newton iteration {it}"])
        F = v.z - z
        res = float(np.max(np.abs(F)))
        if res < NEWTON_TOL:
            break
        if it == NEWTON_MAX_IT:
            return Cycle3(False, z, residual=res, iterations=it,
                          notes=[f"no convergence in {it} iterations (residual {res:.3g})"])
        Jm, _ = map_jacobian(lambda y: poincare(sys, p, y, opts), z, False, v.z)
        if Jm is None:
            return Cycle3(False, z, residual=res, iterations=it,
                          notes=["the map failed near the iterate"])
        try:
            dz = np.linalg.solve(Jm - eye, -F)
        except np.linalg.LinAlgError:
            return Cycle3(False, z, residual=res, iterations=it,
                          notes=["singular Newton matrix"])
        alpha = 1.0
        for _ in range(6):
            zt = z + alpha * dz
            vt = poincare(sys, p, zt, opts)
            if vt.z is not None and np.max(np.abs(vt.z - zt)) < res:
                break
            alpha *= 0.5
        z, v = zt, vt
    cyc = Cycle3(True, z, residual=res, iterations=it, steps=v.steps)
    if multipliers:
        Jm, _ = map_jacobian(lambda y: poincare(sys, p, y, opts), z, True)
        if Jm is None:
            cyc.notes.append("the map failed while differencing at the fixed point")
        else:
            ev = np.linalg.eigvals(Jm)
            cyc.multipliers = ev[np.argsort(-np.abs(ev))]
    return cyc


def cycle_steps(p: Params, z, sample_dt: float = ENERGY_SAMPLE_DT,
                reading: str = "normal_force",
                opts: Options | None = None) -> tuple[list[Step], dict]:
    """The cycle's four steps with energy_input, walked once more with samples
    (``opts``: those of the map, e.g. its friction law)."""
    sys = build_system(p, reading)
    q, qd = section_state(p, z)
    opts = (opts or Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL)).with_values(sample_dt=sample_dt)
    r = walk(sys, p, q, qd, contacts=[(REAR, 0.0), (FORE, float(z[5]))], lead=FORE,
             t_end=(MAP_STEPS + 1) * STEP_TIMEOUT, stop_after=MAP_STEPS, opts=opts,
             open_step=True, record=True)
    s = r.samples
    u, power = input_power(sys, p, s["q"], s["qd"], s["foot_force"], s["foot_slide"])
    fill_energy(r.steps, s["t"], power)
    return r.steps, dict(s, u=u)


def pair_difference(steps: list[Step]) -> float:
    """Largest relative difference of T and S between steps i and i + 2 of a 4-step
    cycle: zero would mean the descriptors repeat every two steps."""
    d = 0.0
    for a, b in ((0, 2), (1, 3)):
        d = max(d, abs(steps[a].T - steps[b].T) / steps[a].T,
                abs(steps[a].S - steps[b].S) / abs(steps[a].S))
    return d


# -- the engine interface --------------------------------------------------------------
#: The paper's averaging: 20 steps (five 4-step cycles) after 100 s of walking.
SETTLE_TIME, MEAN_STEPS = 100.0, 20


def preset_note(p: Params) -> str | None:
    """Which named VCRW3 preset ``p`` is (all its values equal), for GaitResult.notes."""
    from .params import PRESETS
    base = Params()
    for name, values in PRESETS[MODEL].items():
        if p == base.with_values(**values):
            return f"parameters: preset {name!r} ({', '.join(f'{k}={v:g}' for k, v in values.items())})"
    return None


def gait(p: Params, method: str = "cycle", opts: Options | None = None,
         reading: str = DEFAULT_READING) -> GaitResult:
    """VCRW3's steady gait: the 4-step cycle by Newton ("cycle") or the mean of
    MEAN_STEPS steps after SETTLE_TIME from the default start ("simulate")."""
    if method not in ("cycle", "simulate"):
        raise ValueError(f"unknown method {method!r}; known: cycle, simulate")
    wall = time.perf_counter()
    res = GaitResult(MODEL, "reference", method, p.as_dict(MODEL), [], period=MAP_STEPS)
    note = preset_note(p)
    if note:
        res.notes.append(note)
    res.notes.append(f"lift-off reading: {reading} (docs/vcrw3.md)")
    if method == "cycle":
        c = find_cycle(p, opts=opts, reading=reading)
        res.notes += c.notes
        if not c.converged:
            res.failure = c.failure or Failure("numerical", 0.0, 0, (), "; ".join(c.notes))
        else:
            res.steps, _ = cycle_steps(p, c.z, reading=reading, opts=opts)
            if c.multipliers is not None:
                res.multipliers = [complex(m) for m in c.multipliers]
                res.floquet_method = FLOQUET_METHOD
            res.notes.append(
                f"fixed point of the 4-step Poincare map (relabelling theta_i - pi, the "
                f"smallest symmetry of VCRW3), |P(z) - z| = {c.residual:.2g}; steps i and "
                f"i + 2 differ by {pair_difference(res.steps):.3g} (relative), so the "
                "gait does not repeat every two steps")
    else:
        sys = build_system(p, reading)
        q, qd = default_start(MODEL, p)
        o = opts or Options()
        r = walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0,
                 t_end=SETTLE_TIME + 2 * STEP_TIMEOUT, stop_after=1,
                 count_from=SETTLE_TIME, opts=o)
        if r.failure is not None or not r.touchdowns:
            res.failure = r.failure
        else:
            td = r.touchdowns[-1]
            contacts = [(k, x, m) for k, x, m in ((td.rear, td.x_rear, td.modes[0]),
                                                  (td.fore, td.x_fore, td.modes[1]))
                        if k >= 0 and m != FREE]
            # the recorded part restarts the clock (samples are taken at k sample_dt)
            r2 = walk(sys, p, td.q, td.qd, contacts=contacts, lead=td.fore,
                      t_end=(MEAN_STEPS + 1) * STEP_TIMEOUT, stop_after=MEAN_STEPS,
                      opts=o.with_values(sample_dt=ENERGY_SAMPLE_DT), record=True,
                      open_step=True)
            s = r2.samples
            _, power = input_power(sys, p, s["q"], s["qd"], s["foot_force"], s["foot_slide"])
            fill_energy(r2.steps, s["t"], power)
            for st in r2.steps:
                st.t0 += td.t
            res.steps, res.failure = r2.steps, r2.failure
            if res.failure is None:     # a walk that failed has no mean to speak of
                res.notes.append(f"mean of the {len(res.steps)} steps after {td.t:.4g} s "
                                 "from the default start")
    if res.failure is None and res.steps:
        res.sr = specific_resistance(res.steps, p)
    res.wall_time_s = time.perf_counter() - wall
    return res
