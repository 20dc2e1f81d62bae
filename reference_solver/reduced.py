"""A phase's dynamics with the pins and locks eliminated: the integrator's fast path.

``dynamics.accel_ws`` solves for every multiplier of a phase, the pins' and the locks'
as well as the feet's: for VCRW1 in double support a 10 x 10 system, and
``dynamics.project`` projects onto all those rows. When every pin joins two body
centres (pin_r = 0 on both sides: VCRW1, VCRW2, rw8; tw4 has none) and M is
diagonal, those constraints are eliminated exactly by grouping the bodies:

* bodies pinned together (at their centres) share one translation, of the summed mass;
* bodies whose angles are locked share one rotation rate, of the summed inertia.

M stays diagonal in these coordinates, the pins' and locks' Jdot qdot vanish (their
rows are linear), and only the feet's rows are left: a 2 x 2 system in single
support, 4 x 4 in double support. ``stages`` gives the accelerations and the
feet's forces of ``accel_ws``, and ``phase_project`` the projection of ``project``, in
exact arithmetic (the same equations in other coordinates; they agree to roundoff,
about 1e-15 relative); the pins' and locks' multipliers are not computed (the
integrator reads only the feet's).

Phases outside that case (``applies`` is false) take ``accel_ws`` and ``project``:
sliding feet (Coulomb friction), a pin off a body's centre (VCRW3's hinge), VCRW3's
feedback torque. The integrator makes that choice once per loop of evaluations
(``stages``), whose right-hand side is written out in the loop with the arrays
taken out of their tuples before it: numba counts the references to every array it
takes out of a tuple or passes to a function, with atomic operations, and per
evaluation those cost as much as the arithmetic of the right-hand side itself.
"""
from __future__ import annotations

import math

import numpy as np

from .dynamics import GROUND, _forces, accel_ws, project, sliding_count
from .jit import njit
from .linalg import cholesky_factor, substitute


@njit(cache=True)
def _merge(label, a, b):
    """Join the groups of bodies a and b (labels: the smallest body of each group)."""
    la, lb = label[a], label[b]
    if la == lb:
        return
    lo, hi = min(la, lb), max(la, lb)
    for k in range(label.shape[0]):
        if label[k] == hi:
            label[k] = lo


@njit(cache=True)
def reduction(sysa, con):
    """The groups of a phase (see the module docstring) and scratch arrays, as the
    tuple ``red`` of ``stages`` and ``phase_project`` (indices ``R_*``): the
    translation and the rotation group of each body (labels), each body's angle offset
    in its rotation group (theta_b + offset_b is the group's angle), the inverse mass
    (x, z, theta) of each group by its label, the size (translation, rotation) of each
    group by its label, the feet's bodies and lever arms r (the point constraints on
    the floor, in order); scratch: a vector per group, the feet's lever arms on the
    rotation, a matrix and two vectors of the feet's rows. Both label arrays are empty
    when the phase is outside the fast path's case."""
    minv = sysa[0]
    nq = minv.shape[0]
    nb = nq // 3
    cb, cr, lb, lo = con[0], con[1], con[3], con[4]
    npt = cb.shape[0]
    nf = 0
    for i in range(npt):
        nf += cb[i, 1] == GROUND
    tg = np.arange(nb)
    rg = np.arange(nb)
    off = np.zeros(nb)
    w = np.zeros((nb, 3))
    size = np.zeros((nb, 2), np.int64)
    fb = np.empty(nf, np.int64)
    fr = np.empty(nf)
    scratch = (np.empty((nb, 3)), np.empty((nf, 2)), np.empty((2 * nf, 2 * nf)),
               np.empty(2 * nf), np.empty(2 * nf))
    eligible = sysa[8].shape[0] == nq and sliding_count(con) == 0
    k = 0
    for i in range(npt):
        if cb[i, 1] == GROUND:
            eligible = eligible and k == i         # the feet first (their lambda rows)
            fb[k] = cb[i, 0]
            fr[k] = cr[i, 0]
            k += 1
            continue
        if cr[i, 0] != 0.0 or cr[i, 1] != 0.0:
            eligible = False
        _merge(tg, cb[i, 0], cb[i, 1])
    for m in range(lb.shape[0]):
        _merge(rg, lb[m, 0], lb[m, 1])
    if not eligible:
        return (np.empty(0, np.int64), np.empty(0, np.int64), off, w, size, fb, fr) + scratch
    known = rg == np.arange(nb)           # a group's label body has offset 0
    for _ in range(nb):
        for m in range(lb.shape[0]):      # theta_a - theta_b = lo[m]
            a, b = lb[m, 0], lb[m, 1]
            if known[a] and not known[b]:
                off[b] = off[a] + lo[m]
                known[b] = True
            elif known[b] and not known[a]:
                off[a] = off[b] - lo[m]
                known[a] = True
    for b in range(nb):
        size[tg[b], 0] += 1
        size[rg[b], 1] += 1
        w[tg[b], 0] += 1.0 / minv[3 * b]
        w[tg[b], 1] += 1.0 / minv[3 * b + 1]
        w[rg[b], 2] += 1.0 / minv[3 * b + 2]
    for g in range(nb):
        for c in range(3):
            if w[g, c] > 0.0:
                w[g, c] = 1.0 / w[g, c]
    return (tg, rg, off, w, size, fb, fr) + scratch


