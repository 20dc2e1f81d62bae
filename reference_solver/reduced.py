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
support, 4 x 4 in double support. ``phase_accel`` gives the accelerations and the
feet's forces of ``accel_ws``, and ``phase_project`` the projection of ``project``, in
exact arithmetic (the same equations in other coordinates; they agree to roundoff,
about 1e-15 relative); the pins' and locks' multipliers are not computed (the
integrator reads only the feet's).

Phases outside that case take ``accel_ws`` and ``project``: sliding feet (Coulomb
friction), a pin off a body's centre (VCRW3's hinge), VCRW3's feedback torque.
"""
from __future__ import annotations

import math

import numpy as np

from .dynamics import GROUND, _forces, accel_ws, project, sliding_count
from .jit import njit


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
    tuple ``red`` of ``phase_accel`` and ``phase_project``: the translation and the
    rotation group of each body (labels), each body's angle offset in its rotation
    group (theta_b + offset_b is the group's angle), the inverse mass (x, z, theta)
    of each group by its label, the size (translation, rotation) of each group by its
    label; scratch: a vector per group, the feet's bodies and lever arms, a matrix and
    two vectors of the feet's rows. Both label arrays are empty when the phase is
    outside the fast path's case."""
    minv = sysa[0]
    nq = minv.shape[0]
    nb = nq // 3
    cb, cr, lb, lo = con[0], con[1], con[3], con[4]
    npt = cb.shape[0]
    tg = np.arange(nb)
    rg = np.arange(nb)
    off = np.zeros(nb)
    w = np.zeros((nb, 3))
    size = np.zeros((nb, 2), np.int64)
    scratch = (np.empty((nb, 3)), np.empty(npt, np.int64), np.empty((npt, 2)),
               np.empty((2 * npt, 2 * npt)), np.empty(2 * npt), np.empty(2 * npt))
    eligible = sysa[8].shape[0] == nq and sliding_count(con) == 0
    for i in range(npt):
        if cb[i, 1] == GROUND:
            continue
        if cr[i, 0] != 0.0 or cr[i, 1] != 0.0:
            eligible = False
        _merge(tg, cb[i, 0], cb[i, 1])
    for m in range(lb.shape[0]):
        _merge(rg, lb[m, 0], lb[m, 1])
    if not eligible:
        return (np.empty(0, np.int64), np.empty(0, np.int64), off, w, size) + scratch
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
        for k in range(3):
            if w[g, k] > 0.0:
                w[g, k] = 1.0 / w[g, k]
    return (tg, rg, off, w, size) + scratch


@njit(cache=True, inline="always")
def _feet(con, red, sn, cs):
    """The feet's bodies and lever arms on their rotation (x row: -r cos theta, z row:
    r sin theta; dynamics._rows) into red; their lower-triangle Gram matrix
    J W J^T in reduced coordinates into red's matrix. Returns the number of feet."""
    tg, rg, w, fb, arm, A = red[0], red[1], red[3], red[6], red[7], red[8]
    cb, cr = con[0], con[1]
    n = 0
    for i in range(cb.shape[0]):
        if cb[i, 1] != GROUND:
            continue
        b = cb[i, 0]
        fb[n] = b
        arm[n, 0] = -cr[i, 0] * cs[b]
        arm[n, 1] = cr[i, 0] * sn[b]
        n += 1
    for i in range(n):
        ti, oi = tg[fb[i]], rg[fb[i]]
        for j in range(i + 1):
            same_t = tg[fb[j]] == ti
            wo = w[oi, 2] if rg[fb[j]] == oi else 0.0
            A[2 * i, 2 * j] = (w[ti, 0] if same_t else 0.0) + arm[i, 0] * arm[j, 0] * wo
            A[2 * i, 2 * j + 1] = arm[i, 0] * arm[j, 1] * wo
            A[2 * i + 1, 2 * j] = arm[i, 1] * arm[j, 0] * wo
            A[2 * i + 1, 2 * j + 1] = (w[ti, 1] if same_t else 0.0) + arm[i, 1] * arm[j, 1] * wo
    return n


