"""The drop test of the exact model: impact resistance when falling (docs/family.md).

The walker is released in its nominal shape, still or spinning about its centre, with
its lowest foot ``height`` above level ground (geometry.drop_start). It falls (a
flight phase, springs acting), its first foot lands in a perfectly inelastic impact
(the foot held, docs/model.md's impact), and it is followed on that one foot for
``window`` seconds, or until another foot reaches the floor or the foot lifts. Reported:
the floor's impulse and each limb's share of it, the energy the impact dissipates and
the energy the dampers dissipate afterwards, the peak spring tension and the largest
change of a spring's length after the impact.

The phases are integrated by ``integrator.run_phase`` directly, without the walking
logic of ``hybrid`` (its touchdown order and its guard on the stance limb stopping mean
nothing for a walker standing on one foot after a fall).
"""
from __future__ import annotations

import math
import time

import numpy as np

from . import integrator as ig
from .dynamics import (apply_impact, build_system, forces, mechanical_energy, solve_accel,
                       spring_series)
from .geometry import SPOKES, drop_start
from .hybrid import ATOL, MAX_STEPS_PER_PHASE, RTOL, Options
from .params import Params
from .records import DropResult
from .terrain import FLAT

ENGINE = "reference"
#: How long the walker is followed after its first impact [s].
DROP_WINDOW_S = 0.5
#: Sample interval of the post-impact phase, where the spring peaks are read [s]
#: (the springs' fastest period is some 40 ms: 0.1 ms resolves a peak to 1e-5).
DROP_SAMPLE_DT = 1e-4
#: The guards' settings: the walker's, with no released foot to limit (no lift-off
#: before the window ends is followed).
_OPTIONS = Options(release_dip_max=math.inf)


def _phase(sys, p, t, q, qd, contacts, t_stop, sample_dt=0.0):
    """One phase with ``contacts`` held; returns (status, guard, t, q, qd, samples)."""
    nq = sys.nq
    con = sys.constraints(contacts)
    nc = len(contacts)
    cspk = np.array([k for k, _ in contacts] + [-1] * (2 - nc), np.int64)
    gpar = _OPTIONS.phase_params(p, sys.model)
    cap = int(math.ceil((t_stop - t) / sample_dt)) + 2 if sample_dt > 0 else 0
    s_t, s_y, s_lam = np.empty(cap), np.empty((cap, 2 * nq)), np.empty((cap, 4))
    k0 = int(math.ceil(t / sample_dt)) if sample_dt > 0 else 0
    out = ig.run_phase(float(t), np.concatenate([q, qd]), float(t_stop), 1e-4, RTOL, ATOL,
                       MAX_STEPS_PER_PHASE, sys.sysa, con, nc, cspk, sys.foot_body,
                       sys.foot_r, -1, gpar, FLAT.arrays(), sample_dt, k0, s_t, s_y,
                       s_lam, 0)
    status, gi, t1, y1, n = out[0], out[1], out[2], out[3], out[6]
    return status, gi, t1, y1[:nq].copy(), y1[nq:].copy(), (s_t[:n], s_y[:n])


def drop(model: str, p: Params, height: float, spin: float = 0.0,
         window: float = DROP_WINDOW_S) -> DropResult:
    """Drop ``model`` from ``height`` [m] with ``spin`` [rad/s] onto level ground."""
    wall = time.perf_counter()
    sys = build_system(model, p)
    nq = sys.nq
    q, qd = drop_start(model, p, height, spin)
    _, ln0, f0 = forces(sys, q, qd)            # the springs at release
    t_fall = math.sqrt(2 * max(height, 1e-9) / p.g)
    status, gi, t, q, qd, _ = _phase(sys, p, 0.0, q, qd, [], 4 * t_fall + 1.0)
    if status != ig.ST_EVENT or not ig.G_FOOT <= gi < ig.G_NORMAL:
        raise FloatingPointError(f"the fall ended without a landing ({ig.STATUS_TEXT[status]})")
    k = gi - ig.G_FOOT
    b = sys.foot_body[k]
    x_foot = q[3 * b] - sys.foot_r[k] * math.sin(q[3 * b + 2])
    contacts = [(k, x_foot)]
    ke = lambda v: 0.5 * float(np.sum(v * v / sys.minv))  # noqa: E731
    ke_before = ke(qd)
    qd_plus, lam = apply_impact(sys, q, qd, contacts)
    impulse = lam[:2].copy()
    limb_impulse = [float(np.hypot(*(p.m * (qd_plus[3 * i:3 * i + 2] - qd[3 * i:3 * i + 2]))))
                    for i in range(4)]
    e_after = mechanical_energy(sys, q, qd_plus)
    e_impact = ke_before - ke(qd_plus)
    _, lam_n = solve_accel(sys, q, qd_plus, contacts)
    if lam_n[1] < 0:
        ended, t_end, q_end, qd_end, samples = (
            f"foot {SPOKES[k]} left the floor at once (normal force {lam_n[1]:.3g} N)",
            t, q, qd_plus, (np.array([t]), np.concatenate([q, qd_plus])[None]))
    else:
        status, gi, t_end, q_end, qd_end, samples = _phase(
            sys, p, t, q, qd_plus, contacts, t + window, DROP_SAMPLE_DT)
        ended = _why(status, gi, t_end - t, window)
    st, sy = samples
    ln, f = spring_series(sys, np.vstack([q[None], sy[:, :nq]]),
                          np.vstack([qd_plus[None], sy[:, nq:]]))
    e_end = mechanical_energy(sys, q_end, qd_end)
    return DropResult(
        model=model, engine=ENGINE, params=p.as_dict(model), height=height, spin=spin,
        landing_foot=SPOKES[k], t_impact=float(t),
        impact_speed=float(-(qd[3 * b + 1] + sys.foot_r[k] * math.sin(q[3 * b + 2])
                             * qd[3 * b + 2])),
        impulse=[float(impulse[0]), float(impulse[1])], limb_impulse=limb_impulse,
        kinetic_energy=float(ke_before),
        energy_impact=float(e_impact),
        energy_damped=float(e_after - e_end),
        peak_spring_force=float(f.max()),
        spring_force_release=float(f0.max()),
        max_deformation=float(np.max(np.abs(ln - ln0))),
        peak_contact_force=None, contact=None, window=float(t_end - t), ended=ended,
        wall_time_s=time.perf_counter() - wall)


def _why(status, gi, dt, window) -> str:
    if status == ig.ST_END:
        return f"followed for {window:g} s on the landing foot"
    if status == ig.ST_EVENT and ig.G_FOOT <= gi < ig.G_NORMAL:
        return f"foot {SPOKES[gi - ig.G_FOOT]} reached the floor {dt:.4g} s after the impact"
    if status == ig.ST_EVENT and ig.G_NORMAL <= gi < ig.G_SLIP:
        return f"the landing foot lifted {dt:.4g} s after the impact"
    if status == ig.ST_EVENT and ig.G_SLIP <= gi < ig.G_SPIN:
        return f"the landing foot slipped {dt:.4g} s after the impact (friction ratio > mu)"
    if status == ig.ST_EVENT and gi >= ig.G_SPRING:
        return f"spring {gi - ig.G_SPRING} collapsed {dt:.4g} s after the impact"
    return f"{ig.STATUS_TEXT[status]} {dt:.4g} s after the impact"
