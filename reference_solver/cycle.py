"""The limit cycle directly: Poincare map at touchdown, Newton, Floquet multipliers.

Section: the state just after the impact of a touchdown (both feet held, before any
lift-off is decided; rw8: the fore foot alone, see below). Relabelling by one spoke
(docs/model.md "Period-1": new limb 1 = old 2, 2 = 3, 3 = 4, 4 = old 1 with theta - pi)
brings every touchdown to the same form, rear foot 1A, fore foot 2A; x is shifted so
that 1A stands at x = 0, and all angles by one multiple of 2 pi so that theta1 lies in
(-pi, pi].

Reduced independent state on the section (the rest follows from the constraints:
both feet on the floor with zero velocity, G1 = G3, G2 = G4, VCRW1's locks):

* VCRW2, 9 numbers: z = (theta1, theta2, theta3, theta4, d, theta1', theta2',
  theta3', theta4'), d = x of foot 2A minus x of foot 1A (the foot separation);
* VCRW1, 5 numbers: z = (theta1, theta2, d, theta1', theta2') (theta3 = theta1 - pi/2,
  theta4 = theta2 - pi/2);
* tw4, 17 numbers: z = (theta1, theta2, d, x3, z3, theta3, x4, z4, theta4, theta1',
  theta2', x3', z3', theta3', x4', z4', theta4'): limbs 1 and 2 stand on the held feet,
  limbs 3 and 4 are free bodies (x relative to foot 1A);
* rw8, 1 number: z = (theta1',). Its unilateral impact releases the rear foot at once
  (docs/rw8.md: held, the two feet of one rigid body would stop it dead), so its
  section holds the fore foot 2A alone (SECTION_MODES). Both feet touch the floor there
  and the wheel is rigid, so its pose is fixed (theta1 = pi/8, d = 2 L sin(pi/8)) and
  it turns about 2A.

The map P_n takes z through n steps (``hybrid.walk``, the same code as a simulation,
so flags and failures are the same) and relabels n times. Newton solves
P_n(z) = z with a forward-difference Jacobian; the Floquet multipliers are the
eigenvalues of a central-difference Jacobian of P_n at the fixed point.

Trusting the answer near bifurcations:

* The period is found, not assumed (n = 1, then 2, then 4), and it is the minimal
  one: a fixed point of P_n with P_k(z) = z for a divisor k of n (to PERIOD_TOL) is
  the period-k orbit (Newton on P_2 started near a period-1 orbit converges to it),
  and is solved again as such.
* Stability is checked: a cycle with a multiplier outside the unit circle says so in
  its notes. Past a period doubling (a real multiplier through -1) the period-1
  orbit still exists but is unstable; the stable period-2 orbit that branches off
  it (started from the warm-up's state, then from the unstable orbit pushed along
  the flip's eigenvector) is reported instead, up to period 4.
* P is only piecewise smooth: its steps change contact mode where the double support
  shrinks to zero length (flag ``immediate_liftoff``) or another flag appears. A
  central-difference stencil whose evaluations differ from the fixed point in their
  steps' flags straddles such a border; the multipliers are then taken one-sided on
  each side (``Floquet``): from differences that stay in the cycle's own mode, and
  from differences that stay in the mode across the border, at the nearest
  evaluation there. ``Cycle.floquet`` and the notes say which.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .dynamics import FREE, HELD, MODE_TEXT, System, build_system
from .geometry import NOMINAL_OFFSETS, SPOKES, default_start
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
#: Steps walked from the default start to find a first guess; where Newton fails from
#: there, a longer walk (slow transients near the band's edges take hundreds of steps)
#: gives a second guess, or the walk's own failure.
WARMUP_STEPS, LONG_WARMUP_STEPS = 20, 300
#: Periods tried, in order.
PERIODS = (1, 2, 4)
#: A fixed point of P_n is one of P_k (k dividing n) when max |P_k(z) - z| is below
#: this: far above what Newton leaves on a period-k orbit (NEWTON_TOL / |1 + lambda|,
#: below 1e-8 unless a multiplier is within 0.01 of -1), far below the distance
#: between the points of any period-2 orbit that can be told from a period-1 one.
PERIOD_TOL = 1e-7
#: Distances from an unstable orbit along the flip's eigenvector where Newton looks
#: for the period-2 orbit that branches off it (max-norm of the reduced state): the
#: doubled orbit's size grows as the root of the distance past the flip.
FLIP_OFFSETS = (1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
#: Periods of the map walked from there before Newton (an attracting doubled orbit
#: draws the state in; the flip itself repels it by |lambda| per period).
FLIP_ITERATES = 20


#: Names of the reduced state on the section, per model (module docstring).
_REDUCED = {
    "vcrw1": ("theta1", "theta2", "d", "theta1'", "theta2'"),
    "vcrw2": ("theta1", "theta2", "theta3", "theta4", "d",
              "theta1'", "theta2'", "theta3'", "theta4'"),
    "tw4": ("theta1", "theta2", "d", "x3", "z3", "theta3", "x4", "z4", "theta4",
            "theta1'", "theta2'", "x3'", "z3'", "theta3'", "x4'", "z4'", "theta4'"),
    "rw8": ("theta1'",),
}
#: The feet's modes (rear, fore) just after the impact on the section: both held,
#: except rw8's (the rear foot released; module docstring).
SECTION_MODES = {"rw8": (FREE, HELD)}
#: rw8's limb 1 on its section: half the angle between neighbouring spokes [rad].
_RW8_THETA1 = math.pi / 8


def reduced_size(model: str) -> int:
    return len(_REDUCED[model])


def reduced_names(model: str) -> tuple[str, ...]:
    return _REDUCED[model]


def _angles(model, p, z):
    """(limb angles, limb rates, d) of the limbs the section determines by rotation about
    a held foot (all four for VCRW1/2 and rw8, limbs 1 and 2 for tw4)."""
    if model == "rw8":
        th = _RW8_THETA1 - np.asarray(NOMINAL_OFFSETS)
        return th, np.full(4, z[0]), 2 * p.L * math.sin(_RW8_THETA1)
    if model == "vcrw1":
        th = np.array([z[0], z[1], z[0] - math.pi / 2, z[1] - math.pi / 2])
        w = np.array([z[3], z[4], z[3], z[4]])
        return th, w, z[2]
    if model == "tw4":
        return (np.array([z[0], z[1]]), np.array([z[9], z[10]]), z[2])
    return np.asarray(z[0:4], float), np.asarray(z[5:9], float), z[4]


def foot_separation(model: str, p: Params, z) -> float:
    """d of a reduced state: x of the fore foot 2A minus x of the rear foot 1A [m]."""
    return float(_angles(model, p, z)[2])


def section_state(model: str, p: Params, z) -> tuple[np.ndarray, np.ndarray]:
    """Full post-impact state (q, qd) of reduced state z: foot 1A at x = 0, 2A at d.

    Limbs in a frame with a held foot turn about it: frame 1 (limbs 1, 3) about 1A,
    frame 2 (limbs 2, 4) about 2A (rw8's one body about 2A, the foot it holds); tw4's
    limbs 3 and 4 are free and given outright."""
    th, w, d = _angles(model, p, z)
    q, qd = np.zeros(12), np.zeros(12)
    L = p.L
    held = {"tw4": ((0, 0), (1, 1)), "rw8": ((0, 1), (1, 1), (2, 1), (3, 1))}.get(
        model, ((0, 0), (1, 1), (2, 0), (3, 1)))
    for limb, stance in held:
        foot_x = 0.0 if stance == 0 else d
        ts, ws = th[stance], w[stance]
        gx, gz = foot_x + L * math.sin(ts), L * math.cos(ts)
        q[3 * limb:3 * limb + 3] = (gx, gz, th[limb])
        qd[3 * limb:3 * limb + 3] = (L * math.cos(ts) * ws, -L * math.sin(ts) * ws, w[limb])
    if model == "tw4":
        q[6:12] = z[3:9]
        qd[6:8], qd[8] = z[11:13], z[13]
        qd[9:11], qd[11] = z[14:16], z[16]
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
    """Reduced state of a post-impact state standing on 1A (rear) and 2A (fore) (rw8:
    its feet there, 2A held)."""
    q = np.array(q, float)
    qd = np.asarray(qd, float)
    x1a = q[0] - p.L * math.sin(q[2])
    x2a = q[3] - p.L * math.sin(q[5])
    wrap = 2 * math.pi * math.floor((q[2] + math.pi) / (2 * math.pi))
    th = q[2::3] - wrap
    w = qd[2::3]
    d = x2a - x1a
    if model == "vcrw1":
        return np.array([th[0], th[1], d, w[0], w[1]])
    if model == "rw8":
        return np.array([w[0]])
    if model == "tw4":
        free = [(q[3 * i] - x1a, q[3 * i + 1], th[i]) for i in (2, 3)]
        return np.array([th[0], th[1], d, *free[0], *free[1],
                         w[0], w[1], *qd[6:9], *qd[9:12]])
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

    @property
    def mode(self) -> tuple:
        """The contact-mode sequence of the steps walked: each step's flags."""
        return tuple(tuple(sorted(s.flags)) for s in self.steps)


def walk_from_section(sys: System, p: Params, z, n: int = 1, opts: Options | None = None,
                      record: bool = False):
    """``hybrid.walk`` through n steps from the section state z (a WalkResult; with
    ``record``, its samples, the touchdown that ends the last step included)."""
    opts = opts or Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL)
    q, qd = section_state(sys.model, p, z)
    d = foot_separation(sys.model, p, z)
    held = [(1, d)] if section_modes(sys.model)[0] == FREE else [(0, 0.0), (1, d)]
    return walk(sys, p, q, qd, contacts=held, lead=1,
                t_end=(n + 1) * STEP_TIMEOUT, stop_after=n, opts=opts, open_step=True,
                record=record)


