"""Constrained rigid-body dynamics of the VCRW: the paper's Eqs. (1)-(11) and (13).

The walker is a list of planar rigid bodies (the four limbs; VCRW3 adds an upper
body), so q = [x_b z_b theta_b for each body] and M is diagonal and constant. Every
point the model needs (feet, spring attachments, frame centres, a hinge) is a point at
signed distance r along a body's axis (-sin theta, -cos theta) from its centre, so
one routine gives positions, Jacobians and the velocity-product term Jdot qdot of all
of them. Constraints come in two generic kinds:

* point constraints: a point of body a held on a point of body b (a pin), or on a
  fixed floor point (x, z) when b = -1 (a foot in contact; z = 0 on the flat slope,
  the ground's height on uneven ground);
* angle locks: theta_a - theta_b = offset (VCRW1's rigid Greek crosses).

A foot on the floor is held (both rows enforced: it sticks) or slides (Coulomb
friction): then only its normal row is a constraint, and its tangential row becomes
the relation lambda_x = -mu s lambda_z, s the sign of the foot's tangential velocity.
The multipliers of a phase with sliding feet solve a nonsymmetric system, done as a
Schur complement over the sliding feet (``_mixed_factor``): the held rows form the
usual symmetric positive definite block, and the small matrix S left over maps the
sliding feet's normal forces to their normal accelerations. S is what makes a sliding
mode determinate: where friction turns it non-positive (Painleve's paradox) the
sliding mode has no consistent or several consistent continuations, and the phase's
``painleve`` values (S against its frictionless value) say how close that is.

Forces: h = dP_g/dq + dP_e/dq + dR/dqdot - tau, with gravity g (sin phi, -cos phi)
in the slope frame, eight (generally: any number of) spring-dampers between points,
and tau a generalized-force input (zero for the passive walkers; a torque for VCRW3).
Then M qdd + h = J^T lambda, lambda = (J M^-1 J^T)^-1 (J M^-1 h - Jdot qdot).

Everything here is numba-compiled; the arrays a phase needs travel as two tuples:
``sysa`` (the walker, built once by ``build_system``) and ``con`` (the constraints
active in the phase: point constraints with the feet in contact first, then locks,
then each point's contact mode s and signed friction coefficient mu s).

Impacts (``impact_modes``): perfectly inelastic in the normal direction and
unilateral: a small complementarity problem over the feet that are down, solved by
enumerating each foot's mode (held, sliding either way, leaving) and keeping the
outcomes that are consistent (impulses that do not pull, and stay inside the friction
cone; post-impact normal velocities that do not point into the floor; a sliding foot
moving the way its friction assumes). Holding every foot comes first, computed exactly
as the classical impact (``impact``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from .jit import njit

from .control import apply_feedback, feedback
from .linalg import cholesky_solve, cholesky_substitute
from .geometry import (FRAMES, NOMINAL_OFFSETS, SPRINGS, coordinate_count, spoke_limb,
                       spoke_sign)
from .params import Params

#: Floor marker for the second body of a point constraint.
GROUND = -1
#: Contact modes of a point constraint (``con[5][:, 0]``): held (both rows), sliding with
#: tangential velocity along +x or -x (normal row only, Coulomb friction), or (impacts
#: only) leaving the floor.
HELD, SLIDE_POS, SLIDE_NEG, FREE = 0, 1, -1, 2
MODE_TEXT = {HELD: "held", SLIDE_POS: "slides forward", SLIDE_NEG: "slides backward",
             FREE: "leaves the floor"}
#: Most feet that may slide at once (the Schur complement is written out for 1 and 2).
MAX_SLIDING = 2
#: Relative tolerance of the impact's consistency checks (velocities in units of the
#: largest pre-impact speed, impulses in units of that times the total mass), and of
#: telling two consistent outcomes apart.
IMPACT_TOL = 1e-9
#: A combination of impact modes whose kept constraints are redundant (a Cholesky pivot
#: of J M^-1 J^T at or below this share of its diagonal entry: two feet held on one
#: rigid body) has no unique impulse and is left out.
IMPACT_RANK_TOL = 1e-10


@dataclass(frozen=True)
class System:
    """A walker as arrays for the compiled core (see the module docstring).

    ``sysa`` = (minv, mass, grav, sp_body, sp_r, sp_k, sp_c, sp_L0, tau).
    ``pins``/``locks`` are the permanent constraints; ``foot_body``/``foot_r`` give
    the eight spokes' feet in ring order.
    """

    model: str
    nq: int
    sysa: tuple
    pin_body: np.ndarray     # (npin, 2) int
    pin_r: np.ndarray        # (npin, 2)
    lock_body: np.ndarray    # (nlock, 2) int
    lock_off: np.ndarray     # (nlock,)
    foot_body: np.ndarray    # (8,) int
    foot_r: np.ndarray       # (8,)

    @property
    def minv(self) -> np.ndarray:
        return self.sysa[0]

    def constraints(self, contacts, mu: float = 0.0, heights=None) -> tuple:
        """``con`` for a phase: ``contacts`` is a sequence of (spoke, floor x) or
        (spoke, floor x, mode) with mode HELD, SLIDE_POS or SLIDE_NEG; ``mu``: the
        friction coefficient of the sliding feet; ``heights``: the floor point's z of
        each contact (uneven ground), held after the x values in the same array (the
        flat slope has none: z = 0)."""
        nc = len(contacts)
        npt = nc + len(self.pin_body)
        cb = np.empty((npt, 2), np.int64)
        cr = np.zeros((npt, 2))
        cx = np.zeros(npt if heights is None else 2 * npt)
        cs = np.zeros((npt, 2))
        for i, c in enumerate(contacts):
            k, x = c[0], c[1]
            cb[i] = (self.foot_body[k], GROUND)
            cr[i, 0] = self.foot_r[k]
            cx[i] = x
            if heights is not None:
                cx[npt + i] = heights[i]
            if len(c) > 2 and c[2] != HELD:
                cs[i] = (c[2], mu * c[2])
        cb[nc:] = self.pin_body
        cr[nc:] = self.pin_r
        return (cb, cr, cx, self.lock_body, self.lock_off, cs)


#: rw8's extra constraints on VCRW1: frame 2's centre on frame 1's (G2 = G1) and the
#: weld at the nominal shape, theta1 - theta2 = pi/4 (docs/family.md).
RW8_WELD = (0, 1)


def build_system(model: str, p: Params) -> System:
    """The arrays of VCRW1, VCRW2, rw8 or tw4 (VCRW3: reference_solver.vcrw3).

    The four limbs and eight spring-dampers are common; the models differ by their
    permanent constraints: VCRW2 pins each frame's two limbs at a common centre, VCRW1
    also locks their angles, rw8 adds a pin and a lock that weld frame 2 to frame 1 at
    the nominal shape (one rigid body, its springs k = c = 0: they cannot act), tw4
    has none (four free bodies coupled only by the springs).
    """
    if model == "vcrw3":
        raise NotImplementedError("VCRW3 is built by reference_solver.vcrw3")
    if model not in ("vcrw1", "vcrw2", "rw8", "tw4"):
        raise ValueError(f"unknown model {model!r}")
    nq = coordinate_count(model)
    nb = nq // 3
    mass = np.full(nb, p.m)
    minv = np.empty(nq)
    for b in range(nb):
        minv[3 * b:3 * b + 3] = (1 / p.m, 1 / p.m, 1 / p.inertia)
    grav = np.array([p.g * math.sin(p.slope), -p.g * math.cos(p.slope)])
    ns = len(SPRINGS)
    sp_body = np.array([[spoke_limb(i), spoke_limb(j)] for i, j in SPRINGS], np.int64)
    sp_r = np.array([[spoke_sign(i) * p.b, spoke_sign(j) * p.b] for i, j in SPRINGS])
    sp_k, sp_c = (0.0, 0.0) if model == "rw8" else (p.k, p.c)
    sysa = (minv, mass, grav, sp_body, sp_r, np.full(ns, sp_k), np.full(ns, sp_c),
            np.full(ns, p.L0), np.zeros(nq))
    pins, locks = [], []
    if model != "tw4":
        pins += FRAMES                 # centre of limb 1 on limb 3, of 2 on 4
    if model in ("vcrw1", "rw8"):      # theta1 - theta3 = theta2 - theta4 = pi/2
        locks += [(frame, math.pi / 2) for frame in FRAMES]
    if model == "rw8":
        pins.append(RW8_WELD)
        locks.append((RW8_WELD, NOMINAL_OFFSETS[1]))
    pin_body = np.array(pins, np.int64).reshape(-1, 2)
    pin_r = np.zeros((len(pins), 2))
    lock_body = np.array([b for b, _ in locks], np.int64).reshape(-1, 2)
    lock_off = np.array([o for _, o in locks], float)
    foot_body = np.array([spoke_limb(k) for k in range(8)], np.int64)
    foot_r = np.array([spoke_sign(k) * p.L for k in range(8)])
    return System(model, nq, sysa, pin_body, pin_r, lock_body, lock_off, foot_body, foot_r)


# --------------------------------------------------------------------------------------
# compiled core
# --------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _springs(q, qd, sn, cs, sysa, h, lengths, tensions):
    """Add dP_e/dq + dR/dqdot of every spring-damper to h; fill lengths, tensions.
    sn, cs: sin and cos of every body's angle.

    Tension f = k (l - L0) + c dl/dt acts along the unit vector u between the points,
    and enters h as f dl/dq (dl/dq = +-u . dP/dq).
    """
    sp_body, sp_r, sp_k, sp_c, sp_L0 = sysa[3], sysa[4], sysa[5], sysa[6], sysa[7]
    for j in range(sp_body.shape[0]):
        a, b = sp_body[j, 0], sp_body[j, 1]
        ra, rb = sp_r[j, 0], sp_r[j, 1]
        sa, ca = sn[a], cs[a]
        sb, cb = sn[b], cs[b]
        dx = q[3 * a] - ra * sa - q[3 * b] + rb * sb
        dz = q[3 * a + 1] - ra * ca - q[3 * b + 1] + rb * cb
        ln = math.sqrt(dx * dx + dz * dz)
        ux, uz = dx / ln, dz / ln
        # dP/dtheta = r (-cos, sin)
        ga = ra * (-ux * ca + uz * sa)
        gb = rb * (-ux * cb + uz * sb)
        ldot = (ux * (qd[3 * a] - qd[3 * b]) + uz * (qd[3 * a + 1] - qd[3 * b + 1])
                + ga * qd[3 * a + 2] - gb * qd[3 * b + 2])
        f = sp_k[j] * (ln - sp_L0[j]) + sp_c[j] * ldot
        lengths[j] = ln
        tensions[j] = f
        h[3 * a] += f * ux
        h[3 * a + 1] += f * uz
        h[3 * a + 2] += f * ga
        h[3 * b] -= f * ux
        h[3 * b + 1] -= f * uz
        h[3 * b + 2] -= f * gb


@njit(cache=True)
def _trig(q):
    nb = q.shape[0] // 3
    sn = np.empty(nb)
    cs = np.empty(nb)
    for b in range(nb):
        sn[b] = math.sin(q[3 * b + 2])
        cs[b] = math.cos(q[3 * b + 2])
    return sn, cs


@njit(cache=True)
def generalized_forces(q, qd, sysa, h, lengths, tensions):
    """h = dP_g/dq + dP_e/dq + dR/dqdot - tau (the paper's h, less the input)."""
    sn, cs = _trig(q)
    _forces(q, qd, sn, cs, sysa, h, lengths, tensions)


@njit(cache=True, inline="always")
def _forces(q, qd, sn, cs, sysa, h, lengths, tensions):
    mass, grav, tau = sysa[1], sysa[2], sysa[8]
    for i in range(h.shape[0]):
        h[i] = -tau[i]
    for b in range(mass.shape[0]):
        h[3 * b] -= mass[b] * grav[0]
        h[3 * b + 1] -= mass[b] * grav[1]
    _springs(q, qd, sn, cs, sysa, h, lengths, tensions)


@njit(cache=True)
def n_rows(con):
    return 2 * con[0].shape[0] + con[3].shape[0]


@njit(cache=True)
def constraint_rows(q, qd, con, J, jdqd, phi):
    """J (n x nq), Jdot qdot (n) and the position residual phi (n) of ``con``."""
    sn, cs = _trig(q)
    _rows(q, qd, sn, cs, con, J, jdqd, phi)


@njit(cache=True)
def _rows(q, qd, sn, cs, con, J, jdqd, phi):
    cb, cr, cx, lb, lo = con[0], con[1], con[2], con[3], con[4]
    J[:, :] = 0.0
    npt = cb.shape[0]
    for i in range(npt):
        rx, rz = 2 * i, 2 * i + 1
        px = 0.0
        pz = 0.0
        for side in range(2):
            b = cb[i, side]
            sg = 1.0 if side == 0 else -1.0
            if b < 0:          # a floor point (cx[i], 0), or (cx[i], cx[npt + i])
                px -= cx[i]
                if cx.shape[0] > npt:
                    pz -= cx[npt + i]
                continue
            r = cr[i, side]
            w = qd[3 * b + 2]
            s, c = sn[b], cs[b]
            J[rx, 3 * b] += sg
            J[rz, 3 * b + 1] += sg
            J[rx, 3 * b + 2] += -sg * r * c
            J[rz, 3 * b + 2] += sg * r * s
            px += sg * (q[3 * b] - r * s)
            pz += sg * (q[3 * b + 1] - r * c)
            if side == 0:
                jdqd[rx] = r * s * w * w
                jdqd[rz] = r * c * w * w
            else:
                jdqd[rx] -= r * s * w * w
                jdqd[rz] -= r * c * w * w
        phi[rx] = px
        phi[rz] = pz
    for m in range(lb.shape[0]):
        row = 2 * npt + m
        a, b = lb[m, 0], lb[m, 1]
        J[row, 3 * a + 2] = 1.0
        J[row, 3 * b + 2] = -1.0
        jdqd[row] = 0.0
        phi[row] = q[3 * a + 2] - q[3 * b + 2] - lo[m]


@njit(cache=True)
def _gram(J, minv, A):
    """A = J M^-1 J^T, body by body: a body's three columns meet only the rows of the
    constraints on it (two to five of them), so each body adds a small outer product
    instead of every pair of rows scanning every column."""
    n, nq = J.shape
    for i in range(n):
        for j in range(i + 1):
            A[i, j] = 0.0
    rows = np.empty(n, np.int64)
    for b in range(nq // 3):
        c = 3 * b
        m = 0
        for i in range(n):
            if J[i, c] != 0.0 or J[i, c + 1] != 0.0 or J[i, c + 2] != 0.0:
                rows[m] = i
                m += 1
        w0, w1, w2 = minv[c], minv[c + 1], minv[c + 2]
        for a in range(m):
            i = rows[a]
            ji0, ji1, ji2 = J[i, c] * w0, J[i, c + 1] * w1, J[i, c + 2] * w2
            for k in range(a + 1):
                j = rows[k]
                A[i, j] += ji0 * J[j, c] + ji1 * J[j, c + 1] + ji2 * J[j, c + 2]
    for i in range(n):
        for j in range(i):
            A[j, i] = A[i, j]


@njit(cache=True)
def workspace(nq, ns, n):
    """Scratch arrays for ``accel_ws`` (n: rows of the largest constraint set): h,
    spring lengths and tensions, sin and cos of the angles, J, Jdot qdot, phi, rhs,
    J M^-1 J^T, and the painleve values of the points (``_mixed_factor``; the sliding
    solve's own scratch is made only when feet slide, so that the no-slip inner loop
    carries no more arrays than it needs)."""
    nb = nq // 3
    return (np.empty(nq), np.empty(ns), np.empty(ns), np.empty(nb), np.empty(nb),
            np.empty((n, nq)), np.empty(n), np.empty(n), np.empty(n), np.empty((n, n)),
            np.ones(n))


@njit(cache=True)
def mixed_workspace(nq, n):
    """Scratch of ``_mixed_factor``/``_mixed_back``: the Gram columns of the sliding
    feet (C), the held block's solves against them (Y), S and its frictionless value
    S0, the painleve values per point, the row mask, the sliding points, two vectors,
    and the torque terms of VCRW3's feedback."""
    return (np.empty((2 * MAX_SLIDING, n)), np.empty((2 * MAX_SLIDING, n)),
            np.empty((MAX_SLIDING, MAX_SLIDING)), np.empty((MAX_SLIDING, MAX_SLIDING)),
            np.ones(n), np.zeros(n, np.int64), np.zeros(MAX_SLIDING, np.int64),
            np.empty(n), np.empty(n), np.empty(nq), np.zeros(1, np.int64), np.empty(n),
            np.empty((MAX_SLIDING, MAX_SLIDING)), np.empty((MAX_SLIDING, MAX_SLIDING)),
            np.empty(n))


@njit(cache=True)
def sliding_count(con):
    cs = con[5]
    n = 0
    for i in range(cs.shape[0]):
        if cs[i, 0] != HELD:
            n += 1
    return n


@njit(cache=True)
def accel(q, qd, sysa, con, qdd, lam):
    """Constrained accelerations qdd and multipliers lambda (paper Eq. 11).

    lam holds (lambda_x, lambda_z) per point constraint, contacts first (the floor's
    force on each foot), then the pin forces and lock torques. Returns False when
    J M^-1 J^T is singular.
    """
    ws = workspace(q.shape[0], sysa[3].shape[0], n_rows(con))
    return accel_ws(q, qd, sysa, con, qdd, lam, ws)


@njit(cache=True)
def accel_ws(q, qd, sysa, con, qdd, lam, ws):
    """``accel`` with caller-owned scratch arrays (no allocation without sliding feet:
    the inner loop). With sliding feet the painleve values of the points are left in
    ws[10] (``_accel_sliding``)."""
    if sliding_count(con) > 0:
        return _accel_sliding(q, qd, sysa, con, qdd, lam, ws)
    # the no-slip inner loop, written out (not _assemble/_accelerations): phases that
    # reduced.py cannot take (VCRW3's) spend their time here, and calling those helpers,
    # inlined by numba or not, made VCRW3's 10 s walk 8-10 % slower
    minv = sysa[0]
    nq = q.shape[0]
    n = n_rows(con)
    h, lengths, tensions, sn, cs = ws[0], ws[1], ws[2], ws[3], ws[4]
    J = ws[5][:n]
    jdqd, phi, rhs = ws[6][:n], ws[7][:n], ws[8][:n]
    A = ws[9][:n, :n]
    for b in range(sn.shape[0]):
        sn[b] = math.sin(q[3 * b + 2])
        cs[b] = math.cos(q[3 * b + 2])
    _forces(q, qd, sn, cs, sysa, h, lengths, tensions)
    _rows(q, qd, sn, cs, con, J, jdqd, phi)
    _gram(J, minv, A)
    for i in range(n):
        s = -jdqd[i]
        for k in range(nq):
            s += J[i, k] * minv[k] * h[k]
        rhs[i] = s
    ok = cholesky_solve(A, rhs, lam)
    for k in range(nq):
        s = -h[k]
        for i in range(n):
            s += J[i, k] * lam[i]
        qdd[k] = minv[k] * s
    if ok and sysa[8].shape[0] > nq:   # hook: VCRW3's feedback torque (control.py)
        ok = feedback(q, qd, sysa[8], minv, J, A, qdd, lam)
    return ok


@njit(cache=True)
def _assemble(q, qd, sysa, con, ws, n):
    """h, J, the right-hand side J M^-1 h - Jdot qdot and J M^-1 J^T of the
    multipliers, into ws[0], ws[5], ws[8], ws[9] (n rows)."""
    minv = sysa[0]
    nq = q.shape[0]
    h, lengths, tensions, sn, cs = ws[0], ws[1], ws[2], ws[3], ws[4]
    J = ws[5][:n]
    jdqd, phi, rhs = ws[6][:n], ws[7][:n], ws[8][:n]
    A = ws[9][:n, :n]
    for b in range(sn.shape[0]):
        sn[b] = math.sin(q[3 * b + 2])
        cs[b] = math.cos(q[3 * b + 2])
    _forces(q, qd, sn, cs, sysa, h, lengths, tensions)
    _rows(q, qd, sn, cs, con, J, jdqd, phi)
    _gram(J, minv, A)
    for i in range(n):
        s = -jdqd[i]
        for k in range(nq):
            s += J[i, k] * minv[k] * h[k]
        rhs[i] = s


@njit(cache=True)
def _accelerations(sysa, J, h, lam, qdd):
    """qdd = M^-1 (J^T lambda - h)."""
    minv = sysa[0]
    n = J.shape[0]
    for k in range(qdd.shape[0]):
        s = -h[k]
        for i in range(n):
            s += J[i, k] * lam[i]
        qdd[k] = minv[k] * s


@njit(cache=True)
def _accel_sliding(q, qd, sysa, con, qdd, lam, ws):
    """``accel_ws`` with sliding feet (``_mixed_factor``)."""
    minv = sysa[0]
    nq = q.shape[0]
    n = n_rows(con)
    _assemble(q, qd, sysa, con, ws, n)
    J, rhs, A = ws[5][:n], ws[8][:n], ws[9][:n, :n]
    mws = mixed_workspace(nq, n)
    mode, cf = con[5][:, 0], con[5][:, 1]
    ok = _mixed_factor(A, mode, cf, mws) and _mixed_back(A, rhs, cf, mws, lam)
    _accelerations(sysa, J, ws[0], lam, qdd)
    if ok and sysa[8].shape[0] > nq:   # hook: VCRW3's feedback torque (control.py)
        ok = _mixed_feedback(q, qd, sysa[8], minv, J, A, cf, mws, qdd, lam)
        _closed_loop_painleve(J, minv, sysa[8], A, cf, mws)
    for i in range(n):
        ws[10][i] = mws[4][i]
    return ok


@njit(cache=True)
def _mixed_factor(G, mode, cf, mws, rel=0.0):
    """Factor the multiplier system of a phase or impact with feet not held.

    G: J M^-1 J^T of all rows (overwritten by the factor of its held block); mode:
    each point's mode (HELD, SLIDE_POS/NEG, FREE); cf: each sliding point's mu s.
    A sliding point's normal row is solved through the Schur complement
    S = J_z N W^T (N: the held block's constrained inverse inertia, W = J_z - mu s J_x);
    a leaving point's rows carry nothing. Fills the painleve values mws[4][i] of each
    sliding point i: min(S_ii / S0_ii, det S / det S0), S0 the frictionless S (1 for
    the others). False if more than MAX_SLIDING points slide or the block is singular
    (``rel``: as for ``linalg.cholesky_solve``).
    """
    C, Y, S, S0, pv, msk, sl = mws[0], mws[1], mws[2], mws[3], mws[4], mws[5], mws[6]
    t1 = mws[7]
    n = G.shape[0]
    npt = mode.shape[0]
    ns = 0
    for r in range(n):
        msk[r] = 0
        pv[r] = 1.0
    for i in range(npt):
        if mode[i] == HELD:
            continue
        msk[2 * i] = 1
        msk[2 * i + 1] = 1
        if mode[i] == FREE:
            continue
        if ns == MAX_SLIDING:
            return False
        sl[ns] = i
        ns += 1
    for j in range(ns):
        i = sl[j]
        for r in range(n):
            C[2 * j, r] = G[r, 2 * i + 1]      # z column
            C[2 * j + 1, r] = G[r, 2 * i]      # x column
    for r in range(n):
        if msk[r] == 1:
            for c in range(n):
                G[r, c] = 0.0
                G[c, r] = 0.0
            G[r, r] = 1.0
    for r in range(n):
        t1[r] = 0.0
    if not cholesky_solve(G, t1, mws[8], rel):
        return False
    for j in range(ns):
        i = sl[j]
        for r in range(n):
            t1[r] = 0.0 if msk[r] == 1 else C[2 * j, r] - cf[i] * C[2 * j + 1, r]
        cholesky_substitute(G, t1, Y[2 * j])
        for r in range(n):
            t1[r] = 0.0 if msk[r] == 1 else C[2 * j, r]
        cholesky_substitute(G, t1, Y[2 * j + 1])
    for a in range(ns):
        za = 2 * sl[a] + 1
        for b in range(ns):
            s = C[2 * b, za] - cf[sl[b]] * C[2 * b + 1, za]
            s0 = C[2 * b, za]
            for r in range(n):
                if msk[r] == 0:
                    s -= C[2 * a, r] * Y[2 * b, r]
                    s0 -= C[2 * a, r] * Y[2 * b + 1, r]
            S[a, b] = s
            S0[a, b] = s0
    _painleve(S, S0, ns, sl, pv)
    mws[10][0] = ns
    return True


@njit(cache=True)
def _painleve(S, S0, ns, sl, pv):
    """pv of the sliding points from S and its frictionless value S0 (_mixed_factor)."""
    if ns == 1:
        pv[sl[0]] = S[0, 0] / S0[0, 0]
    elif ns == 2:
        det = (S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]) / (S0[0, 0] * S0[1, 1]
                                                          - S0[0, 1] * S0[1, 0])
        pv[sl[0]] = min(S[0, 0] / S0[0, 0], det)
        pv[sl[1]] = min(S[1, 1] / S0[1, 1], det)


@njit(cache=True)
def _closed_loop_painleve(J, minv, tau, L, cf, mws):
    """VCRW3: the painleve values with the controller in the loop. Its law holds
    theta5'' = v in every phase, so the torque acts as the multiplier of one more
    (nonsymmetric) row, e on the forces and theta5 on the accelerations; eliminating
    it with the held rows changes S by -(J_z N e)(N W^T)[th5] / (N e)[th5] (N: the
    held rows' constrained inverse inertia)."""
    C, Y, S, S0, pv, msk, sl, t1 = (mws[0], mws[1], mws[2], mws[3], mws[4], mws[5],
                                    mws[6], mws[7])
    w, Sc, S0c = mws[8], mws[12], mws[13]
    n, nq = J.shape
    ns = mws[10][0]
    ye = mws[14][:n]
    i5 = int(tau[2 * nq + 3])
    for r in range(n):
        s = 0.0
        for k in range(nq):
            s += J[r, k] * minv[k] * tau[nq + k]
        w[r] = s
        t1[r] = 0.0 if msk[r] == 1 else s
    cholesky_substitute(L, t1, ye)
    jte = 0.0
    for r in range(n):
        jte += J[r, i5] * ye[r]
    pivot = minv[i5] * (tau[nq + i5] - jte)
    for a in range(ns):
        za = 2 * sl[a] + 1
        ga = w[za]
        for r in range(n):
            if msk[r] == 0:
                ga -= C[2 * a, r] * ye[r]
        for b in range(ns):
            i = sl[b]
            jy = 0.0
            jy0 = 0.0
            for r in range(n):
                jy += J[r, i5] * Y[2 * b, r]
                jy0 += J[r, i5] * Y[2 * b + 1, r]
            hb = minv[i5] * (J[2 * i + 1, i5] - cf[i] * J[2 * i, i5] - jy)
            hb0 = minv[i5] * (J[2 * i + 1, i5] - jy0)
            Sc[a, b] = S[a, b] - ga * hb / pivot
            S0c[a, b] = S0[a, b] - ga * hb0 / pivot
    _painleve(Sc, S0c, ns, sl, pv)


@njit(cache=True)
def _mixed_back(L, rhs, cf, mws, lam):
    """Multipliers of the factored system (``_mixed_factor``) for right-hand side rhs
    (held rows: J M^-1 g - d; the others are not read). False if S is singular."""
    C, Y, S, msk, sl, t1 = mws[0], mws[1], mws[2], mws[5], mws[6], mws[7]
    n = L.shape[0]
    ns = mws[10][0]
    for r in range(n):
        t1[r] = 0.0 if msk[r] == 1 else rhs[r]
    cholesky_substitute(L, t1, lam)
    r0 = 0.0
    r1 = 0.0
    for a in range(ns):
        za = 2 * sl[a] + 1
        s = rhs[za]
        for r in range(n):
            if msk[r] == 0:
                s -= C[2 * a, r] * lam[r]
        if a == 0:
            r0 = s
        else:
            r1 = s
    l0 = 0.0
    l1 = 0.0
    if ns == 1:
        l0 = r0 / S[0, 0]
    elif ns == 2:
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        l0 = (S[1, 1] * r0 - S[0, 1] * r1) / det
        l1 = (S[0, 0] * r1 - S[1, 0] * r0) / det
    for a in range(ns):
        la = l0 if a == 0 else l1
        i = sl[a]
        for r in range(n):
            lam[r] -= Y[2 * a, r] * la
        lam[2 * i + 1] = la
        lam[2 * i] = -cf[i] * la
    return math.isfinite(l0) and math.isfinite(l1)


@njit(cache=True)
def _mixed_feedback(q, qd, tau, minv, J, L, cf, mws, qdd, lam):
    """VCRW3's linearising torque (control.py) with sliding feet: the torque's
    effect on the multipliers is the factored system's solve for g = -e."""
    nq = q.shape[0]
    n = J.shape[0]
    w, Ne, z = mws[8], mws[9], mws[11][:n]
    for i in range(n):
        s = 0.0
        for k in range(nq):
            s -= J[i, k] * minv[k] * tau[nq + k]
        w[i] = s
    if not _mixed_back(L, w, cf, mws, z):
        return False
    for i in range(n):
        z[i] = -z[i]
    for k in range(nq):
        s = tau[nq + k]
        for i in range(n):
            s -= J[i, k] * z[i]
        Ne[k] = minv[k] * s
    return apply_feedback(q, qd, tau, Ne, z, qdd, lam)


@njit(cache=True)
def project(q, qd, con, minv):
    """M-weighted projection of (q, qd) onto the constraint manifold, in place.

    Positions: Gauss-Newton steps dq = -M^-1 J^T (J M^-1 J^T)^-1 phi (the smallest
    M-norm correction); velocities: the M-orthogonal projection onto J qd = 0. The
    tangential row of a sliding foot is no constraint and is left out.
    Returns the largest residual |phi|, |J qd| found before projecting.
    """
    nq = q.shape[0]
    n = n_rows(con)
    cm = con[5][:, 0]
    sliding = sliding_count(con) > 0
    J = np.empty((n, nq))
    jdqd = np.empty(n)
    phi = np.empty(n)
    A = np.empty((n, n))
    y = np.empty(n)
    v = np.empty(n)
    before = 0.0
    for it in range(4):
        constraint_rows(q, qd, con, J, jdqd, phi)
        if sliding:
            _drop_slide_rows(cm, J, phi)
        err = 0.0
        for i in range(n):
            err = max(err, abs(phi[i]))
        if it == 0:
            before = err
        if err < 1e-15:
            break
        _gram(J, minv, A)
        if sliding:
            _unit_slide_rows(cm, A)
        cholesky_solve(A, phi, y)
        for k in range(nq):
            s = 0.0
            for i in range(n):
                s += J[i, k] * y[i]
            q[k] -= minv[k] * s
    constraint_rows(q, qd, con, J, jdqd, phi)
    if sliding:
        _drop_slide_rows(cm, J, phi)
    for i in range(n):
        s = 0.0
        for k in range(nq):
            s += J[i, k] * qd[k]
        v[i] = s
        before = max(before, abs(s))
    _gram(J, minv, A)
    if sliding:
        _unit_slide_rows(cm, A)
    cholesky_solve(A, v, y)
    for k in range(nq):
        s = 0.0
        for i in range(n):
            s += J[i, k] * y[i]
        qd[k] -= minv[k] * s
    return before


@njit(cache=True)
def _drop_slide_rows(cm, J, phi):
    for i in range(cm.shape[0]):
        if cm[i] != HELD:
            J[2 * i, :] = 0.0
            phi[2 * i] = 0.0


@njit(cache=True)
def _unit_slide_rows(cm, A):
    for i in range(cm.shape[0]):
        if cm[i] != HELD:
            A[2 * i, 2 * i] = 1.0


@njit(cache=True)
def impact(q, qd, con, minv, qd_out, impulse):
    """Perfectly inelastic impact (paper Eq. 13): qd+ = (I - M^-1 J^T (J M^-1 J^T)^-1 J) qd-.

    impulse = -(J M^-1 J^T)^-1 J qd- is the impulse lambda_I of Eq. (12), so that
    M qd+ = M qd- + J^T lambda_I.
    """
    nq = q.shape[0]
    n = n_rows(con)
    J = np.empty((n, nq))
    jdqd = np.empty(n)
    phi = np.empty(n)
    A = np.empty((n, n))
    v = np.empty(n)
    constraint_rows(q, qd, con, J, jdqd, phi)
    for i in range(n):
        s = 0.0
        for k in range(nq):
            s += J[i, k] * qd[k]
        v[i] = -s
    _gram(J, minv, A)
    cholesky_solve(A, v, impulse)
    for k in range(nq):
        s = 0.0
        for i in range(n):
            s += J[i, k] * impulse[i]
        qd_out[k] = qd[k] + minv[k] * s


@njit(cache=True)
def impact_modes(q, qd, con, minv, nc, mu, coulomb, pref, qd_out, impulse, mode_out):
    """The unilateral impact over the nc feet down (the first nc points of ``con``;
    the last is the foot landing).

    Every combination of foot modes is tried (each foot: ``pref`` first, then held,
    sliding either way under Coulomb friction, leaving), each solved as a perfectly
    inelastic impact of the feet kept down; an outcome is consistent when every held
    foot's normal impulse does not pull (and, under Coulomb, lies inside the friction
    cone mu), every sliding foot's does not pull and it moves the way its friction
    assumes, and every leaving foot's normal velocity does not point into the floor.
    A combination whose kept constraints are redundant is left out (IMPACT_RANK_TOL).
    Without Coulomb friction the landing foot is held, as in the classical impact,
    whatever its impulse: it cannot slide, and it cannot leave as it moves into the
    floor (a landing that only a pulling impulse stops, as a grazing one can be, has
    no consistent no-slip outcome; the caller sees it in the impulse).
    The first consistent combination is returned (qd_out, impulse of every row,
    mode_out per foot); all modes in ``pref`` are tried first, holding every foot
    computed exactly as ``impact`` does. Returns 1 for a determinate impact (every
    consistent combination gives the same post-impact velocities, within IMPACT_TOL),
    0 when none is consistent, more than 1 when consistent combinations disagree.
    """
    nq = q.shape[0]
    n = n_rows(con)
    npt = con[0].shape[0]
    cb, cr = con[0], con[1]
    J = np.empty((n, nq))
    jdqd = np.empty(n)
    phi = np.empty(n)
    G = np.empty((n, n))
    g = np.empty(n)
    P = np.empty(n)
    v = np.empty(nq)
    mode = np.zeros(npt, np.int64)
    cf = np.zeros(npt)
    mws = mixed_workspace(nq, n)
    constraint_rows(q, qd, con, J, jdqd, phi)
    for r in range(n):
        s = 0.0
        for k in range(nq):
            s -= J[r, k] * qd[k]
        g[r] = s
    speed = 1.0
    for k in range(nq):
        speed = max(speed, abs(qd[k]))
    mass = 0.0
    for b in range(nq // 3):
        mass += 1.0 / minv[3 * b]
    tol_v = IMPACT_TOL * speed
    tol_p = tol_v * mass
    # candidate modes of each foot, preferred first
    cand = np.empty((max(nc, 1), 5), np.int64)
    ncand = np.zeros(max(nc, 1), np.int64)
    for i in range(nc):
        order = (pref[i], HELD, SLIDE_POS, SLIDE_NEG, FREE)
        if not coulomb and i == nc - 1:
            order = (HELD, HELD, HELD, HELD, HELD)
        for m in order:
            if not coulomb and (m == SLIDE_POS or m == SLIDE_NEG):
                continue
            seen = False
            for j in range(ncand[i]):
                if cand[i, j] == m:
                    seen = True
            if not seen:
                cand[i, ncand[i]] = m
                ncand[i] += 1
    idx = np.zeros(max(nc, 1), np.int64)
    found = 0
    while True:
        all_held = True
        for i in range(nc):
            mode[i] = cand[i, idx[i]]
            cf[i] = mu * mode[i] if (mode[i] == SLIDE_POS or mode[i] == SLIDE_NEG) else 0.0
            if mode[i] != HELD:
                all_held = False
        _gram(J, minv, G)
        if all_held:
            ok = cholesky_solve(G, g, P, IMPACT_RANK_TOL)
            if ok:
                impact(q, qd, con, minv, v, P)
        else:
            ok = (_mixed_factor(G, mode, cf, mws, IMPACT_RANK_TOL)
                  and _mixed_back(G, g, cf, mws, P))
            for k in range(nq):
                s = 0.0
                for r in range(n):
                    s += J[r, k] * P[r]
                v[k] = qd[k] + minv[k] * s
        if ok:
            for i in range(nc):
                px, pz = P[2 * i], P[2 * i + 1]
                b, rr = cb[i, 0], cr[i, 0]
                vx = v[3 * b] - rr * math.cos(q[3 * b + 2]) * v[3 * b + 2]
                vz = v[3 * b + 1] + rr * math.sin(q[3 * b + 2]) * v[3 * b + 2]
                m = mode[i]
                if m == FREE:
                    ok = ok and vz >= -tol_v
                elif not coulomb and i == nc - 1:
                    pass
                else:
                    ok = ok and pz >= -tol_p
                    if m == HELD and coulomb:
                        ok = ok and abs(px) <= mu * pz + tol_p
                    elif m != HELD:
                        ok = ok and m * vx >= -tol_v
        if ok:
            if found == 0:
                for k in range(nq):
                    qd_out[k] = v[k]
                for r in range(n):
                    impulse[r] = P[r]
                for i in range(nc):
                    mode_out[i] = mode[i]
                found = 1
            else:
                differ = False
                for k in range(nq):
                    if abs(v[k] - qd_out[k]) > 10.0 * tol_v:
                        differ = True
                if differ:
                    found += 1
        # next combination (odometer)
        i = 0
        while i < nc:
            idx[i] += 1
            if idx[i] < ncand[i]:
                break
            idx[i] = 0
            i += 1
        if i >= nc:
            break
    return found


# --------------------------------------------------------------------------------------
# Python-side helpers (tests, trajectories)
# --------------------------------------------------------------------------------------
def jacobian(sys: System, q, qd, contacts):
    """(J, Jdot qdot, phi) for the constraints of ``contacts`` (numpy arrays)."""
    con = sys.constraints(contacts)
    n = 2 * len(con[0]) + len(con[3])
    J, jdqd, phi = np.empty((n, sys.nq)), np.empty(n), np.empty(n)
    constraint_rows(np.asarray(q, float), np.asarray(qd, float), con, J, jdqd, phi)
    return J, jdqd, phi


def forces(sys: System, q, qd):
    """(h, spring lengths, spring tensions) at one state."""
    ns = len(sys.sysa[3])
    h, ln, f = np.empty(sys.nq), np.empty(ns), np.empty(ns)
    generalized_forces(np.asarray(q, float), np.asarray(qd, float), sys.sysa, h, ln, f)
    return h, ln, f


def solve_accel(sys: System, q, qd, contacts, mu: float = 0.0):
    """(qdd, lambda) under the constraints of ``contacts`` (``System.constraints``)."""
    con = sys.constraints(contacts, mu)
    n = 2 * len(con[0]) + len(con[3])
    qdd, lam = np.empty(sys.nq), np.empty(n)
    if not accel(np.asarray(q, float), np.asarray(qd, float), sys.sysa, con, qdd, lam):
        raise FloatingPointError("singular constraint matrix J M^-1 J^T")
    return qdd, lam


def painleve_values(sys: System, q, qd, contacts, mu: float = 0.0):
    """(qdd, lambda, painleve value of each point): the latter is 1 for a held point
    and, for a sliding one, its normal compliance against the frictionless one
    (``_mixed_factor``): at or below 0 its sliding mode is indeterminate."""
    con = sys.constraints(contacts, mu)
    n = 2 * len(con[0]) + len(con[3])
    ws = workspace(sys.nq, len(sys.sysa[3]), n)
    qdd, lam = np.empty(sys.nq), np.empty(n)
    if not accel_ws(np.asarray(q, float), np.asarray(qd, float), sys.sysa, con, qdd, lam,
                    ws):
        raise FloatingPointError("singular constraint matrix J M^-1 J^T")
    pv = ws[10][:len(con[0])].copy() if sliding_count(con) else np.ones(len(con[0]))
    return qdd, lam, pv


def project_state(sys: System, q, qd, contacts, mu: float = 0.0):
    """Copies of (q, qd) projected onto the constraints of ``contacts`` (``project``)."""
    q, qd = np.array(q, float), np.array(qd, float)
    project(q, qd, sys.constraints(contacts, mu), sys.minv)
    return q, qd


def foot_motion(sys: System, q, qd, qdd, k: int):
    """(x', z', x'', z'') of spoke k's foot."""
    b, r = sys.foot_body[k], sys.foot_r[k]
    th, w, a = q[3 * b + 2], qd[3 * b + 2], qdd[3 * b + 2]
    s, c = math.sin(th), math.cos(th)
    return (qd[3 * b] - r * c * w, qd[3 * b + 1] + r * s * w,
            qdd[3 * b] - r * c * a + r * s * w * w, qdd[3 * b + 1] + r * s * a + r * c * w * w)


def apply_impact(sys: System, q, qd, contacts):
    """(qd+, impulse) of a perfectly inelastic impact holding ``contacts``."""
    con = sys.constraints(contacts)
    n = 2 * len(con[0]) + len(con[3])
    out, imp = np.empty(sys.nq), np.empty(n)
    impact(np.asarray(q, float), np.asarray(qd, float), con, sys.minv, out, imp)
    return out, imp


@dataclass(frozen=True)
class Impact:
    """Outcome of ``unilateral_impact``."""

    qd: np.ndarray          # post-impact velocities
    impulse: np.ndarray     # (feet, 2): the floor's impulse (P_x, P_z) on each foot [N s]
    modes: tuple            # each foot's mode from now on: HELD, SLIDE_POS/NEG or FREE
    outcomes: int           # 1: determinate; 0: no consistent mode; >1: several

    @property
    def determinate(self) -> bool:
        return self.outcomes == 1


def unilateral_impact(sys: System, q, qd, contacts, *, coulomb: bool = False,
                      mu: float = 0.0) -> Impact:
    """The touchdown impact of any System as a complementarity problem over the feet
    down (``impact_modes``): ``contacts`` as for ``System.constraints``, the landing
    foot last, the mode of each (HELD unless given) tried first; ``coulomb``: friction
    mu, else feet that stay down are held (no slip)."""
    con = sys.constraints(contacts, mu)
    nc = len(contacts)
    n = 2 * len(con[0]) + len(con[3])
    out, imp = np.empty(sys.nq), np.empty(n)
    pref = np.array([c[2] if len(c) > 2 else HELD for c in contacts] or [HELD], np.int64)
    modes = np.zeros(max(nc, 1), np.int64)
    found = impact_modes(np.asarray(q, float), np.asarray(qd, float), con, sys.minv, nc,
                         float(mu), bool(coulomb), pref, out, imp, modes)
    if found == 0:
        out[:] = np.nan
        imp[:] = np.nan
    return Impact(out, imp[:2 * nc].reshape(nc, 2).copy(),
                  tuple(int(m) for m in modes[:nc]), int(found))


@njit(cache=True)
def _spring_series(q, qd, sysa, ln, f):
    nq = q.shape[1]
    h = np.empty(nq)
    for i in range(q.shape[0]):
        generalized_forces(q[i], qd[i], sysa, h, ln[i], f[i])


def spring_series(sys: System, q: np.ndarray, qd: np.ndarray):
    """Spring lengths and tensions (N, ns) along sampled states (N, nq)."""
    ns = len(sys.sysa[3])
    ln, f = np.empty((len(q), ns)), np.empty((len(q), ns))
    _spring_series(np.ascontiguousarray(q), np.ascontiguousarray(qd), sys.sysa, ln, f)
    return ln, f


def mechanical_energy(sys: System, q, qd) -> float:
    """Kinetic + gravitational + elastic energy [J] (for conservation checks)."""
    minv, mass, grav, sp_body, sp_r, sp_k, sp_c, sp_L0, _ = sys.sysa
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    ke = 0.5 * float(np.sum(qd * qd / minv))
    nb = len(mass)
    pg = -float(sum(mass[b] * (grav[0] * q[3 * b] + grav[1] * q[3 * b + 1]) for b in range(nb)))
    _, ln, _ = forces(sys, q, qd)
    pe = float(np.sum(0.5 * sp_k * (ln - sp_L0) ** 2))
    return ke + pg + pe
