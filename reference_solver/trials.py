"""Many short walks of the exact solver: MFPT trials on their grounds, basin points
from their starts (the same call as vcrw_mj.engine.trials), and the step-to-step return
map on random ground that the Markov chain of vcrw_mj.studies.markov is built from.

A trial walks from a start (the default start unless given) on its own ground until it
fails or completes ``max_steps`` steps, and returns a records.Run with its steps and
failure only (None: still walking after ``max_steps`` steps, a censored trial): no
samples and no profile, so that thousands of them stay small. The trials of one call
run one after another in this process; studies spread calls over processes. A rough
ground is built as the walk goes (terrain.GroundAhead: the same knots, so the same
walk, as on the profile built for ``max_steps`` steps at once).

Section states (``SectionState``): the walker just after a landing that advanced the
ring, both feet held, relabelled so that the rear foot is 1A and the landed one 2A
(cycle.relabel) and moved along x so that the rear foot is at x = 0, with the ground's
height (above the mean slope: the rough ground is stationary about it) and slope
under both feet and under every other foot that is near the ground (``NEAR_SIGMAS``).
``step_from`` walks one step from such a state on a ground that passes through those
points (terrain.RoughSpec.conditioned).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .cycle import reduce, relabel, section_modes
from .dynamics import FREE, build_system
from .engine import ENGINE, check_on_profile
from .geometry import default_start, feet
from .hybrid import STEP_TIMEOUT, Options, walk
from .params import Params
from .records import Failure, Run
from .terrain import GroundAhead, Profile, RoughSpec, TerrainSpec, ground, lift_onto

#: Integrator tolerance of trials and of the chain's steps (relative; the walks of
#: ``engine`` use hybrid.RTOL, 1e-10). A trial needs each step's outcome, not its
#: period to 1e-10: at 1e-9 it takes a quarter fewer integration steps, and 100 MFPT
#: trials at sigma = 6 mm (VCRW2, up to 500 steps) end at the same step for the same
#: reason as at 1e-10 (and at 1e-8); step periods differ by about 2e-10.
TRIAL_OPTIONS = Options(rtol=1e-9)
#: A foot that is not held is near the ground at a section when its clearance above
#: it is below this many sigma (the rough ground's height standard deviation), and
#: the section state keeps the ground under it. A step's new ground, conditioned on
#: the state's points, differs from the walk's own at any other point by a normal of
#: standard deviation at most sqrt(2) sigma, so it rises to a foot 6 sigma up with
#: probability Phi(-6 / sqrt(2)) = 1.1e-5: below one in a chain's 6400 transitions.
#: At sigma = 10 mm (20 walks of up to 50 steps each) tw4's trailing foot 4B hangs
#: 0-120 mm (median 33 mm) above the ground behind the rear foot; the lowest of the
#: other feet are VCRW1's and VCRW2's 4B at 93 mm, rw8's at 108 mm and tw4's 3A at
#: 138 mm, so only tw4 has near feet (docs/robustness.md).
NEAR_SIGMAS = 6.0


@dataclass
class SectionState:
    """A walker just after a ring-advancing landing (see the module docstring)."""

    q: np.ndarray            # paper coordinates, rear foot 1A at x = 0, fore foot 2A
    qd: np.ndarray
    heights: tuple           # the ground's height under the rear and the fore foot [m]
    fore_x: float            # x of the fore foot [m]
    slopes: tuple            # the ground's slope under the rear and the fore foot
    near: tuple = ()         # (x, height, slope) of the ground under each near foot

    def features(self, model: str, p: Params) -> np.ndarray:
        """The numbers a chain bins on: cycle.reduce's state, the feet's height
        difference and the fore foot's height above the mean slope (where the ground
        ahead tends to return to). Not the near feet's ground: how many feet are near
        changes from state to state, and the bins need as many numbers for every
        state; the reduced state holds where those feet are."""
        return np.append(reduce(model, p, self.q, self.qd),
                         [self.heights[1] - self.heights[0], self.heights[1]])

    def feet(self) -> list[tuple]:
        """(x, height, slope) of the ground under the rear, the fore and the near
        feet: the points a step's new ground must pass through."""
        return [(0.0, self.heights[0], self.slopes[0]),
                (self.fore_x, self.heights[1], self.slopes[1]), *self.near]

    def to_list(self) -> list:
        """The numbers, then one list [x, height, slope] per near foot (none: the
        form written before near feet were kept, which ``from_list`` still reads)."""
        return [*self.q.tolist(), *self.qd.tolist(), *self.heights, self.fore_x,
                *self.slopes, *[list(pt) for pt in self.near]]

    @classmethod
    def from_list(cls, v) -> "SectionState":
        near = tuple(tuple(float(c) for c in pt) for pt in v if isinstance(pt, list))
        v = np.asarray([c for c in v if not isinstance(c, list)], float)
        n = (len(v) - 5) // 2
        return cls(v[:n], v[n:2 * n], (float(v[2 * n]), float(v[2 * n + 1])),
                   float(v[2 * n + 2]), (float(v[2 * n + 3]), float(v[2 * n + 4])), near)