def poincare(sys: System, p: Params, z, n: int = 1, opts: Options | None = None) -> MapValue:
    """P_n(z): n steps from the section state z, relabelled back onto the section."""
    r = walk_from_section(sys, p, z, n, opts)
    if r.failure is not None or len(r.touchdowns) < n:
        return MapValue(None, r.steps, r.failure)
    td = r.touchdowns[-1]
    if td.rear < 0:
        return MapValue(None, r.steps, Failure(
            "flight", td.t, len(r.steps), (), "the step ended by a landing from a flight, "
            "off the Poincare section (no rear foot held)"))
    if tuple(td.modes) != section_modes(sys.model):
        return MapValue(None, r.steps, off_section_slide(td, len(r.steps),
                                                         section_modes(sys.model)))
    q1, qd1 = relabel(td.q, td.qd, td.rear)
    return MapValue(reduce(sys.model, p, q1, qd1), r.steps, None, r.max_dip)


def section_modes(model: str) -> tuple[int, int]:
    """The (rear, fore) modes of the feet just after the impact on ``model``'s section."""
    return SECTION_MODES.get(model, (HELD, HELD))


def off_section_slide(td, steps: int, expected=(HELD, HELD)) -> Failure:
    """A touchdown after which the feet are not in the section's modes ``expected`` (a
    foot slides under Coulomb friction, or has left): the map has no value there."""
    which = " and ".join(f"{SPOKES[k]} {MODE_TEXT[m]}" for k, m, e in
                         zip((td.rear, td.fore), td.modes, expected) if m != e)
    held = " and ".join(f"the {side} foot {MODE_TEXT[e]}"
                        for side, e in zip(("rear", "fore"), expected))
    return Failure("slip", td.t, steps, (), f"after the touchdown of {SPOKES[td.fore]}, "
                   f"{which}: off the Poincare section ({held}; use method 'simulate')")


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
class Floquet:
    """Floquet multipliers of a fixed point, and how they were taken.

    method "central": every column of the Jacobian by central differences. method
    "one-sided": the stencil crossed a contact-mode border along ``crossed`` (names of
    the reduced state); ``multipliers`` come from differences within the cycle's own
    mode ``mode``, ``across`` from differences within the mode across the border
    ``across_mode`` (None when no such stencil fits there).
    """

    multipliers: np.ndarray
    jacobian: np.ndarray
    method: str = "central"
    crossed: tuple[str, ...] = ()
    mode: tuple = ()
    across: np.ndarray | None = None
    across_mode: tuple = ()

    def note(self) -> str:
        if self.method == "central":
            return "Floquet multipliers by central differences"
        text = (f"Floquet multipliers one-sided: the difference stencil crosses a "
                f"contact-mode border along {', '.join(self.crossed)} (steps' flags "
                f"{_mode_text(self.mode)} here, {_mode_text(self.across_mode)} across); "
                f"max |multiplier| {_spectral_radius(self.multipliers):.6g} on this side")
        if self.across is None:
            return text + ", none across (no one-sided stencil fits there)"
        return text + f", {_spectral_radius(self.across):.6g} across"


