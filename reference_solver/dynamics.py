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

Forces: h = dP_g/dq + dP_e/dq + dR/dqdot - tau, with gravity g (sin phi, -cos phi)
in the slope frame, eight (generally: any number of) spring-dampers between points,
and tau a generalized-force input (zero for the passive walkers; a torque for VCRW3).
Then M qdd + h = J^T lambda, lambda = (J M^-1 J^T)^-1 (J M^-1 h - Jdot qdot).

Everything here is numba-compiled; the arrays a phase needs travel as two tuples:
``sysa`` (the walker, built once by ``build_system``) and ``con`` (the constraints
active in the phase: point constraints with the feet in contact first, then locks).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .control import feedback
from .linalg import cholesky_solve
from .geometry import FRAMES, SPRINGS, coordinate_count, spoke_limb, spoke_sign
from .params import Params

#: Floor marker for the second body of a point constraint.
GROUND = -1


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

    def constraints(self, contacts, heights=None) -> tuple:
        """``con`` for a phase: ``contacts`` is a sequence of (spoke, floor x);
        ``heights``: the floor point's z of each contact (uneven ground), held after
        the x values in the same array (the flat slope has none: z = 0)."""
        nc = len(contacts)
        npt = nc + len(self.pin_body)
        cb = np.empty((npt, 2), np.int64)
        cr = np.zeros((npt, 2))
        cx = np.zeros(npt if heights is None else 2 * npt)
        for i, (k, x) in enumerate(contacts):
            cb[i] = (self.foot_body[k], GROUND)
            cr[i, 0] = self.foot_r[k]
            cx[i] = x
            if heights is not None:
                cx[npt + i] = heights[i]
        cb[nc:] = self.pin_body
        cr[nc:] = self.pin_r
        return (cb, cr, cx, self.lock_body, self.lock_off)


def build_system(model: str, p: Params) -> System:
    """The arrays of VCRW1 or VCRW2 (VCRW3 is not implemented yet).

    VCRW3 plugs in here: a fifth body (mass m5, inertia I5), a pin between limb 1's
    centre (r = 0) and the upper body's hinge (r = d5 on body 4, the hinge lying at
    -d5 along the upper body's upward axis), and the torque through ``tau`` (+u on
    theta1, -u on theta5) - none of the compiled code assumes 12 coordinates.
    """
    if model == "vcrw3":
        raise NotImplementedError("the reference solver does not model VCRW3 yet")
    if model not in ("vcrw1", "vcrw2"):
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
    sysa = (minv, mass, grav, sp_body, sp_r, np.full(ns, p.k), np.full(ns, p.c),
            np.full(ns, p.L0), np.zeros(nq))
    pin_body = np.array(FRAMES, np.int64)          # centre of limb 1 on limb 3, 2 on 4
    pin_r = np.zeros((len(FRAMES), 2))
    if model == "vcrw1":   # theta1 - theta3 = theta2 - theta4 = pi/2 (docs/model.md)
        lock_body = np.array(FRAMES, np.int64)
        lock_off = np.full(len(FRAMES), math.pi / 2)
    else:
        lock_body = np.zeros((0, 2), np.int64)
        lock_off = np.zeros(0)
    foot_body = np.array([spoke_limb(k) for k in range(8)], np.int64)
    foot_r = np.array([spoke_sign(k) * p.L for k in range(8)])
    return System(model, nq, sysa, pin_body, pin_r, lock_body, lock_off, foot_body, foot_r)


# --------------------------------------------------------------------------------------
# compiled core
# --------------------------------------------------------------------------------------
@njit(cache=True)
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


@njit(cache=True)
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
    cb, cr, cx, lb, lo = con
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
    """Scratch arrays for ``accel_ws`` (n: rows of the largest constraint set)."""
    nb = nq // 3
    return (np.empty(nq), np.empty(ns), np.empty(ns), np.empty(nb), np.empty(nb),
            np.empty((n, nq)), np.empty(n), np.empty(n), np.empty(n), np.empty((n, n)))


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
    """``accel`` with caller-owned scratch arrays (no allocation: the inner loop)."""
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
def project(q, qd, con, minv):
    """M-weighted projection of (q, qd) onto the constraint manifold, in place.

    Positions: Gauss-Newton steps dq = -M^-1 J^T (J M^-1 J^T)^-1 phi (the smallest
    M-norm correction); velocities: the M-orthogonal projection onto J qd = 0.
    Returns the largest residual |phi|, |J qd| found before projecting.
    """
    nq = q.shape[0]
    n = n_rows(con)
    J = np.empty((n, nq))
    jdqd = np.empty(n)
    phi = np.empty(n)
    A = np.empty((n, n))
    y = np.empty(n)
    v = np.empty(n)
    before = 0.0
    for it in range(4):
        constraint_rows(q, qd, con, J, jdqd, phi)
        err = 0.0
        for i in range(n):
            err = max(err, abs(phi[i]))
        if it == 0:
            before = err
        if err < 1e-15:
            break
        _gram(J, minv, A)
        cholesky_solve(A, phi, y)
        for k in range(nq):
            s = 0.0
            for i in range(n):
                s += J[i, k] * y[i]
            q[k] -= minv[k] * s
    constraint_rows(q, qd, con, J, jdqd, phi)
    for i in range(n):
        s = 0.0
        for k in range(nq):
            s += J[i, k] * qd[k]
        v[i] = s
        before = max(before, abs(s))
    _gram(J, minv, A)
    cholesky_solve(A, v, y)
    for k in range(nq):
        s = 0.0
        for i in range(n):
            s += J[i, k] * y[i]
        qd[k] -= minv[k] * s
    return before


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


def solve_accel(sys: System, q, qd, contacts):
    """(qdd, lambda) under the constraints of ``contacts``."""
    con = sys.constraints(contacts)
    n = 2 * len(con[0]) + len(con[3])
    qdd, lam = np.empty(sys.nq), np.empty(n)
    if not accel(np.asarray(q, float), np.asarray(qd, float), sys.sysa, con, qdd, lam):
        raise FloatingPointError("singular constraint matrix J M^-1 J^T")
    return qdd, lam


def apply_impact(sys: System, q, qd, contacts):
    """(qd+, impulse) of a perfectly inelastic impact holding ``contacts``."""
    con = sys.constraints(contacts)
    n = 2 * len(con[0]) + len(con[3])
    out, imp = np.empty(sys.nq), np.empty(n)
    impact(np.asarray(q, float), np.asarray(qd, float), con, sys.minv, out, imp)
    return out, imp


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
