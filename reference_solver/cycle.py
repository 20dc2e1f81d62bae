"""The limit cycle directly: Poincare map at touchdown, Newton, Floquet multipliers.

Section: the state just after the impact of a touchdown (both feet held, before any
lift-off is decided). Relabelling by one spoke (docs/model.md "Period-1": new limb 1 = old
2, 2 = 3, 3 = 4, 4 = old 1 with theta - pi) brings every touchdown to the same form,
rear foot 1A, fore foot 2A; x is shifted so that 1A stands at x = 0, and all angles
by one multiple of 2 pi so that theta1 lies in (-pi, pi].

Reduced independent state on the section (the rest follows from the constraints:
both feet on the floor with zero velocity, G1 = G3, G2 = G4, VCRW1's locks):

* VCRW2, 9 numbers: z = (theta1, theta2, theta3, theta4, d, theta1', theta2',
  theta3', theta4'), d = x of foot 2A minus x of foot 1A (the foot separation);
* VCRW1, 5 numbers: z = (theta1, theta2, d, theta1', theta2') (theta3 = theta1 - pi/2,
  theta4 = theta2 - pi/2).

The map P_n takes z through n steps (``hybrid.walk``, the same code as a simulation,
so flags and failures are the same) and relabels n times. Newton solves
P_n(z) = z with a forward-difference Jacobian; the Floquet multipliers are the
eigenvalues of a central-difference Jacobian of P_n at the fixed point. The period is
found, not assumed: n = 1, then 2, then 4.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .dynamics import HELD, MODE_TEXT, System, build_system
from .geometry import SPOKES, default_start
from .hybrid import STEP_TIMEOUT, Options, walk
from .params import Params
from .records import Failure, Step

#: Newton stops when max |P_n(z) - z| falls below this (rad, m, rad/s mixed) ...
NEWTON_TOL = 1e-10
#: ... or gives up after this many iterations, or when the residual has not halved
#: over the last NEWTON_STALL iterations.
NEWTON_MAX_IT, NEWTON_STALL = 12, 4
#: Finite-difference step of the Jacobians, relative to max(1, |z_j|).
FD_STEP = 1e-6
#: Integrator tolerances for the map (tighter than a plain simulation: the
#: Jacobian is a difference quotient of map values).
CYCLE_RTOL, CYCLE_ATOL = 1e-11, 1e-13
#: Steps walked from the default start to find a first guess.
WARMUP_STEPS = 20
#: Periods tried, in order.
PERIODS = (1, 2, 4)


def reduced_size(model: str) -> int:
    return 5 if model == "vcrw1" else 9


def reduced_names(model: str) -> tuple[str, ...]:
    if model == "vcrw1":
        return ("theta1", "theta2", "d", "theta1'", "theta2'")
    return ("theta1", "theta2", "theta3", "theta4", "d",
            "theta1'", "theta2'", "theta3'", "theta4'")


def _angles(model, z):
    if model == "vcrw1":
        th = np.array([z[0], z[1], z[0] - math.pi / 2, z[1] - math.pi / 2])
        w = np.array([z[3], z[4], z[3], z[4]])
        return th, w, z[2]
    return np.asarray(z[0:4], float), np.asarray(z[5:9], float), z[4]


def section_state(model: str, p: Params, z) -> tuple[np.ndarray, np.ndarray]:
    """Full post-impact state (q, qd) of reduced state z: foot 1A at x = 0, 2A at d."""
    th, w, d = _angles(model, z)
    q, qd = np.zeros(12), np.zeros(12)
    L = p.L
    for limb, frame_foot in ((0, 0), (1, 1), (2, 0), (3, 1)):
        foot_x = 0.0 if frame_foot == 0 else d
        stance = frame_foot        # limb 1 (frame 1) or limb 2 (frame 2) holds the foot
        ts, ws = th[stance], w[stance]
        gx, gz = foot_x + L * math.sin(ts), L * math.cos(ts)
        q[3 * limb:3 * limb + 3] = (gx, gz, th[limb])
        qd[3 * limb:3 * limb + 3] = (L * math.cos(ts) * ws, -L * math.sin(ts) * ws, w[limb])
    return q, qd


def relabel(q, qd, times: int = 1):
    """Relabel the limbs by ``times`` spokes (docs/model.md): spoke j becomes spoke j - 1."""
    q, qd = np.array(q, float), np.array(qd, float)
    for _ in range(times % 8):
        q = np.concatenate([q[3:12], q[0:3]])
        qd = np.concatenate([qd[3:12], qd[0:3]])
        q[11] -= math.pi
    return q, qd


def reduce(model: str, p: Params, q, qd) -> np.ndarray:
    """Reduced state of a post-impact state standing on 1A (rear) and 2A (fore)."""
    q = np.array(q, float)
    x1a = q[0] - p.L * math.sin(q[2])
    x2a = q[3] - p.L * math.sin(q[5])
    wrap = 2 * math.pi * math.floor((q[2] + math.pi) / (2 * math.pi))
    th = q[2::3] - wrap
    w = np.asarray(qd)[2::3]
    d = x2a - x1a
    if model == "vcrw1":
        return np.array([th[0], th[1], d, w[0], w[1]])
    return np.concatenate([th, [d], w])


def touchdown_to_reduced(model, p, td) -> np.ndarray | None:
    """Reduced state of a ``hybrid.Touchdown`` (rear spoke r -> relabel r times);
    None for a landing from a flight (no rear foot held: off the section)."""
    if td.rear < 0:
        return None
    q, qd = relabel(td.q, td.qd, td.rear)
    return reduce(model, p, q, qd)


@dataclass
class MapValue:
    z: np.ndarray | None
    steps: list[Step]
    failure: Failure | None
    max_dip: float = 0.0      # deepest a released foot went below the floor [m]


def poincare(sys: System, p: Params, z, n: int = 1, opts: Options | None = None) -> MapValue:
    """P_n(z): n steps from the section state z, relabelled back onto the section."""
    opts = opts or Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL)
    q, qd = section_state(sys.model, p, z)
    d = float(_angles(sys.model, z)[2])
    r = walk(sys, p, q, qd, contacts=[(0, 0.0), (1, d)], lead=1,
             t_end=(n + 1) * STEP_TIMEOUT, stop_after=n, opts=opts, open_step=True)
    if r.failure is not None or len(r.touchdowns) < n:
        return MapValue(None, r.steps, r.failure)
    td = r.touchdowns[-1]
    if td.rear < 0:
        return MapValue(None, r.steps, Failure(
            "flight", td.t, len(r.steps), (), "the step ended by a landing from a flight, "
            "off the Poincare section (no rear foot held)"))
    if any(m != HELD for m in td.modes):
        return MapValue(None, r.steps, off_section_slide(td, len(r.steps)))
    q1, qd1 = relabel(td.q, td.qd, td.rear)
    return MapValue(reduce(sys.model, p, q1, qd1), r.steps, None, r.max_dip)


def off_section_slide(td, steps: int) -> Failure:
    """A touchdown (Coulomb friction) after which a foot slides or has left: the
    section holds both feet still, so the map has no value there."""
    which = " and ".join(f"{SPOKES[k]} {MODE_TEXT[m]}" for k, m in zip((td.rear, td.fore),
                                                                       td.modes) if m != HELD)
    return Failure("slip", td.t, steps, (), f"after the touchdown of {SPOKES[td.fore]}, "
                   f"{which}: off the Poincare section, which holds both feet (use method "
                   "'simulate')")


def map_jacobian(pmap, z, central: bool, f0=None):
    """Finite-difference Jacobian of a Poincare map ``pmap(z) -> MapValue``: forward
    differences against ``f0`` = P(z) for Newton, central ones for the multipliers.
    Returns (J, None), or (None, failure) when a perturbed state leaves the section."""
    m = len(z)
    Jm = np.empty((m, m))
    for j in range(m):
        e = FD_STEP * max(1.0, abs(z[j]))
        zp = z.copy()
        zp[j] += e
        vp = pmap(zp)
        if vp.z is None:
            return None, vp.failure
        if central:
            zm = z.copy()
            zm[j] -= e
            vm = pmap(zm)
            if vm.z is None:
                return None, vm.failure
            Jm[:, j] = (vp.z - vm.z) / (2 * e)
        else:
            Jm[:, j] = (vp.z - f0) / e
    return Jm, None


@dataclass
class Cycle:
    """A fixed point of P_period: the limit cycle's state just after a touchdown."""

    model: str
    converged: bool
    period: int
    z: np.ndarray | None = None                 # reduced state (see module docstring)
    q: np.ndarray | None = None                 # full post-impact state, 1A at x = 0
    qd: np.ndarray | None = None
    multipliers: np.ndarray | None = None       # Floquet multipliers (eigenvalues)
    jacobian: np.ndarray | None = None          # DP_period at z
    steps: list[Step] = field(default_factory=list)
    residual: float = math.inf
    iterations: int = 0
    failure: Failure | None = None
    notes: list[str] = field(default_factory=list)
    max_dip: float = 0.0                        # released feet below the floor [m]

    @property
    def floquet_max(self) -> float | None:
        return None if self.multipliers is None else float(np.max(np.abs(self.multipliers)))