def _mode_text(mode: tuple) -> str:
    return "[" + "; ".join(",".join(flags) or "none" for flags in mode) + "]"


def _spectral_radius(ev) -> float:
    return float(np.max(np.abs(ev)))


def _sorted_eigenvalues(Jm) -> np.ndarray:
    ev = np.linalg.eigvals(Jm)
    return ev[np.argsort(-np.abs(ev))]


def _one_sided_jacobian(pmap, z, centre: MapValue, mode: tuple, known=None):
    """Jacobian of the smooth piece of P that holds ``mode``, at z (whose value is
    ``centre``): per column central differences where both z +- e stay in ``mode``,
    else the one-sided difference on the side that does. ``known``: map values
    already evaluated, {(column, sign): MapValue}. Returns (J, crossings, failure):
    crossings lists (column, sign, MapValue) of the evaluations outside ``mode``; J is
    None where a column has no evaluation in ``mode`` (or the map failed)."""
    m = len(z)
    Jm = np.empty((m, m))
    crossings = []
    known = known or {}
    for j in range(m):
        e = FD_STEP * max(1.0, abs(z[j]))
        vals = {}
        for sign in (1, -1):
            v = known.get((j, sign))
            if v is None:
                zs = z.copy()
                zs[j] += sign * e
                v = pmap(zs)
            if v.z is None:
                return None, crossings, v.failure
            vals[sign] = v
        inside = {sign: vals[sign].mode == mode for sign in (1, -1)}
        for sign in (1, -1):
            if not inside[sign]:
                crossings.append((j, sign, vals[sign]))
        if inside[1] and inside[-1]:
            Jm[:, j] = (vals[1].z - vals[-1].z) / (2 * e)
        elif inside[1]:
            Jm[:, j] = (vals[1].z - centre.z) / e
        elif inside[-1]:
            Jm[:, j] = (centre.z - vals[-1].z) / e
        else:
            return None, crossings, None
    return Jm, crossings, None