#: Indices into ``red`` (``reduction``).
R_TG, R_RG, R_OFF, R_W, R_SIZE, R_FB, R_FR, R_HR, R_ARM, R_A, R_V, R_U = range(12)


@njit(cache=True, inline="always")
def applies(red):
    """Whether the phase of ``red`` takes the fast path."""
    return red[R_TG].shape[0] > 0


@njit(cache=True, inline="always")
def _feet_rows(tg, rg, w, fb, fr, arm, A, sn, cs):
    """The feet's lever arms on their rotation (x row: -r cos theta, z row: r sin
    theta; dynamics._rows) and the lower triangle of their Gram matrix J W J^T in
    reduced coordinates."""
    n = fb.shape[0]
    for i in range(n):
        arm[i, 0] = -fr[i] * cs[fb[i]]
        arm[i, 1] = fr[i] * sn[fb[i]]
    for i in range(n):
        ti, oi = tg[fb[i]], rg[fb[i]]
        for j in range(i + 1):
            wt = w[ti, 0] if tg[fb[j]] == ti else 0.0
            wz = w[ti, 1] if tg[fb[j]] == ti else 0.0
            wo = w[oi, 2] if rg[fb[j]] == oi else 0.0
            A[2 * i, 2 * j] = wt + arm[i, 0] * arm[j, 0] * wo
            A[2 * i, 2 * j + 1] = arm[i, 0] * arm[j, 1] * wo
            A[2 * i + 1, 2 * j] = arm[i, 1] * arm[j, 0] * wo
            A[2 * i + 1, 2 * j + 1] = wz + arm[i, 1] * arm[j, 1] * wo


@njit(cache=True, inline="always")
def _solve_spd(A, rhs, out, n):
    """Solve the leading n x n block of A (its lower triangle; overwritten by its
    Cholesky factor) against rhs into out. False when a pivot is not positive."""
    if not cholesky_factor(A, n):
        return False
    substitute(A, rhs, out, n)
    return True


@njit(cache=True, inline="always")
def _add_feet(tg, rg, fb, arm, hr, f):
    """hr += J^T f: the feet's rows (forces f, two a foot) onto their groups."""
    for i in range(fb.shape[0]):
        t, o = tg[fb[i]], rg[fb[i]]
        hr[t, 0] += f[2 * i]
        hr[t, 1] += f[2 * i + 1]
        hr[o, 2] += arm[i, 0] * f[2 * i] + arm[i, 1] * f[2 * i + 1]


@njit(cache=True, inline="always")
def stage_state(s, y, h, coef, K, ytmp):
    """ytmp = y + h sum_j coef[s, j] K[j] (j < s): where a Runge-Kutta stage s is
    evaluated."""
    for k in range(y.shape[0]):
        acc = 0.0
        for j in range(s):
            acc += coef[s, j] * K[j, k]
        ytmp[k] = y[k] + h * acc


