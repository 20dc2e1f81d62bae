"""VCRW3's controller inside the constrained dynamics: input-output linearisation.

The torque u enters the core as the generalized force u e (e = +1 on theta1, -1 on
theta5: +u on limb 1, -u on the upper body). With lambda from Eq. (11) the
accelerations are affine in u,

    qdd(u) = qdd(0) + u N e,   N e = M^-1 (e - J^T z),   z = (J M^-1 J^T)^-1 J M^-1 e,
    lambda(u) = lambda(0) - u z,

so theta5'' = A u - B holds exactly in every contact phase with A = (N e)[th5] and
B = -qdd(0)[th5] (N is the phase's constrained inverse inertia; A < 0: -u acts on
the upper body). The law
u = (v + B) / A with v = KP (theta5d - theta5) - KD theta5' (docs/model.md's stable sign)
then gives theta5'' = v.

Encoding (so the compiled core needs no new argument): sysa's tau of a controlled
walker is [tau_0 (nq, zeros), e (nq), KP, KD, theta5d, index of theta5, lift-off
reading (release.py)]; the core
reads only its first nq entries as a fixed input and calls ``feedback`` when tau is
longer (dynamics.accel). ``linalg.cholesky_solve`` leaves the Cholesky factor of
J M^-1 J^T in the lower triangle of its matrix, which ``feedback`` reuses.
"""
from __future__ import annotations

import math

import numpy as np
from .jit import njit

from .linalg import cholesky_substitute


def encode(nq: int, e: np.ndarray, KP: float, KD: float, theta5d: float, i5: int,
           release: bool = False) -> np.ndarray:
    """The tau array of a controlled walker (see the module docstring); ``release``
    selects the lift-off reading of release.py (the last entry, 1.0)."""
    return np.concatenate([np.zeros(nq), e, [KP, KD, theta5d, float(i5), float(release)]])


@njit(cache=True)
def io_terms(q, qd, tau, minv, J, Lfac, qdd0, z, Ne):
    """(u, A, B) at a state; fills z and N e. qdd0: accelerations with u = 0."""
    nq = q.shape[0]
    n = J.shape[0]
    w = np.empty(n)
    for i in range(n):
        s = 0.0
        for k in range(nq):
            s += J[i, k] * minv[k] * tau[nq + k]
        w[i] = s
    cholesky_substitute(Lfac, w, z)
    for k in range(nq):
        s = tau[nq + k]
        for i in range(n):
            s -= J[i, k] * z[i]
        Ne[k] = minv[k] * s
    return control_law(q, qd, tau, Ne, qdd0)


@njit(cache=True)
def control_law(q, qd, tau, Ne, qdd0):
    """(u, A, B): the law u = (v + B) / A with A = (N e)[th5], B = -qdd(0)[th5]."""
    nq = q.shape[0]
    KP, KD, th5d = tau[2 * nq], tau[2 * nq + 1], tau[2 * nq + 2]
    i5 = int(tau[2 * nq + 3])
    A = Ne[i5]
    B = -qdd0[i5]
    v = KP * (th5d - q[i5]) - KD * qd[i5]
    u = (v + B) / A
    return u, A, B


@njit(cache=True)
def feedback(q, qd, tau, minv, J, Lfac, qdd, lam):
    """Add the linearising torque's effect to qdd and lam in place (see module doc)."""
    nq = q.shape[0]
    n = J.shape[0]
    z = np.empty(n)
    Ne = np.empty(nq)
    io_terms(q, qd, tau, minv, J, Lfac, qdd, z, Ne)
    return apply_feedback(q, qd, tau, Ne, z, qdd, lam)


@njit(cache=True)
def apply_feedback(q, qd, tau, Ne, z, qdd, lam):
    """qdd += u N e, lam -= u z for the law's u (z: the multipliers of a unit
    torque, with the sign of the module docstring); False if u is not finite."""
    u, _, _ = control_law(q, qd, tau, Ne, qdd)
    for k in range(q.shape[0]):
        qdd[k] += u * Ne[k]
    for i in range(z.shape[0]):
        lam[i] -= u * z[i]
    return math.isfinite(u)