@njit(cache=True, inline="always")
def _solve_spd(A, rhs, out, n):
    """Solve the leading n x n block of A (its lower triangle; overwritten by its
    Cholesky factor) against rhs into out. False when a pivot is not positive."""
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(n):
        s = rhs[i]
        for k in range(i):
            s -= A[i, k] * out[k]
        out[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= A[k, i] * out[k]
        out[i] = s / A[i, i]
    return True


@njit(cache=True, inline="always")
def _feet_to_groups(red, n, f):
    """Add J^T f (the feet's rows, forces f) to red's group vector."""
    tg, rg, hr, fb, arm = red[0], red[1], red[5], red[6], red[7]
    for i in range(n):
        t, o = tg[fb[i]], rg[fb[i]]
        hr[t, 0] += f[2 * i]
        hr[t, 1] += f[2 * i + 1]
        hr[o, 2] += arm[i, 0] * f[2 * i] + arm[i, 1] * f[2 * i + 1]


@njit(cache=True, inline="always")
def phase_accel(q, qd, sysa, con, red, qdd, lam, ws):
    """``accel_ws`` of a phase with its ``reduction`` ``red``: in reduced coordinates
    where the reduction applies (then lam holds the feet's rows only), else
    ``accel_ws`` itself. The feet are the point constraints on the floor, which come
    first (dynamics.System.constraints), so lam's rows are those of ``accel_ws``."""
    tg, rg, w, hr, A, rhs = red[0], red[1], red[3], red[5], red[8], red[9]
    if tg.shape[0] == 0:
        return accel_ws(q, qd, sysa, con, qdd, lam, ws)
    nb = tg.shape[0]
    h, sn, cs = ws[0], ws[3], ws[4]
    for b in range(nb):
        sn[b] = math.sin(q[3 * b + 2])
        cs[b] = math.cos(q[3 * b + 2])
    _forces(q, qd, sn, cs, sysa, h, ws[1], ws[2])
    hr[:, :] = 0.0
    for b in range(nb):
        hr[tg[b], 0] -= h[3 * b]
        hr[tg[b], 1] -= h[3 * b + 1]
        hr[rg[b], 2] -= h[3 * b + 2]
    n = _feet(con, red, sn, cs)
    # lambda = (J W J^T)^-1 (J W h - Jdot qdot); hr holds -h per group
    fb, arm = red[6], red[7]
    for i in range(n):
        b = fb[i]
        t, o = tg[b], rg[b]
        wb = qd[3 * b + 2] * qd[3 * b + 2]     # Jdot qdot: (r sin, r cos) theta'^2
        rot = w[o, 2] * hr[o, 2]
        rhs[2 * i] = -w[t, 0] * hr[t, 0] - arm[i, 0] * rot - arm[i, 1] * wb
        rhs[2 * i + 1] = -w[t, 1] * hr[t, 1] - arm[i, 1] * rot + arm[i, 0] * wb
    ok = _solve_spd(A, rhs, lam, 2 * n)
    # the groups' accelerations W (J^T lambda - h), then each body's
    _feet_to_groups(red, n, lam)
    for b in range(nb):
        qdd[3 * b] = w[tg[b], 0] * hr[tg[b], 0]
        qdd[3 * b + 1] = w[tg[b], 1] * hr[tg[b], 1]
        qdd[3 * b + 2] = w[rg[b], 2] * hr[rg[b], 2]
    return ok


@njit(cache=True, inline="always")
def _group_means(v, red, minv, angles):
    """Set each group's bodies to their M-weighted mean (positions when ``angles``:
    the angles with their group offsets; else velocities): the M-orthogonal
    projection onto the pins and locks, which are linear. Singletons stay as they are."""
    tg, rg, off, w, size, hr = red[0], red[1], red[2], red[3], red[4], red[5]
    nb = tg.shape[0]
    hr[:, :] = 0.0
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
def _correct(v, red, n, u):
    """v -= W J^T u over the feet's rows (u per row), group by group."""
    tg, rg, w, hr = red[0], red[1], red[3], red[5]
    hr[:, :] = 0.0
    _feet_to_groups(red, n, u)
    for b in range(tg.shape[0]):
        v[3 * b] -= w[tg[b], 0] * hr[tg[b], 0]
        v[3 * b + 1] -= w[tg[b], 1] * hr[tg[b], 1]
        v[3 * b + 2] -= w[rg[b], 2] * hr[rg[b], 2]


@njit(cache=True, inline="always")
def _feet_velocity(qd, red, n, out):
    """J qd of the feet's rows."""
    fb, arm = red[6], red[7]
    r = 0.0
    for i in range(n):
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
    before projecting (of the feet's positions: once the groups are averaged)."""
    tg = red[0]
    if tg.shape[0] == 0:
        return project(q, qd, con, minv)
    cb, cr, cx = con[0], con[1], con[2]
    npt = cb.shape[0]
    sn, cs = ws[3], ws[4]
    A, phi, u = red[8], red[9], red[10]
    fb = red[6]
    before = _joint_residual(q, con, True)
    _group_means(q, red, minv, True)
    n = 0
    for it in range(5):
        for b in range(tg.shape[0]):
            sn[b] = math.sin(q[3 * b + 2])
            cs[b] = math.cos(q[3 * b + 2])
        n = _feet(con, red, sn, cs)
        if it == 4:                 # dynamics.project's four steps are done
            break
        err = 0.0
        k = 0
        for i in range(npt):
            if cb[i, 1] != GROUND:
                continue
            b, r = fb[k], cr[i, 0]
            z0 = cx[npt + i] if cx.shape[0] > npt else 0.0
            phi[2 * k] = q[3 * b] - r * sn[b] - cx[i]
            phi[2 * k + 1] = q[3 * b + 1] - r * cs[b] - z0
            err = max(err, abs(phi[2 * k]), abs(phi[2 * k + 1]))
            k += 1
        if it == 0:
            before = max(before, err)
        if err < 1e-15:
            break
        if not _solve_spd(A, phi, u, 2 * n):
            return before
        _correct(q, red, n, u)
    before = max(before, _joint_residual(qd, con, False), _feet_velocity(qd, red, n, phi))
    _group_means(qd, red, minv, False)
    _feet_velocity(qd, red, n, phi)
    if _solve_spd(A, phi, u, 2 * n):
        _correct(qd, red, n, u)
    return before