def section_state(td, floor: Profile, p: Params, sigma: float) -> SectionState | None:
    """The SectionState of a hybrid.Touchdown on ``floor``, a rough ground of height
    standard deviation ``sigma`` [m] (None for a landing from a flight: no rear foot
    held, off the section)."""
    if td.rear < 0:
        return None
    q, qd = relabel(td.q, td.qd, td.rear)
    h, s = floor.evaluate([td.x_rear, td.x_fore])
    q[0::3] -= td.x_rear
    return SectionState(q, qd, (float(h[0]), float(h[1])), td.x_fore - td.x_rear,
                        (float(s[0]), float(s[1])),
                        _near_ground(q, p, floor, td.x_rear, NEAR_SIGMAS * sigma))


def _near_ground(q: np.ndarray, p: Params, floor: Profile, x_rear: float,
                 clearance: float) -> tuple:
    """(x, height, slope) of the ground under each foot but the held 1A and 2A that
    is less than ``clearance`` above it (q: rear foot at x = 0, the floor's x less
    ``x_rear``): ground a step's new draw would otherwise put anywhere, under a foot
    that a rise of it would sink."""
    xz = feet(q, p)[2:]
    h, s = floor.evaluate(xz[:, 0] + x_rear)
    return tuple((float(x), float(hk), float(sk))
                 for x, z, hk, sk in zip(xz[:, 0], xz[:, 1], h, s) if z - hk < clearance)


def step_from(model: str, p: Params, state: SectionState, floor: Profile,
              sigma: float, opts: Options = TRIAL_OPTIONS):
    """One step from ``state`` on ``floor``, rough ground of height standard deviation
    ``sigma`` [m] that passes through ``state.feet()``: the next SectionState, or None
    with the failure (a records.Failure; a landing from a flight, off the section, is
    reported as reason "flight"). The feet held at the start are the section's
    (cycle.section_modes): rw8's rear foot is released at its impact, and holding
    both feet of its one rigid body makes the constraints singular."""
    held = [(1, state.fore_x)] if section_modes(model)[0] == FREE else \
        [(0, 0.0), (1, state.fore_x)]
    r = walk(build_system(model, p), p, state.q, state.qd,
             contacts=held, lead=1, t_end=2 * STEP_TIMEOUT,
             stop_after=1, open_step=True, opts=opts, terrain=floor)
    check_on_profile(r, floor)
    if r.failure is not None:
        return None, r.failure
    nxt = section_state(r.touchdowns[-1], floor, p, sigma)
    if nxt is None:
        return None, Failure("flight", float(r.t), 0, (), "the step ended by a landing "
                             "from a flight, off the section")
    return nxt, None


def trials(model: str, params: list[Params], terrains: list[TerrainSpec | None],
           max_steps: int, starts: list | None = None,
           opts: Options = TRIAL_OPTIONS, sections: list | None = None) -> list[Run]:
    """One walk per (params, terrain[, start]) until failure or ``max_steps`` steps.
    ``starts``: (q, qd) per trial in the paper's coordinates on flat ground, standing
    on foot 1A (None: the default start of each trial's params); each is lifted onto
    its ground. ``sections``: a list that receives, per trial, the SectionStates of
    its landings (None where one came from a flight)."""
    out = []
    for i, (p, spec) in enumerate(zip(params, terrains)):
        wall = time.perf_counter()
        q, qd = default_start(model, p) if starts is None else starts[i]
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        # rough ground is built as the walk goes (most trials end a few metres out)
        rough = isinstance(spec, RoughSpec) and not spec.flat
        ahead = GroundAhead(spec, p.L, max_steps) if rough else None
        floor = ahead.profile if rough else ground(spec, p.L, steps=max_steps)
        q = lift_onto(floor, q, feet(q, p))
        x0 = float(feet(q, p)[0, 0])
        r = walk(build_system(model, p), p, q, qd, contacts=[(0, x0)], lead=0,
                 t_end=(max_steps + 2) * STEP_TIMEOUT, stop_after=max_steps + 1,
                 opts=opts, terrain=floor, terrain_ahead=ahead.reach if rough else None)
        if rough:
            floor = ahead.profile          # as far as the walk went
        check_on_profile(r, floor)
        if sections is not None:
            sigma = spec.sigma if rough else 0.0
            sections.append([section_state(td, floor, p, sigma) for td in r.touchdowns])
        steps = r.steps[:max_steps]
        failure = r.failure if len(r.steps) < max_steps else None
        out.append(Run(model, ENGINE, p.as_dict(model), None, steps, failure, float(r.t),
                       time.perf_counter() - wall))
    return out
