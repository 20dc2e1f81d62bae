"""The energy bookkeeping of a sampled reference run, for tests that check results
against the energy balance: mechanical energy (kinetic + gravity + springs), the
energy the dampers dissipate and the energy impacts take, computed from the samples
alone (q, qd at the sample and event instants), independently of the solver's own
bookkeeping (energy_input, SR)."""
from __future__ import annotations

import numpy as np
from scipy.integrate import simpson

from reference_solver.dynamics import spring_series


def energy_series(sys, p, q, qd, length) -> np.ndarray:
    """Kinetic + gravitational + elastic energy along samples [J]; the vectorised
    form of dynamics.mechanical_energy (checked against it)."""
    minv, mass, grav = sys.sysa[0], sys.sysa[1], sys.sysa[2]
    ke = 0.5 * (qd * qd / minv).sum(axis=1)
    nb = len(mass)
    pg = -sum(mass[b] * (grav[0] * q[:, 3 * b] + grav[1] * q[:, 3 * b + 1]) for b in range(nb))
    pe = 0.5 * p.k * ((length - p.L0) ** 2).sum(axis=1)
    return ke + pg + pe


def damper_integral(t: np.ndarray, power: np.ndarray, event_t) -> np.ndarray:
    """Cumulative integral of the damper power [J] at the samples that bound smooth
    stretches (events, impacts' before/after pairs, the ends; NaN elsewhere): Simpson's
    rule on each stretch, so the quadrature error (fourth order) stays far below the
    tolerances of the balance even for fast, heavily damped walks."""
    n = len(t)
    cut = {0, n - 1}
    same = np.nonzero(np.diff(t) == 0.0)[0]
    cut.update(same.tolist())
    cut.update((same + 1).tolist())
    for te in event_t:
        i = int(np.searchsorted(t, te, side="left"))
        if i < n and t[i] == te:
            cut.add(i)
    cut = sorted(cut)
    out = np.full(n, np.nan)
    out[0] = 0.0
    for a, b in zip(cut[:-1], cut[1:]):
        if t[b] == t[a]:
            seg = 0.0
        elif b - a == 1:
            seg = 0.5 * (power[a] + power[b]) * (t[b] - t[a])
        else:
            seg = float(simpson(power[a:b + 1], x=t[a:b + 1]))
        out[b] = out[a] + seg
    return out


def terms(sys, p, t, q, qd, event_t):
    """(E, dissipated, impact loss) at the samples [J]: the mechanical energy, and the
    cumulative energy taken by the dampers (sum c (dl/dt)^2, NaN off the stretch
    ends) and by impacts (1/2 dqd^T M dqd per before/after pair: Kelvin's theorem
    for an inelastic impact against workless constraints)."""
    length, tension = spring_series(sys, q, qd)
    E = energy_series(sys, p, q, qd, length)
    damper = tension - p.k * (length - p.L0)          # c dl/dt per element [N]
    power = (damper ** 2).sum(axis=1) / p.c if p.c > 0 else np.zeros(len(t))
    M = 1.0 / sys.minv
    jump = np.where(np.diff(t) == 0.0,
                    0.5 * (((qd[1:] - qd[:-1]) ** 2) * M).sum(axis=1), 0.0)
    return E, damper_integral(t, power, event_t), np.concatenate([[0.0], np.cumsum(jump)])