def floquet(pmap, z, centre: MapValue, names: tuple[str, ...]):
    """The multipliers of the fixed point z of ``pmap`` (``centre`` = pmap(z)), with the
    contact-mode border handling of the module docstring. Returns (Floquet, None), or
    (None, failure) when a perturbed state leaves the section."""
    z = np.asarray(z, float)
    Jm, crossings, fail = _one_sided_jacobian(pmap, z, centre, centre.mode)
    if Jm is None and fail is not None:
        return None, fail
    if not crossings:
        return Floquet(_sorted_eigenvalues(Jm), Jm), None
    if Jm is None:          # both sides of some column leave the mode: no stencil fits
        return None, Failure("numerical", 0.0, 0, (), "the fixed point lies on a "
                             "contact-mode border in every direction of some coordinate: "
                             "no one-sided difference stencil fits")
    crossed = tuple(dict.fromkeys(names[j] for j, _, _ in crossings))
    # the other side: a stencil around the nearest evaluation across the border
    j, sign, v_b = crossings[0]
    e = FD_STEP * max(1.0, abs(z[j]))
    z_b = z.copy()
    z_b[j] += sign * e
    J_b, _, _ = _one_sided_jacobian(pmap, z_b, v_b, v_b.mode, known={(j, -sign): centre})
    return Floquet(_sorted_eigenvalues(Jm), Jm, "one-sided", crossed, centre.mode,
                   None if J_b is None else _sorted_eigenvalues(J_b), v_b.mode), None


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
    floquet: Floquet | None = None              # how the multipliers were taken

    @property
    def floquet_max(self) -> float | None:
        return None if self.multipliers is None else _spectral_radius(self.multipliers)

    @property
    def stable(self) -> bool:
        """Converged, with every multiplier inside the unit circle (on both sides of a
        contact-mode border the stencil crossed)."""
        if not self.converged or self.floquet_max is None or self.floquet_max >= 1.0:
            return False
        across = None if self.floquet is None else self.floquet.across
        return across is None or _spectral_radius(across) < 1.0

    @property
    def flip(self) -> bool:
        """A real multiplier below -1: past a period doubling."""
        return self.multipliers is not None and any(
            abs(m.imag) < 1e-9 and m.real < -1.0 for m in np.asarray(self.multipliers, complex))


