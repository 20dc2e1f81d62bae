"""One continuous phase of the hybrid system, integrated in a single compiled call.

The integrator is Dormand-Prince 8(5,3) (DOP853, Hairer's coefficients as scipy ships
them) with its 7th-order dense output, ported to numba so that no Python runs inside
a phase. After every accepted step the state is projected (M-weighted) back onto the
constraint manifold of the phase (``dynamics.project``); the next step reuses the
derivative of the unprojected end point (first-same-as-last), which differs from the
projected one by the projection, below 1e-12.

A foot's touchdown guard is armed only once the foot is higher than an arming height
(gpar[P_ARM]), so a foot released at the floor is not taken for a landing while it is
still there.

Uneven ground (``terr``: the knots of a reference_solver.terrain.Profile; none for the
flat slope): a foot's height is taken above the profile at its x (the phase's state
is shifted by gpar[P_SHIFT] along x), and a held foot's force is split along the
surface at the point it holds (slope gpar[P_SLOPE + i] for contact i): normal and tangential
components for lift-off, the slip check and the reported peaks. On the flat slope
these are the floor force's z and x components, computed as before.

Events are zero crossings, from positive to <= 0, of guard functions (``G_*``
below) between two accepted steps, located on the dense output by the Illinois
variant of regula falsi, with the guard evaluated at the interpolated state (the
contact-force guards through a fresh solve of Eq. 11 there). The earliest located
event ends the phase; the caller (``hybrid``) decides what it means.

A foot's height can go below the floor and back within one step, positive at both
ends: the step size follows the state's error, which does not see the cos(angle) in
a foot's height (in a flight the state is nearly polynomial in t and the steps grow
to a large share of a turn). Such a touchdown is searched for on the dense output
(``_dip``) wherever a bound on the height's second derivative does not keep the foot
above the floor over the whole step.
"""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
from .jit import njit

from .dynamics import accel_ws, workspace
from . import reduced
from .reduced import applies, phase_project, reduction, stage_state
from .release import released_lift, wants_release
from .terrain import height_slope



