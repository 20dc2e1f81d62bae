"""VCRW3's alternative lift-off reading: release a foot as soon as releasing it is
consistent (docs/vcrw3.md, "Which foot lifts when").

A rigid contact that releases a foot in both directions at once (the no-slip reading)
lets a loaded foot in double support have two consistent continuations, with or
without the controller (docs/vcrw3.md): held (lambda_z > 0, docs/model.md's reading:
held until lambda_z falls through zero) and released (the free foot accelerates
upward). A compliant contact that sticks stays on the held branch, while one whose
force jumps at zero penetration (MuJoCo's at its default impedance) flickers off it
where the released one becomes consistent. Under the reading "consistent_release"
(control.encode(..., release=1)) the lift-off guard of each foot in double support is
min(lambda_z, -M z''_free), z''_free the foot's vertical acceleration in the phase
without it (controlled), M the walker's mass: it fires at whichever comes first.
"""
from __future__ import annotations

import math

import numpy as np
from .jit import njit

from .dynamics import accel


@njit(cache=True)
def released_lift(y, nq, sysa, con, i):
    """M z''_free of contact i: its foot's vertical acceleration [m/s^2] times the
    total mass, in the controlled phase without that contact."""
    cb, cr, cx, lb, lo, cs = con
    npt = cb.shape[0]
    cb2 = np.empty((npt - 1, 2), np.int64)
    cr2 = np.empty((npt - 1, 2))
    cx2 = np.empty(npt - 1)
    cs2 = np.empty((npt - 1, 2))
    j = 0
    for r in range(npt):
        if r != i:
            cb2[j] = cb[r]
            cr2[j] = cr[r]
            cx2[j] = cx[r]
            cs2[j] = cs[r]
            j += 1
    q = y[:nq]
    qd = y[nq:2 * nq]
    qdd = np.empty(nq)
    lam = np.empty(2 * (npt - 1) + lb.shape[0])
    accel(q, qd, sysa, (cb2, cr2, cx2, lb, lo, cs2), qdd, lam)
    b = cb[i, 0]
    r = cr[i, 0]
    th, w = q[3 * b + 2], qd[3 * b + 2]
    zdd = qdd[3 * b + 1] + r * math.sin(th) * qdd[3 * b + 2] + r * math.cos(th) * w * w
    mass = 0.0
    for k in range(sysa[1].shape[0]):
        mass += sysa[1][k]
    return mass * zdd


@njit(cache=True)
def wants_release(sysa, nq):
    tau = sysa[8]
    return tau.shape[0] > 2 * nq + 4 and tau[2 * nq + 4] > 0.0