class ReturnMap:
    """P_n of a walker at p: ``pmap(z, n) -> MapValue``. The solvers below take any
    object with this call and ``model``/``names`` (tests drive them with synthetic
    maps whose bifurcations are known in closed form)."""

    def __init__(self, sys: System, p: Params, opts: Options | None = None):
        self.sys, self.p = sys, p
        self.opts = opts or Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL)
        self.model = sys.model
        self.names = reduced_names(sys.model)

    def __call__(self, z, n: int = 1) -> MapValue:
        return poincare(self.sys, self.p, z, n, self.opts)


def newton(sys: System, p: Params, z0, n: int, opts: Options | None = None,
           multipliers: bool = True) -> Cycle:
    """Newton on P_n(z) = z from z0 (no period or stability checks: ``find_cycle``)."""
    c = solve(ReturnMap(sys, p, opts), z0, n, multipliers)
    if c.converged:
        c.q, c.qd = section_state(sys.model, p, c.z)
    return c


def solve(pmap, z0, n: int, multipliers: bool = True) -> Cycle:
    """Newton on pmap(z, n) = z from z0, and the Floquet multipliers at the answer."""
    z = np.array(z0, float)
    eye = np.eye(len(z))
    res = math.inf
    history = []
    v = pmap(z, n)
    for it in range(NEWTON_MAX_IT + 1):
        if v.z is None:
            return Cycle(pmap.model, False, n, z, failure=v.failure, iterations=it,
                         steps=v.steps, notes=[f"period {n}: the map failed at iteration {it}"])
        F = v.z - z
        res = float(np.max(np.abs(F)))
        if res < NEWTON_TOL:
            break
        history.append(res)
        stalled = len(history) > NEWTON_STALL and res > 0.5 * history[-1 - NEWTON_STALL]
        if it == NEWTON_MAX_IT or stalled:
            return Cycle(pmap.model, False, n, z, residual=res, iterations=it,
                         notes=[f"period {n}: no convergence in {it} iterations "
                                f"(residual {res:.3g}{', stalled' if stalled else ''})"])
        Jm, fail = map_jacobian(lambda y: pmap(y, n), z, False, v.z)
        if Jm is None:
            return Cycle(pmap.model, False, n, z, failure=fail, iterations=it,
                         notes=[f"period {n}: the map failed near the iterate"])
        try:
            dz = np.linalg.solve(Jm - eye, -F)
        except np.linalg.LinAlgError:
            return Cycle(pmap.model, False, n, z, residual=res, iterations=it,
                         notes=[f"period {n}: singular Newton matrix"])
        alpha = 1.0
        for _ in range(5):                 # damped step: accept the first that helps
            zt = z + alpha * dz
            vt = pmap(zt, n)
            if vt.z is not None and np.max(np.abs(vt.z - zt)) < res:
                break
            alpha *= 0.5
        z, v = zt, vt
    cyc = Cycle(pmap.model, True, n, z, residual=res, iterations=it, steps=v.steps,
                max_dip=v.max_dip)
    if multipliers:
        fl, fail = floquet(lambda y: pmap(y, n), z, v, pmap.names)
        if fl is not None:
            cyc.floquet, cyc.jacobian, cyc.multipliers = fl, fl.jacobian, fl.multipliers
            if fl.method != "central":
                cyc.notes.append(fl.note())
        else:
            cyc.notes.append("the map failed while differencing at the fixed point"
                             + (f" ({fail.detail})" if fail is not None and fail.detail else ""))
    return cyc