@njit(cache=True)
def stages(first, stop, y, h, coef, K, ytmp, lam, sysa, red, ws):
    """Runge-Kutta stages of a phase where its reduction applies (``applies``): for s
    in first..stop-1, K[s] = y' at ``stage_state``, with the feet's multipliers into
    lam's first rows (those of ``accel_ws``); ws: dynamics.workspace's scratch. One
    loop around the right-hand side, with the arrays taken out of their tuples once
    (see the module docstring). False when the feet's rows are singular (at the
    last stage)."""
    tg, rg, w, fb, fr = red[R_TG], red[R_RG], red[R_W], red[R_FB], red[R_FR]
    hr, arm, A, rhs = red[R_HR], red[R_ARM], red[R_A], red[R_V]
    hq, ln, tn, sn, cs = ws[0], ws[1], ws[2], ws[3], ws[4]
    nq = y.shape[0] // 2
    nb = tg.shape[0]
    n = fb.shape[0]
    ok = True
    for s in range(first, stop):
        stage_state(s, y, h, coef, K, ytmp)
        f = K[s]
        for k in range(nq):
            f[k] = ytmp[nq + k]
        for b in range(nb):
            sn[b] = math.sin(ytmp[3 * b + 2])
            cs[b] = math.cos(ytmp[3 * b + 2])
        _forces(ytmp[:nq], ytmp[nq:], sn, cs, sysa, hq, ln, tn)
        for g in range(nb):
            hr[g, 0] = 0.0
            hr[g, 1] = 0.0
            hr[g, 2] = 0.0
        for b in range(nb):               # -h, group by group
            hr[tg[b], 0] -= hq[3 * b]
            hr[tg[b], 1] -= hq[3 * b + 1]
            hr[rg[b], 2] -= hq[3 * b + 2]
        _feet_rows(tg, rg, w, fb, fr, arm, A, sn, cs)
        # lambda = (J W J^T)^-1 (J W h - Jdot qdot), Jdot qdot = r (sin, cos) theta'^2
        for i in range(n):
            t, o = tg[fb[i]], rg[fb[i]]
            om2 = ytmp[nq + 3 * fb[i] + 2] * ytmp[nq + 3 * fb[i] + 2]
            rot = w[o, 2] * hr[o, 2]
            rhs[2 * i] = -w[t, 0] * hr[t, 0] - arm[i, 0] * rot - arm[i, 1] * om2
            rhs[2 * i + 1] = -w[t, 1] * hr[t, 1] - arm[i, 1] * rot + arm[i, 0] * om2
        ok = _solve_spd(A, rhs, lam, 2 * n)
        _add_feet(tg, rg, fb, arm, hr, lam)   # the groups' W (J^T lambda - h), each body's
        for b in range(nb):
            f[nq + 3 * b] = w[tg[b], 0] * hr[tg[b], 0]
            f[nq + 3 * b + 1] = w[tg[b], 1] * hr[tg[b], 1]
            f[nq + 3 * b + 2] = w[rg[b], 2] * hr[rg[b], 2]
    return ok


#: The Runge-Kutta coefficients of a single evaluation (``evaluate``): none.
_ONE = np.zeros((1, 1))


@njit(cache=True)
def evaluate(y, f, lam, sysa, red, ws):
    """f = y' at y = [q, qd] of a phase where its reduction applies, with the feet's
    multipliers into lam (``stages`` with one stage at y itself)."""
    return stages(0, 1, y, 0.0, _ONE, f.reshape((1, f.shape[0])), np.empty_like(y), lam,
                  sysa, red, ws)


@njit(cache=True, inline="always")
def _group_means(v, tg, rg, off, w, size, hr, minv, angles):
    """Set each group's bodies to their M-weighted mean (positions when ``angles``:
    the angles with their group offsets; else velocities): the M-orthogonal
    projection onto the pins and locks, which are linear. Singletons stay as they are."""
    nb = tg.shape[0]
    for g in range(nb):
        hr[g, 0] = 0.0
        hr[g, 1] = 0.0
        hr[g, 2] = 0.0
    for b in range(nb):
        shift = off[b] if angles else 0.0
        hr[tg[b], 0] += v[3 * b] / minv[3 * b]
        hr[tg[b], 1] += v[3 * b + 1] / minv[3 * b + 1]
        hr[rg[b], 2] += (v[3 * b + 2] + shift) / minv[3 * b + 2]
    for b in range(nb):
        t, o = tg[b], rg[b]
        if size[t, 0] > 1:
            v[3 * b] = hr[t, 0] * w[t, 0]
            v[3 * b + 1] = hr[t, 1] * w[t, 1]
        if size[o, 1] > 1:
            v[3 * b + 2] = hr[o, 2] * w[o, 2] - (off[b] if angles else 0.0)


