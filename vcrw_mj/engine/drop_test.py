"""The drop test in MuJoCo, from the same release as the exact engine's
(reference_solver.drop_test).

The walker falls from geometry.drop_start onto level ground and is followed for the
exact engine's window after its first contact, at the settings' finest step (where
their time constant and damping ratio apply). MuJoCo's contact is soft, so besides the
impulse (the walker's change of momentum over IMPULSE_TIMECONSTS contact time constants
after the touchdown) it gives a finite peak contact force. That force is set by the
contact's stiffness (its time constant and damping ratio, reported beside it) and by
where in a step the foot first touches: it is MuJoCo's, not the walker's. The springs'
peaks are the walker's, and comparable.
"""
from __future__ import annotations

import time

import mujoco
import numpy as np

from reference_solver.drop_test import DROP_WINDOW_S
from reference_solver.geometry import (SPOKES, drop_start, spoke_limb, spoke_sign,
                                       spring_lengths)
from reference_solver.params import SPRINGLESS_MODELS, Params
from reference_solver.records import DropResult

from . import model as vm
from .contact import DEFAULT, ContactSettings
from .events import CONTACT_FORCE_EPS
from .names import Layout
from .stepper import untimed

ENGINE = "mujoco"
#: The first contact's impulse is the change of momentum over this many contact time
#: constants after the touchdown. The transient is not over by then at damping ratio 2
#: (mj-contact-3: 0.5 ms, so a 5 ms window): the over-damped contact's slow mode has the
#: time constant dampratio (dampratio + sqrt(dampratio^2 - 1)) timeconst = 3.7 ms, the
#: foot is still backing out of the floor, and rw8's impulse reads 2.9 % (from 0.3 m) to
#: 3.9 % (0.5 m) above the exact one, within 1 % only from 40 time constants on. A longer
#: window takes in more of the springs' pull on the landing frame, which the exact impulse
#: leaves out (VCRW1 from 0.3 m: +9.7 % at 10, +17 % at 20, +35 % at 40), so it stays 10.
IMPULSE_TIMECONSTS = 10


def drop(model: str, p: Params, height: float, spin: float = 0.0,
         contact: ContactSettings | None = None, window: float = DROP_WINDOW_S) -> DropResult:
    """Drop ``model`` from ``height`` [m] with ``spin`` [rad/s] onto level ground."""
    wall = time.perf_counter()
    c = DEFAULT if contact is None else contact
    m = vm.build(model, p, c, physics=True)
    d = mujoco.MjData(m)
    lay = Layout.of(model, m)
    q0, qd0 = drop_start(model, p, height, spin)
    vm.set_paper_state(model, m, d, q0, qd0)
    dt = m.opt.timestep
    t_max = 4 * np.sqrt(2 * max(height, 1e-9) / p.g) + 1.0 + window
    n = int(np.ceil(t_max / dt))
    force, length, rate = np.empty((n, 8, 2)), np.empty((n, 8)), np.empty((n, 8))
    qpos, qvel = np.empty((n, m.nq)), np.empty((n, m.nv))
    first = None
    end = n
    with untimed():                     # MuJoCo's profiling clock off (stepper)
        for i in range(n):
            qpos[i], qvel[i] = d.qpos, d.qvel     # the state each sensor reading belongs to
            mujoco.mj_step(m, d)
            force[i] = lay.foot_forces(d.sensordata)
            length[i] = lay.spring_lengths(d.sensordata)
            rate[i] = lay.spring_rates(d.sensordata)
            down = force[i, :, 1] > CONTACT_FORCE_EPS
            if first is None and down.any():
                first, k = i, int(np.argmax(force[i, :, 1]))
            elif first is not None and (down[np.arange(8) != k].any() or i * dt >= first * dt + window):
                end = i + 1
                break
    if first is None:
        raise FloatingPointError(f"no foot reached the floor within {t_max:.3g} s")
    q, qd = (vm.paper_from_qpos(model, qpos[:end]),
             vm.paper_from_qvel(model, qpos[:end], qvel[:end]))
    sl = slice(first, end)
    tension = p.k * (length[sl] - p.L0) + p.c * rate[sl]
    springs = model not in SPRINGLESS_MODELS    # rw8's tendons are inert (models/rw8.xml)
    # RK4's inner stages feel the contact a step before the sensors do: "before" is two
    # steps ahead of the first reading, "after" the end of the contact's transient
    before = max(0, first - 2)
    after = min(end, first + int(round(IMPULSE_TIMECONSTS * c.timeconst / dt))) - 1
    # the impact's impulse is the walker's change of momentum over the window: the
    # floor's impulse less gravity's, M g times the window (0.2 N s for rw8 over 5 ms),
    # which the exact impact's instant does not have
    momentum = lambda i: p.m * qd[i].reshape(4, 3)[:, :2].sum(axis=0)  # noqa: E731
    impulse = momentum(after) - momentum(before)
    limb, r = spoke_limb(k), spoke_sign(k) * p.L
    th, w = q[before, 3 * limb + 2], qd[before, 3 * limb + 2]
    other = [SPOKES[j] for j in range(8) if j != k and force[end - 1, j, 1] > CONTACT_FORCE_EPS]
    l_release = spring_lengths(q0, p)
    return DropResult(
        model=model, engine=ENGINE, params=p.as_dict(model), height=height, spin=spin,
        landing_foot=SPOKES[k], t_impact=float(first * dt),
        impact_speed=float(-(qd[before, 3 * limb + 1] + r * np.sin(th) * w)),
        impulse=[float(impulse[0]), float(impulse[1])],
        limb_impulse=[float(np.hypot(*(p.m * (qd[after, 3 * i:3 * i + 2]
                                             - qd[before, 3 * i:3 * i + 2])))) for i in range(4)],
        kinetic_energy=_kinetic(p, qd[before]),
        energy_impact=_kinetic(p, qd[before]) - _kinetic(p, qd[after]),
        energy_damped=float(np.sum(p.c * rate[sl] ** 2) * dt) if springs else 0.0,
        peak_spring_force=float(tension.max()) if springs else 0.0,
        spring_force_release=float(np.max(p.k * (l_release - p.L0))) if springs else 0.0,
        max_deformation=float(np.max(np.abs(length[sl] - l_release))),
        peak_contact_force=float(force[sl, :, 1].max()), contact=c.as_dict(),
        window=float((end - 1 - first) * dt),
        ended=(f"foot {other[0]} reached the floor {(end - 1 - first) * dt:.4g} s after "
               "the impact") if other else f"followed for {window:g} s on the landing foot",
        wall_time_s=time.perf_counter() - wall)


def _kinetic(p: Params, qd: np.ndarray) -> float:
    """Kinetic energy [J] of the four limbs (masses m, inertias m a^2)."""
    return 0.5 * float(np.sum(qd * qd * np.tile([p.m, p.m, p.inertia], 4)))