def minimal_period(pmap, z, n: int) -> int:
    """The smallest k dividing n with max |P_k(z) - z| < PERIOD_TOL (n itself if none)."""
    for k in range(1, n):
        if n % k == 0:
            v = pmap(z, k)
            if v.z is not None and float(np.max(np.abs(v.z - z))) < PERIOD_TOL:
                return k
    return n


def solve_minimal(pmap, z0, n: int) -> Cycle:
    """Newton on P_n from z0; a fixed point of smaller minimal period k is solved again
    on P_k, so that its period, steps and multipliers are those of the orbit itself."""
    c = solve(pmap, z0, n)
    if not c.converged:
        return c
    k = minimal_period(pmap, c.z, n)
    if k == n:
        return c
    ck = solve(pmap, c.z, k)
    note = (f"Newton on the {n}-step map converged to an orbit of minimal period {k} "
            f"(|P_{k}(z) - z| < {PERIOD_TOL:g})")
    if not ck.converged:        # not seen: a true period-k orbit converges at once
        c.notes.append(note + f", but Newton on P_{k} from it failed: {'; '.join(ck.notes)}")
        return c
    ck.notes = [note] + ck.notes
    return ck


def _flip_multiplier(c: Cycle) -> float:
    return float(min(np.asarray(c.multipliers, complex), key=lambda m: m.real).real)


def _doubled(pmap, c: Cycle, z0) -> Cycle | None:
    """The stable orbit of period 2 c.period branching off the flipped cycle c, or
    None. Newton on P_{2n} from: z0 (the warm-up's state, near an attracting orbit),
    the state FLIP_ITERATES periods after c.z pushed along the flip's eigenvector (it
    approaches an attracting doubled orbit), and c.z pushed either way by each of
    FLIP_OFFSETS."""
    n = 2 * c.period
    ev, vec = np.linalg.eig(c.jacobian)
    flip = int(np.argmin(np.where((np.abs(ev.imag) < 1e-9) & (ev.real < -1.0), ev.real,
                                  np.inf)))
    v = np.real(vec[:, flip])
    v = v / np.max(np.abs(v))
    starts = [] if z0 is None else [np.asarray(z0, float)]
    w = pmap(c.z + FLIP_OFFSETS[0] * v, n * FLIP_ITERATES)
    if w.z is not None:
        starts.append(w.z)
    starts += [c.z + sign * offset * v for offset in FLIP_OFFSETS for sign in (1, -1)]
    for start in starts:
        d = solve(pmap, start, n)
        if d.converged and d.stable and minimal_period(pmap, d.z, n) == n:
            return d
    return None


def follow_doubling(pmap, c: Cycle, z0=None) -> Cycle:
    """Past a period doubling (c flipped and unstable), the stable doubled orbit (up to
    the longest of PERIODS); c itself, with a note, where there is none."""
    while c.flip and not c.stable and 2 * c.period <= max(PERIODS):
        d = _doubled(pmap, c, z0)
        if d is None:
            c.notes.append(f"past a period doubling (multiplier {_flip_multiplier(c):.6g}): "
                           f"no stable period-{2 * c.period} orbit found near it")
            return c
        d.notes.insert(0, f"past a period doubling: the period-{c.period} orbit is "
                       f"unstable (multiplier {_flip_multiplier(c):.6g}); the stable "
                       f"period-{d.period} orbit is reported")
        c = d
    return c