def _dop853_tableau():
    """SciPy's DOP853 coefficients (Hairer's), read from their own small module so
    that the start of every command does not pay for importing scipy.integrate
    (0.3 s); the package import is the fallback where that file is not found."""
    scipy_dir = Path(importlib.util.find_spec("scipy").origin).parent
    path = scipy_dir / "integrate" / "_ivp" / "dop853_coefficients.py"
    if not path.is_file():
        from scipy.integrate._ivp import dop853_coefficients
        return dop853_coefficients
    spec = importlib.util.spec_from_file_location("_vcrw_dop853_coefficients", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_dop = _dop853_tableau()
_NS = _dop.N_STAGES                 # 12 stages (+1 FSAL)
_A = np.ascontiguousarray(_dop.A)   # (16, 16), rows 13..15 for the dense output
_C = np.ascontiguousarray(_dop.C)
_E3 = np.ascontiguousarray(_dop.E3)
_E5 = np.ascontiguousarray(_dop.E5)
_D = np.ascontiguousarray(_dop.D)   # (4, 16)
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0

# Guard layout (indices into the guard vector):
G_FOOT = 0      # 0..7: height z of each foot not in contact (touchdown)
G_NORMAL = 8    # 8, 9: normal force lambda_z of contact 0, 1 (lift-off)
G_SLIP = 10     # 10, 11 of contact 0, 1: no slip: mu lambda_z - |lambda_x| while
#                 checked (slip failure); Coulomb, held: mu lambda_z - |lambda_x| (it
#                 starts sliding); Coulomb, sliding: s x_foot' + SLIDE_EPS (it stops)
G_SPIN = 12     # rotation rate of the lead limb (the wheel stopping)
G_CHECK = 13    # 13, 14: lambda_z - slip check threshold of contact 0, 1 (not terminal:
#                 where the friction ratio is largest inside the checked region)
G_PAINLEVE = 15  # 15, 16: painleve value minus its margin of a sliding contact 0, 1
G_SPRING = 17   # 17..: spring length minus the collapse length

# Parameter vector gpar of a phase (indices):
P_MU, P_FMIN, P_LMIN, P_DIP, P_ARM, P_COULOMB, P_SLIDE_EPS, P_PAINLEVE = range(8)
#: Uneven ground: the phase's x shift [m], then the surface slopes at contacts 0, 1.
P_SHIFT, P_SLOPE = 8, 9
#: Uneven ground: bounds of the profile's |h'| and |h''| over all x (touchdown search).
P_HSLOPE, P_HCURV = 11, 12
GPAR_SIZE = 13

# Status codes of run_phase.
ST_END, ST_EVENT, ST_SMALL_STEP, ST_NONFINITE, ST_PENETRATION, ST_MAX_STEPS, ST_BUFFER = range(7)
STATUS_TEXT = ("reached the end time", "event", "step size underflow",
               "non-finite state or singular constraints", "a released foot sank below the "
               "floor deeper than the allowed dip", "too many integration steps",
               "sample buffer full")


@njit(cache=True, inline="always")
def _rhs(y, nq, sysa, con, red, f, lam, ws):
    """f = y' at y (accel_ws, or reduced.evaluate where its reduction applies)."""
    if applies(red):
        return reduced.evaluate(y, f, lam, sysa, red, ws)
    for k in range(nq):
        f[k] = y[nq + k]
    return accel_ws(y[:nq], y[nq:], sysa, con, f[nq:], lam, ws)


@njit(cache=True)
def _stages(first, stop, y, h, K, ytmp, nq, sysa, con, red, lam_tmp, ws):
    """Runge-Kutta stages first..stop-1 of the DOP853 tableau into the rows of K:
    the 11 of a step and its end point (stage 12: y + h sum_j B_j K_j, B = A[12]), or
    the 3 extra ones its dense output needs. ytmp and lam_tmp are left at the last
    stage; returns its ok (accel_ws)."""
    if applies(red):
        return reduced.stages(first, stop, y, h, _A, K, ytmp, lam_tmp, sysa, red, ws)
    ok = True
    for s in range(first, stop):
        stage_state(s, y, h, _A, K, ytmp)
        for k in range(nq):
            K[s, k] = ytmp[nq + k]
        ok = accel_ws(ytmp[:nq], ytmp[nq:], sysa, con, K[s, nq:], lam_tmp, ws)
    return ok


@njit(cache=True)
def contact_force(lam, i, gpar, terr):
    """(tangential, normal) force of the floor on contact i: lambda's x and z on the
    flat slope, its components along the surface it stands on otherwise."""
    lx, lz = lam[2 * i], lam[2 * i + 1]
    if terr[0].shape[0] == 0:
        return lx, lz
    s = gpar[P_SLOPE + i]
    c = 1.0 / math.sqrt(1.0 + s * s)
    return (lx + s * lz) * c, (lz - s * lx) * c


@njit(cache=True)
def _guards(y, nq, lam, sysa, con, nc, cspk, foot_body, foot_r, lead_body, gpar, terr, g,
            ws):
    """Fill g (see G_*). gpar (see P_*) = (mu, slip check min normal force [N], spring
    min length [m], released-foot dip limit [m], arming height [m], 1 for Coulomb
    friction (else no slip), sliding speed offset [m/s], painleve margin, the phase's
    x shift [m], surface slopes at contacts 0 and 1); terr: the profile's knots (see
    the module docstring). lam and the painleve values (ws[10]) come from the last
    ``_rhs`` at this state; ws[3], ws[4] take the sines and cosines of the angles."""
    mu, fmin, lmin = gpar[P_MU], gpar[P_FMIN], gpar[P_LMIN]
    pv, sn, cn = ws[10], ws[3], ws[4]
    for b in range(sn.shape[0]):
        sn[b] = math.sin(y[3 * b + 2])
        cn[b] = math.cos(y[3 * b + 2])
    coulomb = gpar[P_COULOMB] > 0.0
    cs, cb, cr = con[5], con[0], con[1]
    rough = terr[0].shape[0] > 0
    for k in range(8):
        g[G_FOOT + k] = 1.0
    for k in range(8):
        inc = False
        for i in range(nc):
            if cspk[i] == k:
                inc = True
        if not inc:
            b = foot_body[k]
            g[G_FOOT + k] = y[3 * b + 1] - foot_r[k] * cn[b]
            if rough:   # height above the ground under the foot
                xf = y[3 * b] - foot_r[k] * sn[b] + gpar[P_SHIFT]
                g[G_FOOT + k] -= height_slope(terr[0], terr[1], terr[2], xf)[0]
    for i in range(2):
        g[G_NORMAL + i] = 1.0
        g[G_SLIP + i] = 1.0
        g[G_CHECK + i] = 1.0
        g[G_PAINLEVE + i] = 1.0
    for i in range(nc):
        lx, lz = contact_force(lam, i, gpar, terr)
        g[G_NORMAL + i] = lz
        g[G_CHECK + i] = lz - fmin
        if not coulomb:
            # <= 0 exactly when the ratio exceeds mu while lz is at least the threshold
            g[G_SLIP + i] = max(mu * lz - abs(lx), fmin - lz)
        elif cs[i, 0] == 0.0:
            g[G_SLIP + i] = mu * lz - abs(lx)
        else:
            b, r = cb[i, 0], cr[i, 0]
            vx = y[nq + 3 * b] - r * cn[b] * y[nq + 3 * b + 2]
            g[G_SLIP + i] = cs[i, 0] * vx + gpar[P_SLIDE_EPS]
            g[G_PAINLEVE + i] = pv[i] - gpar[P_PAINLEVE]
    if nc == 2 and wants_release(sysa, nq):   # hook: VCRW3's reading (release.py)
        for i in range(2):
            g[G_NORMAL + i] = min(g[G_NORMAL + i], -released_lift(y, nq, sysa, con, i))
    g[G_SPIN] = y[nq + 3 * lead_body + 2] if lead_body >= 0 else 1.0
    sp_body, sp_r = sysa[3], sysa[4]
    for j in range(sp_body.shape[0]):
        a, b = sp_body[j, 0], sp_body[j, 1]
        ra, rb = sp_r[j, 0], sp_r[j, 1]
        dx = y[3 * a] - ra * sn[a] - y[3 * b] + rb * sn[b]
        dz = y[3 * a + 1] - ra * cn[a] - y[3 * b + 1] + rb * cn[b]
        g[G_SPRING + j] = math.sqrt(dx * dx + dz * dz) - lmin


@njit(cache=True)
def _foot_curv(y, f, nq, b, r, gpar):
    """A bound on |d^2/dt^2| of the height of a foot at radius r on body b over all
    angles, at the state y with derivative f: z'' + r (angle'^2 + |angle''|), and on
    uneven ground the profile's share through the foot's x'' and x' (P_HSLOPE, P_HCURV)."""
    w = y[nq + 3 * b + 2]
    turn = r * (w * w + abs(f[nq + 3 * b + 2]))
    vx = abs(y[nq + 3 * b]) + r * abs(w)
    return (abs(f[nq + 3 * b + 1]) + turn + gpar[P_HSLOPE] * (abs(f[nq + 3 * b]) + turn)
            + gpar[P_HCURV] * vx * vx)


@njit(cache=True)
def _dip(gi, curv, a, b, fa, fb, F, y, t, h, nq, lam, sysa, con, nc, cspk, foot_body,
         foot_r, lead_body, gpar, terr, ytmp, g_tmp, ws, stack):
    """The earliest [a, c] inside [a, b] with guard gi > 0 at a and <= 0 at c, for a
    guard > 0 at both ends whose second derivative is at most curv: bisection on the
    dense output of the step from (t, y), leaving out each part [u, v] where
    min(g(u), g(v)) > curv (v - u)^2 / 8 (the guard then stays above zero).
    Returns (a, c, g(a), g(c)); c is nan when there is no such part."""
    top = 0
    stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = a, b, fa, fb
    while top >= 0:
        u, v, fu, fv = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        top -= 1
        w = v - u
        if min(fu, fv) > 0.125 * curv * w * w or w <= 1e-13 * max(1.0, abs(v)):
            continue
        m = u + 0.5 * w
        _dense(F, y, t, h, m, ytmp)
        _guards(ytmp, nq, lam, sysa, con, nc, cspk, foot_body, foot_r, lead_body, gpar,
                terr, g_tmp, ws)
        fm = g_tmp[gi]
        if fm <= 0.0:
            return u, m, fu, fm
        if top + 2 >= stack.shape[0]:
            continue
        top += 1      # the right half under the left, so the left is searched first
        stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = m, v, fm, fv
        top += 1
        stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = u, m, fu, fm
    return a, math.nan, fa, fb


@njit(cache=True)
def _locate(gi, t, a, b, fa, fb, F, y, h, nq, sysa, con, red, nc, cspk, foot_body,
            foot_r, lead_body, gpar, terr, ytmp, fscr, lam_tmp, g_tmp, ws):
    """Bracket the zero of guard gi in [a, b] (ga > 0 >= gb) on the dense output of the
    step from (t, y) (Illinois regula falsi); returns (a, b, rhs calls), b on the <= 0
    side."""
    side = 0
    nf = 0
    for it in range(200):
        if b - a <= 4e-16 * max(1.0, abs(b)) + 1e-15:
            break
        c = b - fb * (b - a) / (fb - fa)
        if not (c > a and c < b):
            c = 0.5 * (a + b)
        _dense(F, y, t, h, c, ytmp)
        if gi >= G_NORMAL:
            _rhs(ytmp, nq, sysa, con, red, fscr, lam_tmp, ws)
            nf += 1
        _guards(ytmp, nq, lam_tmp, sysa, con, nc, cspk, foot_body, foot_r, lead_body,
                gpar, terr, g_tmp, ws)
        fc = g_tmp[gi]
        if fc > 0.0:
            if side == -1:
                fb *= 0.5
            a, fa = c, fc
            side = -1
        else:
            if side == 1:
                fa *= 0.5
            b, fb = c, fc
            side = 1
            if fc == 0.0:
                break
    return a, b, nf


@njit(cache=True)
def _vertex(t0, t1, t2, f0, f1, f2):
    """Largest value of the parabola through three points (f1 if degenerate)."""
    d1 = (f1 - f0) / (t1 - t0) if t1 > t0 else 0.0
    d2 = (f2 - f1) / (t2 - t1) if t2 > t1 else 0.0
    c2 = (d2 - d1) / (t2 - t0) if t2 > t0 else 0.0
    if c2 >= 0.0 or t1 <= t0:
        return f1
    # f(t) = f1 + b (t - t1) + c2 (t - t1)^2 with b the slope at t1
    b = d1 + c2 * (t1 - t0)
    return f1 - b * b / (4.0 * c2)


@njit(cache=True)
def _dense(F, y_old, t_old, h, t, out):
    x = (t - t_old) / h
    n = y_old.shape[0]
    for k in range(n):
        out[k] = 0.0
    m = F.shape[0]
    for i in range(m):
        row = m - 1 - i
        fac = x if i % 2 == 0 else 1.0 - x
        for k in range(n):
            out[k] = (out[k] + F[row, k]) * fac
    for k in range(n):
        out[k] += y_old[k]


@njit(cache=True)
def run_phase(t0, y0, t_stop, h0, rtol, atol, max_steps, sysa, con, nc, cspk,
              foot_body, foot_r, lead_body, gpar, terr, sample_dt, k_sample,
              s_t, s_y, s_lam, s_idx):
    """Integrate one phase from (t0, y0) until t_stop or the first event.

    y = [q, qd]. Samples at t = k sample_dt (k >= k_sample, t < event) go to rows
    s_idx.. of s_t, s_y, s_lam (contact forces, (lambda_x, lambda_z) of contact 0
    and 1); sample_dt <= 0 disables sampling.
    Returns (status, guard, t, y, h_next, k_sample, s_idx, peak normal force,
    peak checked friction ratio, accepted steps, rejected steps, rhs calls,
    largest constraint residual met before a projection).
    """
    n = y0.shape[0]
    nq = n // 2
    ncon = 2 * con[0].shape[0] + con[3].shape[0]
    ng = G_SPRING + sysa[3].shape[0]
    minv = sysa[0]
    fmin = gpar[P_FMIN]
    y = y0.copy()
    f = np.empty(n)
    lam = np.zeros(ncon)
    K = np.empty((16, n))
    F = np.empty((7, n))
    ytmp = np.empty(n)
    y_new = np.empty(n)
    f_new = np.empty(n)
    lam_new = np.zeros(ncon)
    lam_tmp = np.zeros(ncon)
    ws = workspace(nq, sysa[3].shape[0], ncon)
    red = reduction(sysa, con)
    g_old = np.empty(ng)
    g_new = np.empty(ng)
    g_tmp = np.empty(ng)
    armed = np.zeros(ng, np.bool_)
    free = np.ones(8, np.bool_)      # feet not in contact (touchdown guards)
    for i in range(nc):
        free[cspk[i]] = False
    curv = np.zeros(8)
    stack = np.empty((128, 4))
    y_ev = np.empty(n)
    scale = np.empty(n)
    n_acc = 0
    n_rej = 0
    n_fev = 0
    drift = 0.0
    dip = 0.0
    peak_n = 0.0
    peak_r = 0.0
    sampling = sample_dt > 0.0
    cap = s_t.shape[0]

    ok = _rhs(y, nq, sysa, con, red, f, lam, ws)
    n_fev += 1
    if not ok:
        return (ST_NONFINITE, -1, t0, y, h0, k_sample, s_idx, peak_n, peak_r,
                n_acc, n_rej, n_fev, drift, dip)
    _guards(y, nq, lam, sysa, con, nc, cspk, foot_body, foot_r, lead_body, gpar, terr,
            g_old, ws)
    for i in range(nc):
        lx, lz = contact_force(lam, i, gpar, terr)
        peak_n = max(peak_n, lz)
        if lz > fmin:
            peak_r = max(peak_r, abs(lx) / lz)
    for gi in range(ng):
        if g_old[gi] > (gpar[P_ARM] if gi < G_NORMAL else 0.0):
            armed[gi] = True
        elif gi >= G_NORMAL and not (gi == G_CHECK or gi == G_CHECK + 1):
            # a force, spin or length guard violated at the start
            return (ST_EVENT, gi, t0, y, h0, k_sample, s_idx, peak_n, peak_r,
                    n_acc, n_rej, n_fev, drift, dip)

    hist_t = np.array([t0, t0])
    hist_n = np.zeros((2, 2))
    for i in range(nc):
        hist_n[i, 0] = hist_n[i, 1] = contact_force(lam, i, gpar, terr)[1]
    t = t0
    h_abs = h0
    while True:
        if t >= t_stop:
            return (ST_END, -1, t, y, h_abs, k_sample, s_idx, peak_n, peak_r,
                    n_acc, n_rej, n_fev, drift, dip)
        if n_acc >= max_steps:
            return (ST_MAX_STEPS, -1, t, y, h_abs, k_sample, s_idx, peak_n, peak_r,
                    n_acc, n_rej, n_fev, drift, dip)
        min_step = 10.0 * (np.nextafter(t, np.inf) - t)
        rejected = False
        while True:
            if h_abs < min_step:
                return (ST_SMALL_STEP, -1, t, y, h_abs, k_sample, s_idx, peak_n,
                        peak_r, n_acc, n_rej, n_fev, drift, dip)
            t_new = t + h_abs
            if t_new > t_stop:
                t_new = t_stop
            h = t_new - t
            for k in range(n):
                K[0, k] = f[k]
            # stages 1..11, then y_new = y + h sum_j B_j K_j (B = A[12]) and its
            # derivative, the first stage of the next step (first-same-as-last)
            okn = _stages(1, _NS + 1, y, h, K, y_new, nq, sysa, con, red, lam_new, ws)
            n_fev += _NS
            for k in range(n):
                f_new[k] = K[_NS, k]
            e5 = 0.0
            e3 = 0.0
            finite = okn
            for k in range(n):
                scale[k] = atol + rtol * max(abs(y[k]), abs(y_new[k]))
                a5 = 0.0
                a3 = 0.0
                for j in range(_NS + 1):
                    a5 += _E5[j] * K[j, k]
                    a3 += _E3[j] * K[j, k]
                a5 /= scale[k]
                a3 /= scale[k]
                e5 += a5 * a5
                e3 += a3 * a3
                if not math.isfinite(y_new[k]):
                    finite = False
            if not finite:
                if h_abs <= min_step * 2:
                    return (ST_NONFINITE, -1, t, y, h_abs, k_sample, s_idx, peak_n,
                            peak_r, n_acc, n_rej, n_fev, drift, dip)
                h_abs *= _MIN_FACTOR
                rejected = True
                n_rej += 1
                continue
            if e5 == 0.0 and e3 == 0.0:
                err = 0.0
            else:
                err = h * e5 / math.sqrt((e5 + 0.01 * e3) * n)
            if err < 1.0:
                if err == 0.0:
                    factor = _MAX_FACTOR
                else:
                    factor = min(_MAX_FACTOR, _SAFETY * err ** (-1.0 / 8.0))
                if rejected:
                    factor = min(1.0, factor)
                h_next = h_abs * factor
                break
            h_abs *= max(_MIN_FACTOR, _SAFETY * err ** (-1.0 / 8.0))
            rejected = True
            n_rej += 1
        n_acc += 1

        _guards(y_new, nq, lam_new, sysa, con, nc, cspk, foot_body, foot_r, lead_body,
                gpar, terr, g_new, ws)
        fired = False
        for gi in range(ng):
            if armed[gi] and g_old[gi] > 0.0 and g_new[gi] <= 0.0:
                fired = True
        # feet above the floor at both ends that the curvature bound does not keep
        # above it in between (curv[k] > 0: search the step for a touchdown)
        dipping = False
        for k in range(8):
            gi = G_FOOT + k
            curv[k] = 0.0
            if free[k] and armed[gi] and g_old[gi] > 0.0 and g_new[gi] > 0.0:
                b = foot_body[k]
                # twice the larger end value: the bound's inputs change within a step
                c = 2.0 * max(_foot_curv(y, f, nq, b, foot_r[k], gpar),
                              _foot_curv(y_new, f_new, nq, b, foot_r[k], gpar))
                if min(g_old[gi], g_new[gi]) <= 0.125 * c * h * h:
                    curv[k] = c
                    dipping = True
        need_dense = fired or dipping or (sampling and k_sample * sample_dt <= t_new)
        if need_dense:
            _stages(_NS + 1, 16, y, h, K, ytmp, nq, sysa, con, red, lam_tmp, ws)
            n_fev += 3
            for k in range(n):
                dy = y_new[k] - y[k]
                F[0, k] = dy
                F[1, k] = h * f[k] - dy
                F[2, k] = 2.0 * dy - h * (f_new[k] + f[k])
                for i in range(4):
                    acc = 0.0
                    for j in range(16):
                        acc += _D[i, j] * K[j, k]
                    F[3 + i, k] = h * acc
        t_ev = np.inf
        g_ev = -1
        pend_r = 0.0
        pend_t = np.inf
        for k in range(8):
            if curv[k] > 0.0:
                gi = G_FOOT + k
                a, c, fa, fc = _dip(gi, curv[k], t, t_new, g_old[gi], g_new[gi], F, y, t,
                                    h, nq, lam_tmp, sysa, con, nc, cspk, foot_body, foot_r,
                                    lead_body, gpar, terr, ytmp, g_tmp, ws, stack)
                if math.isnan(c) or a >= t_ev:   # none, or after an earlier foot's
                    continue
                a, b, nf = _locate(gi, t, a, c, fa, fc, F, y, h, nq, sysa, con, red, nc,
                                   cspk, foot_body, foot_r, lead_body, gpar, terr, ytmp,
                                   y_ev, lam_tmp, g_tmp, ws)
                n_fev += nf
                if b < t_ev:
                    t_ev = b
                    g_ev = gi
        if fired:
            for gi in range(ng):
                if not (armed[gi] and g_old[gi] > 0.0 and g_new[gi] <= 0.0):
                    continue
                a, b, nf = _locate(gi, t, t, t_new, g_old[gi], g_new[gi], F, y, h, nq, sysa,
                                   con, red, nc, cspk, foot_body, foot_r, lead_body, gpar,
                                   terr, ytmp, y_ev, lam_tmp, g_tmp, ws)
                n_fev += nf
                if gi != G_CHECK and gi != G_CHECK + 1:
                    if b < t_ev:
                        t_ev = b
                        g_ev = gi
                    continue
                # lambda_z reached the slip check threshold from above: the friction
                # ratio there is the largest inside the checked region
                i = gi - G_CHECK
                _dense(F, y, t, h, a, ytmp)
                _rhs(ytmp, nq, sysa, con, red, y_ev, lam_tmp, ws)
                _guards(ytmp, nq, lam_tmp, sysa, con, nc, cspk, foot_body, foot_r,
                        lead_body, gpar, terr, g_tmp, ws)
                n_fev += 1
                lt, ln = contact_force(lam_tmp, i, gpar, terr)
                if a >= t_ev or ln <= 0.0:
                    continue
                ratio = abs(lt) / ln
                gs = G_SLIP + i
                if ratio <= gpar[P_MU] or gpar[P_COULOMB] > 0.0:   # Coulomb: in the cone
                    pend_r = max(pend_r, ratio)
                    pend_t = min(pend_t, a)
                elif g_old[gs] > 0.0 and g_tmp[gs] <= 0.0:
                    # the slip margin crossed zero inside this step: locate it
                    a2, b2, nf = _locate(gs, t, t, a, g_old[gs], g_tmp[gs], F, y, h, nq, sysa,
                                         con, red, nc, cspk, foot_body, foot_r, lead_body,
                                         gpar, terr, ytmp, y_ev, lam_tmp, g_tmp, ws)
                    n_fev += nf
                    if b2 < t_ev:
                        t_ev = b2
                        g_ev = gs
                elif a < t_ev:
                    t_ev = a
                    g_ev = gs
        if sampling:
            while True:
                ts = k_sample * sample_dt
                if ts > t_new or ts >= t_ev:
                    break
                if s_idx >= cap:
                    return (ST_BUFFER, -1, t, y, h_abs, k_sample, s_idx, peak_n, peak_r,
                            n_acc, n_rej, n_fev, drift, dip)
                _dense(F, y, t, h, ts, ytmp)
                _rhs(ytmp, nq, sysa, con, red, y_ev, lam_tmp, ws)
                n_fev += 1
                s_t[s_idx] = ts
                for k in range(n):
                    s_y[s_idx, k] = ytmp[k]
                for k in range(4):
                    s_lam[s_idx, k] = lam_tmp[k] if k < 2 * nc else 0.0
                s_idx += 1
                k_sample += 1
        if pend_t < t_ev:
            peak_r = max(peak_r, pend_r)
        if g_ev >= 0:
            _dense(F, y, t, h, t_ev, y_ev)
            phase_project(y_ev[:nq], y_ev[nq:], con, red, minv, ws)
            return (ST_EVENT, g_ev, t_ev, y_ev, h_next, k_sample, s_idx, peak_n, peak_r,
                    n_acc, n_rej, n_fev, drift, dip)
        for i in range(nc):
            lx, lz = contact_force(lam_new, i, gpar, terr)
            peak_n = max(peak_n, lz)
            if lz > fmin:
                peak_r = max(peak_r, abs(lx) / lz)
            # a local maximum of lambda_z between steps: the vertex of the parabola
            # through the last three step values
            if n_acc >= 2 and hist_n[i, 1] >= hist_n[i, 0] and hist_n[i, 1] >= lz:
                peak_n = max(peak_n, _vertex(hist_t[0], hist_t[1], t_new,
                                             hist_n[i, 0], hist_n[i, 1], lz))
            hist_n[i, 0] = hist_n[i, 1]
            hist_n[i, 1] = lz
        hist_t[0] = hist_t[1]
        hist_t[1] = t_new
        for k in range(8):
            if not armed[G_FOOT + k]:
                dip = max(dip, -g_new[G_FOOT + k])
                if g_new[G_FOOT + k] < -gpar[P_DIP]:
                    return (ST_PENETRATION, G_FOOT + k, t_new, y_new, h_next, k_sample,
                            s_idx, peak_n, peak_r, n_acc, n_rej, n_fev, drift, dip)
                if g_new[G_FOOT + k] > gpar[P_ARM]:
                    armed[G_FOOT + k] = True
        for gi in range(G_CHECK, G_CHECK + 2):
            if g_new[gi] > 0.0:
                armed[gi] = True
        drift = max(drift, phase_project(y_new[:nq], y_new[nq:], con, red, minv, ws))
        t = t_new
        for k in range(n):
            y[k] = y_new[k]
            f[k] = f_new[k]
        for gi in range(ng):
            g_old[gi] = g_new[gi]
        h_abs = h_next
