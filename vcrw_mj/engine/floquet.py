"""MuJoCo's Floquet multipliers, from its own step-to-step return map.

MuJoCo has no Poincare map to differentiate, so the map is sampled: the section is the
instant a foot touches the floor (the state just before MuJoCo's soft impact begins),
relabelled as in reference_solver.cycle so that the rear foot is 1A and the landing
foot 2A. Its reduced coordinates are the exact section's (VCRW2: theta1..4, the foot
separation d, theta1'..4'; VCRW1: theta1, theta2, d, theta1', theta2'; rw8: theta1',
its geometry fixing the rest; tw4: the free limbs' states too) plus the
landing frame's centre velocity (x2', z2'), which the exact section need not carry
because its impact has already stopped the landing foot. The map P takes a reduced
state through MuJoCo's impact and one step to the next touchdown. Its Jacobian near
the gait's section state is fitted (least squares, z_{k+1} = c + J z_k) to the
touchdowns of a batch of walks (run_many, on threads) started from the section state
perturbed along each coordinate, STEPS steps each: MuJoCo's own gait scatters at the
section, so one difference per coordinate would be noise, and the later steps of
each walk add samples along the slow modes. The eigenvalues of J are the
multipliers; the two extra coordinates add two near zero (the impact removes them).
"""
from __future__ import annotations

import numpy as np

from reference_solver import cycle
from reference_solver.params import Params

from . import model as vm
from .contact import ContactSettings
from .events import Tracker, impact_window
from .rollout import Block, initial_state, run_many

#: ``GaitResult.floquet_method`` of the MuJoCo engine.
METHOD = "mujoco_return_map_least_squares"
#: The walkers whose one-step map is sampled: all but VCRW3, whose gait repeats after
#: four steps and whose map MuJoCo's scatter hides (docs/vcrw3.md).
MODELS = ("vcrw1", "vcrw2", "rw8", "tw4")
#: Perturbation of each reduced coordinate: rad, m, rad/s, m/s alike. MuJoCo's own
#: gait scatters at the section by up to about 6e-4 (the stance foot's soft contact
#: is never quite at rest), so the perturbation is well above that.
PERTURBATION = 1e-2
#: rw8's section is its rate alone (about 1.7 rad/s) and its map is smooth (a closed
#: form, docs/rw8.md): at 0.01 its estimate scattered by up to 0.07 with the length of
#: the walk before it, at 0.05 by 0.015 (0.577-0.601 against the exact 0.586 on its
#: four validation slopes, warm-up 20-100 s).
PERTURBATIONS = {"rw8": 5e-2}
#: Steps walked from each perturbed start; every touchdown is a sample of the map.
STEPS = 6
#: Next to the edge of the walking band a perturbed walk can stop; the perturbation
#: then shrinks by these factors before the estimate gives up.
SHRINK = (1.0, 0.3, 0.1)
#: A perturbed rollout stops this long after its start if no step closed [s].
STEP_LIMIT_S = 5.0
#: Touchdowns before this time are the start's own landing, not the map's image [s].
FIRST_CROSSING_S = 0.05


def section_reduced(model: str, p: Params, q: np.ndarray, qd: np.ndarray,
                    rear: int) -> np.ndarray:
    """Reduced coordinates of a state at a touchdown whose rear foot is spoke ``rear``."""
    q1, qd1 = cycle.relabel(q, qd, rear)
    return np.concatenate([cycle.reduce(model, p, q1, qd1), qd1[3:5]])


#: The limbs that move with the landing foot (frame 2's limbs 2 and 4; rw8's one body;
#: tw4's limb 2): the section's last two coordinates are their centre's velocity.
LANDING_LIMBS = {"rw8": (0, 1, 2, 3), "tw4": (1,)}