def _stability_note(c: Cycle) -> None:
    if c.multipliers is not None and not c.stable:
        worst = max(c.multipliers, key=abs)
        c.notes.append(f"unstable period-{c.period} orbit: Floquet multiplier {worst:.6g} "
                       f"(|.| = {abs(worst):.6g}); a walk started near it moves away")


def periodic_orbit(pmap, z0, periods=PERIODS) -> tuple[Cycle | None, list[str]]:
    """The minimal-period, stability-checked orbit near z0 (module docstring): the
    first of ``periods`` whose Newton converges, then past a flip the stable doubled
    orbit. (cycle, notes of the periods that failed); cycle None if none converged."""
    notes: list[str] = []
    last = None
    for n in periods:
        c = solve_minimal(pmap, z0, n)
        if c.converged:
            c = follow_doubling(pmap, c, z0)
            _stability_note(c)
            c.notes = notes + c.notes
            return c, notes
        notes += c.notes
        last = c
    return last, notes


def warmup(sys: System, p: Params, steps: int = WARMUP_STEPS, opts: Options | None = None):
    """Walk from the default start; (reduced states of its touchdowns, WalkResult)."""
    opts = opts or Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL)
    q, qd = default_start(sys.model, p)
    r = walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0,
             t_end=(steps + 2) * STEP_TIMEOUT, stop_after=steps, opts=opts)
    zs = [touchdown_to_reduced(sys.model, p, td) for td in r.touchdowns]
    return zs, r


def _warm_start(sys, p, steps, period, opts):
    """The section state after ``steps`` steps from the default start, or a Cycle
    that says why the walk gave none."""
    zs, r = warmup(sys, p, steps, opts)
    if r.failure is not None or not zs:
        return Cycle(sys.model, False, period or 1, failure=r.failure,
                     notes=[f"the walk from the default start failed before {steps} steps"])
    if zs[-1] is None:
        return Cycle(sys.model, False, period or 1, failure=Failure(
            "flight", r.touchdowns[-1].t, len(r.steps), (),
            "the gait from the default start lands from a flight phase, off the "
            "touchdown section (which holds the rear foot); use method 'simulate'"))
    return zs[-1]


def find_cycle(model: str, p: Params, z0=None, period: int | None = None,
               opts: Options | None = None) -> Cycle:
    """The limit cycle of ``model`` at ``p``.

    z0: a first guess (e.g. a converged neighbour's ``Cycle.z``); without it, the
    touchdown after ``WARMUP_STEPS`` steps from the default start (then, if Newton
    fails from there, after ``LONG_WARMUP_STEPS``). period: try only
    this period first (else 1, 2, 4 in turn); the answer's period is the minimal one,
    and a flipped unstable answer gives way to the stable doubled orbit (module
    docstring), so it may differ. A walk that fails during the warm-up gives a
    Cycle with ``failure`` set and converged False.
    """
    sys = build_system(model, p)
    tried = [period] if period else list(PERIODS)
    pmap = ReturnMap(sys, p, opts)
    if z0 is not None:
        c, notes = periodic_orbit(pmap, z0, tried)
    else:
        for steps in (WARMUP_STEPS, LONG_WARMUP_STEPS):
            first = _warm_start(sys, p, steps, period, opts)
            if isinstance(first, Cycle):       # the walk itself failed: say why
                return first
            c, notes = periodic_orbit(pmap, first, tried)
            if c.converged:
                if steps != WARMUP_STEPS:
                    c.notes.insert(0, f"Newton started from the state after {steps} steps "
                                   f"(not from the one after {WARMUP_STEPS})")
                break
    if c.converged:
        c.q, c.qd = section_state(model, p, c.z)
        return c
    c.notes = notes
    if c.failure is None:
        c.failure = Failure("numerical", 0.0, 0, (), "Newton on the Poincare map did "
                            f"not converge for period(s) {', '.join(map(str, tried))}: "
                            + "; ".join(notes))
    return c