def newton(sys: System, p: Params, z0, n: int, opts: Options | None = None,
           multipliers: bool = True) -> Cycle:
    """Newton on P_n(z) = z from z0."""
    opts = opts or Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL)
    z = np.array(z0, float)
    eye = np.eye(len(z))
    res = math.inf
    history = []
    v = poincare(sys, p, z, n, opts)
    for it in range(NEWTON_MAX_IT + 1):
        if v.z is None:
            return Cycle(sys.model, False, n, z, failure=v.failure, iterations=it,
                         steps=v.steps, notes=[f"period {n}: the map failed at iteration {it}"])
        F = v.z - z
        res = float(np.max(np.abs(F)))
        if res < NEWTON_TOL:
            break
        history.append(res)
        stalled = len(history) > NEWTON_STALL and res > 0.5 * history[-1 - NEWTON_STALL]
        if it == NEWTON_MAX_IT or stalled:
            return Cycle(sys.model, False, n, z, residual=res, iterations=it,
                         notes=[f"period {n}: no convergence in {it} iterations "
                                f"(residual {res:.3g}{', stalled' if stalled else ''})"])
        Jm, fail = map_jacobian(lambda y: poincare(sys, p, y, n, opts), z, False, v.z)
        if Jm is None:
            return Cycle(sys.model, False, n, z, failure=fail, iterations=it,
                         notes=[f"period {n}: the map failed near the iterate"])
        try:
            dz = np.linalg.solve(Jm - eye, -F)
        except np.linalg.LinAlgError:
            return Cycle(sys.model, False, n, z, residual=res, iterations=it,
                         notes=[f"period {n}: singular Newton matrix"])
        alpha = 1.0
        for _ in range(5):                 # damped step: accept the first that helps
            zt = z + alpha * dz
            vt = poincare(sys, p, zt, n, opts)
            if vt.z is not None and np.max(np.abs(vt.z - zt)) < res:
                break
            alpha *= 0.5
        z, v = zt, vt
    cyc = Cycle(sys.model, True, n, z, residual=res, iterations=it, steps=v.steps,
                max_dip=v.max_dip)
    cyc.q, cyc.qd = section_state(sys.model, p, z)
    if multipliers:
        Jm, fail = map_jacobian(lambda y: poincare(sys, p, y, n, opts), z, True)
        if Jm is not None:
            cyc.jacobian = Jm
            ev = np.linalg.eigvals(Jm)
            cyc.multipliers = ev[np.argsort(-np.abs(ev))]
        else:
            cyc.notes.append("the map failed while differencing at the fixed point")
    return cyc