def section_state(model: str, p: Params, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper-coordinate state of reduced coordinates z: the exact section's state
    (reference_solver.cycle.section_state: foot 1A held at x = 0, foot 2A touching the
    floor at x = d), with the landing limbs' centre moving at (z[-2], z[-1]) instead of
    about 2A."""
    z = np.asarray(z, float)
    q, qd = cycle.section_state(model, p, z[:-2])
    for limb in LANDING_LIMBS.get(model, (1, 3)):
        qd[3 * limb:3 * limb + 2] = z[-2:]
    return q, qd


class SectionRecorder:
    """A run's consumer: feeds its Tracker and keeps the reduced state at each touchdown
    that advances the ring (extrapolated from the last two samples before it)."""

    def __init__(self, model: str, p: Params, tracker: Tracker):
        self.model, self.p, self.tracker = model, p, tracker
        self.z: list[np.ndarray] = []
        self.t: list[float] = []            # the touchdowns' times
        self._seen = 0
        self._tail: tuple | None = None     # (t, q, qd) of the previous block's last 2

    def __call__(self, b: Block) -> bool:
        done = self.tracker.feed(b)
        t, q, qd = b.t, b.q, b.qd
        if self._tail is not None:
            t, q, qd = (np.r_[self._tail[0], t], np.vstack([self._tail[1], q]),
                        np.vstack([self._tail[2], qd]))
        for t_td, rear in self.tracker.touchdowns[self._seen:]:
            i = int(np.searchsorted(t, t_td)) - 1
            if i < 1:
                continue
            acc = (qd[i] - qd[i - 1]) / (t[i] - t[i - 1])
            h = t_td - t[i]
            self.z.append(section_reduced(self.model, self.p, q[i] + qd[i] * h + 0.5 * acc * h * h,
                                          qd[i] + acc * h, rear))
            self.t.append(t_td)
        self._seen = len(self.tracker.touchdowns)
        self._tail = (t[-2:], q[-2:], qd[-2:])
        return done


def walk_sections(model: str, p: Params, contact: ContactSettings, zs: list[np.ndarray],
                  steps: int, nthread: int | None = None) -> list[list[np.ndarray]]:
    """From each reduced state, MuJoCo's impact and ``steps`` steps: the reduced
    states at the touchdowns that follow (fewer if the walk failed)."""
    m = vm.build(model, p, contact, physics=True)
    states = [initial_state(model, m, *section_state(model, p, z)) for z in zs]
    recorders = [SectionRecorder(model, p, Tracker(p, stance="1A", keep_events=False,
                                                   impact_window=impact_window(contact)))
                 for _ in zs]

    def after(rec: SectionRecorder) -> list[np.ndarray]:
        # the landing of 2A at the start is not a crossing of the map; the next are
        return [z for z, t in zip(rec.z, rec.t) if t > FIRST_CROSSING_S][:steps]

    def consumer(rec: SectionRecorder):
        def consume(b: Block) -> bool:
            return rec(b) or len(after(rec)) >= steps
        return consume

    run_many(model, [m] * len(zs), [p] * len(zs), states, [consumer(r) for r in recorders],
             t_max=steps * STEP_LIMIT_S, contact=contact, nthread=nthread)
    return [after(r) if r.tracker.failure is None else [] for r in recorders]


def multipliers(model: str, p: Params, contact: ContactSettings, z_star: np.ndarray,
                nthread: int | None = None) -> tuple[np.ndarray, float] | None:
    """(The Floquet multipliers near the gait's section state z_star, largest first,
    the perturbation used), or None if a perturbed walk failed at every size in SHRINK: z_{k+1} = c + J z_k
    fitted by least squares over the touchdowns of walks started at z_star +-
    PERTURBATION (PERTURBATIONS for the walkers it names) along each coordinate
    (module docstring)."""
    n = len(z_star)
    for size in PERTURBATIONS.get(model, PERTURBATION) * np.array(SHRINK):
        eye = np.eye(n) * size
        starts = [z_star + e for e in eye] + [z_star - e for e in eye]
        walks = walk_sections(model, p, contact, starts, STEPS, nthread)
        if all(len(w) == STEPS for w in walks):
            break
    else:
        return None
    before = np.array([z for z0, w in zip(starts, walks) for z in [z0] + w[:-1]])
    after = np.array([z for w in walks for z in w])
    fit, *_ = np.linalg.lstsq(np.column_stack([before, np.ones(len(before))]), after,
                              rcond=None)
    ev = np.linalg.eigvals(fit[:n].T)
    return ev[np.argsort(-np.abs(ev))], float(size)