@njit(cache=True, inline="always")
def _joint_residual(v, con, angles):
    """Largest |residual| of the pins and locks at positions (``angles``) or velocities v."""
    cb, lb, lo = con[0], con[3], con[4]
    r = 0.0
    for i in range(cb.shape[0]):
        a, b = cb[i, 0], cb[i, 1]
        if b != GROUND:
            r = max(r, abs(v[3 * a] - v[3 * b]), abs(v[3 * a + 1] - v[3 * b + 1]))
    for m in range(lb.shape[0]):
        a, b = lb[m, 0], lb[m, 1]
        r = max(r, abs(v[3 * a + 2] - v[3 * b + 2] - (lo[m] if angles else 0.0)))
    return r


@njit(cache=True, inline="always")
def _correct(v, tg, rg, w, fb, arm, hr, u):
    """v -= W J^T u over the feet's rows (u per row), group by group."""
    for g in range(tg.shape[0]):
        hr[g, 0] = 0.0
        hr[g, 1] = 0.0
        hr[g, 2] = 0.0
    _add_feet(tg, rg, fb, arm, hr, u)
    for b in range(tg.shape[0]):
        v[3 * b] -= w[tg[b], 0] * hr[tg[b], 0]
        v[3 * b + 1] -= w[tg[b], 1] * hr[tg[b], 1]
        v[3 * b + 2] -= w[rg[b], 2] * hr[rg[b], 2]


@njit(cache=True, inline="always")
def _feet_velocity(qd, fb, arm, out):
    """J qd of the feet's rows into out; returns its largest |entry|."""
    r = 0.0
    for i in range(fb.shape[0]):
        b = fb[i]
        out[2 * i] = qd[3 * b] + arm[i, 0] * qd[3 * b + 2]
        out[2 * i + 1] = qd[3 * b + 1] + arm[i, 1] * qd[3 * b + 2]
        r = max(r, abs(out[2 * i]), abs(out[2 * i + 1]))
    return r


@njit(cache=True)
def phase_project(q, qd, con, red, minv, ws):
    """``dynamics.project`` of a phase with its ``reduction`` ``red`` (ws[3], ws[4]:
    scratch for the angles' sines and cosines): the pins and locks exactly (group
    means), then the feet's rows by the same Gauss-Newton steps in reduced
    coordinates, then the velocities likewise. Returns the largest residual found
    before projecting, as ``project`` does."""
    if not applies(red):
        return project(q, qd, con, minv)
    tg, rg, off, w, size = red[R_TG], red[R_RG], red[R_OFF], red[R_W], red[R_SIZE]
    fb, fr, hr, arm = red[R_FB], red[R_FR], red[R_HR], red[R_ARM]
    A, phi, u = red[R_A], red[R_V], red[R_U]
    cx = con[2]
    npt = con[0].shape[0]
    n = fb.shape[0]
    sn, cs = ws[3], ws[4]
    before = _joint_residual(q, con, True)
    for it in range(6):
        for b in range(tg.shape[0]):
            sn[b] = math.sin(q[3 * b + 2])
            cs[b] = math.cos(q[3 * b + 2])
        _feet_rows(tg, rg, w, fb, fr, arm, A, sn, cs)
        if it == 5:                 # dynamics.project's four steps are done
            break
        err = 0.0
        for i in range(n):          # foot i is point constraint i, on (cx[i], its z)
            b = fb[i]
            z0 = cx[npt + i] if cx.shape[0] > npt else 0.0
            phi[2 * i] = q[3 * b] - fr[i] * sn[b] - cx[i]
            phi[2 * i + 1] = q[3 * b + 1] - fr[i] * cs[b] - z0
            err = max(err, abs(phi[2 * i]), abs(phi[2 * i + 1]))
        if it == 0:                 # the residual as found; then the groups' means
            before = max(before, err)
            _group_means(q, tg, rg, off, w, size, hr, minv, True)
            continue
        if err < 1e-15:
            break
        if not _solve_spd(A, phi, u, 2 * n):
            return before
        _correct(q, tg, rg, w, fb, arm, hr, u)
    before = max(before, _joint_residual(qd, con, False), _feet_velocity(qd, fb, arm, phi))
    _group_means(qd, tg, rg, off, w, size, hr, minv, False)
    _feet_velocity(qd, fb, arm, phi)
    if _solve_spd(A, phi, u, 2 * n):
        _correct(qd, tg, rg, w, fb, arm, hr, u)
    return before