def warmup(sys: System, p: Params, steps: int = WARMUP_STEPS, opts: Options | None = None):
    """Walk from the default start; (reduced states of its touchdowns, WalkResult)."""
    opts = opts or Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL)
    q, qd = default_start(sys.model, p)
    r = walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0,
             t_end=(steps + 2) * STEP_TIMEOUT, stop_after=steps, opts=opts)
    zs = [touchdown_to_reduced(sys.model, p, td) for td in r.touchdowns]
    return zs, r


def find_cycle(model: str, p: Params, z0=None, period: int | None = None,
               opts: Options | None = None) -> Cycle:
    """The limit cycle of ``model`` at ``p``.

    z0: a first guess (e.g. a converged neighbour's ``Cycle.z``); without it, the
    touchdown after ``WARMUP_STEPS`` steps from the default start. period: try only
    this period (else 1, 2, 4 in turn). A walk that fails during the warm-up gives a
    Cycle with ``failure`` set and converged False.
    """
    sys = build_system(model, p)
    notes = []
    if z0 is None:
        zs, r = warmup(sys, p, opts=opts)
        if r.failure is not None or not zs:
            return Cycle(model, False, period or 1, failure=r.failure,
                         notes=["the walk from the default start failed before the "
                                "warm-up ended"])
        z0 = zs[-1]
        if z0 is None:
            return Cycle(model, False, period or 1, failure=Failure(
                "flight", r.touchdowns[-1].t, len(r.steps), (),
                "the gait from the default start lands from a flight phase, off the "
                "touchdown section (which holds the rear foot); use method 'simulate'"))
    tried = [period] if period else list(PERIODS)
    last = None
    for n in tried:
        c = newton(sys, p, z0, n, opts)
        if c.converged:
            c.notes = notes + c.notes
            return c
        notes += c.notes
        last = c
    last.notes = notes
    if last.failure is None:
        last.failure = Failure("numerical", 0.0, 0, (), "Newton on the Poincare map did "
                               f"not converge for period(s) {', '.join(map(str, tried))}: "
                               + "; ".join(notes))
    return last
