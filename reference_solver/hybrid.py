"""The hybrid walker: phases, events, impacts, steps and failures (docs/model.md).

A phase is a fixed set of feet in contact (single support, double support, or none:
flight), integrated by ``integrator.run_phase`` until an event. This module decides
what each event means:

* touchdown of the next foot in the ring -> perfectly inelastic impact with the feet
  already down held as well (Eq. 13; the standing frame gets no impulse since the
  frames share no joint), then the contact set is resolved: a foot whose normal
  force is negative right after the impact leaves at once (the rear foot: a
  zero-length double support, flag ``immediate_liftoff``; the fore foot: flag
  ``fore_bounce``; both: ``flight``);
* the rear foot's normal force falling through zero -> lift-off, single support on
  the fore foot; the fore foot's -> it lifts again (flag ``fore_lift``), single
  support on the rear foot and a new landing of the same foot later;
* the only stance foot's normal force falling through zero -> flight (flag
  ``flight``), ballistic until a landing, failure ``flight`` if longer than
  ``Options.flight_max``;
* failures end the walk with a ``records.Failure``: the lead limb's rotation rate
  falling through zero (``stopped`` if its centre of mass had not passed over the
  stance foot along gravity, else ``rolled_back``), the rear foot touching again
  (``rolled_back``), any other tip (``wrong_tip``; ``fold`` for tw4, whose limbs no
  pin holds together), slip, spring collapse, Zeno
  impacts, a step longer than ``Options.step_timeout``, numerical breakdown.

Friction laws (``Options.friction``):

* ``no_slip`` (the paper's reading, the default): a foot down is held until its
  normal force reaches zero. The tangential force of the rear foot does not vanish
  with its normal force, so |lambda_x / lambda_z| diverges in the last instants of
  every double support; the slip check (failure ``slip`` when the ratio exceeds mu),
  and the reported peak friction ratio, count only while the foot's normal force
  exceeds ``records.FRICTION_RATIO_MIN_WEIGHT_SHARE`` of the walker's weight (10 %,
  3.9 N for Table I), so the divergence of the final instants is left out.
* ``coulomb``: a held foot sticks while |lambda_x| <= mu lambda_z; when the ratio
  reaches mu it slides, lambda_x = -mu lambda_z s with s the sign of its tangential
  velocity (one constraint row, the normal one; ``dynamics``); it sticks again when
  that velocity returns to zero with its force inside the cone (else it slides on the
  other way); it lifts off, sticking or sliding, when lambda_z reaches zero. The
  transitions are guards of the integrator. A sliding foot whose friction makes its
  normal compliance vanish (Painleve: no consistent or several consistent modes) ends
  the walk as ``indeterminate_contact`` where that compliance falls to
  ``PAINLEVE_MARGIN`` of its frictionless value, before the normal force diverges.
  Steps record how far their feet slid (``Step.slide_distance``).

Impacts are the unilateral complementarity problem of ``dynamics.impact_modes`` over
the feet down (under Coulomb friction the landing foot's tangential impulse stays in
the cone: it sticks if it fits, else slides with the impulse on the cone's edge); an
impact with no consistent or several consistent outcomes ends the walk as
``indeterminate_contact``. For the VCRWs the standing frame takes no impulse and the
impact holds both feet, as the paper's Eq. (13); a foot that the impact releases (a
rigid wheel's rear foot) leaves at once. Each step records the friction ratio
|P_t/P_n| its landing impulses needed (``Step.impact_friction_ratio``: the touchdown
that ends the step, and any re-landing within it).

Lift-off under no slip (the paper's reading): at lambda_z = 0 the foot is released in both
directions. Its tangential force lambda_x is not zero then, so releasing it changes
the accelerations discontinuously, and the released rear foot typically sinks some
micrometres below the floor (about 0.02 mm for Table I) before the wheel's rotation
lifts it (the exact model has
no state "touching but sliding" for it to enter). Such a released foot is not a
touchdown candidate until it has risen above the floor; its depth is reported
(``WalkResult.max_dip``, and in the notes of a gait) and ``RELEASE_DIP_MAX`` bounds
it: a foot that sinks deeper (it keeps being pushed into the floor, a case where the
no-slip lift-off has no consistent continuation and a real foot would slide) ends the
walk as ``slip``. Under Coulomb friction a foot leaves with both force components at
zero (it slides while its normal force falls), so it does not sink.

Steps run from one touchdown that advances the ring to the next; a re-landing of
the same foot (after ``fore_lift``, ``fore_bounce`` or a flight) stays within the
step and moves its stance point.

Uneven ground (``walk(..., terrain=Profile)``, docs/model.md): a touchdown is a tip
reaching the profile h at its x; the foot is then pinned where it landed, (x, h(x));
its normal and tangential forces, and so lift-off and the slip check, are taken along
the surface there (integrator.contact_force). A landing beyond the profile's ends
stops the walk with ``WalkResult.off_profile`` set: the profile was too short for
it, which is not a failure of the walker.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from . import integrator as ig
from .dynamics import (FREE, HELD, System, accel, foot_motion, painleve_values,
                       project_state, solve_accel, unilateral_impact)
from .errors import InputError
from .geometry import FREE_LIMB_MODELS, SPOKES
from .params import FRICTION_LAWS, Params, check_friction
from .records import Event, Failure, Step, friction_ratio_min_force
from .terrain import FLAT, Profile

#: Relative and absolute local error tolerances of the DOP853 integrator.
RTOL, ATOL = 1e-10, 1e-12
#: Sample interval of recorded trajectories [s].
SAMPLE_DT = 2e-3
#: A spring-damper shorter than this counts as collapsed [m].
SPRING_MIN_LENGTH = 1e-4
#: A released foot (see "Lift-off" in the module docstring) may dip this far below
#: the floor before it rises [m]; deeper ends the walk as slip. Steady Table I gaits
#: dip about 0.02 mm, transients from the default start up to about 2 mm; feet that
#: are pushed on into the floor pass 50 mm.
RELEASE_DIP_MAX = 5e-3
#: A foot counts as off the floor (its touchdown guard armed) above this height [m].
ARM_HEIGHT = 1e-9
#: Longest step (touchdown to touchdown) before giving up [s].
STEP_TIMEOUT = 10.0
#: Longest flight phase that still counts as a short hop [s].
FLIGHT_MAX = 0.2
#: Zeno guard: this many impacts within ZENO_WINDOW seconds end the walk.
ZENO_IMPACTS, ZENO_WINDOW = 20, 0.05
#: Safety cap on integration steps in one phase.
MAX_STEPS_PER_PHASE = 2_000_000
#: Recorded samples are handed on once the buffer holds this many (see ``walk``).
CHUNK_ROWS = 2000
#: Coulomb friction: a sliding foot counts as stopped when its velocity has come back
#: this far past zero [m/s] (its guard starts positive on the zero velocity it starts
#: sliding from); re-sticking then removes the remainder, a kinetic energy below 1e-18 J.
SLIDE_SPEED_EPS = 1e-9
#: Coulomb friction: a sliding foot whose normal compliance under friction falls to this
#: share of its frictionless value ends the walk as indeterminate_contact (at zero the
#: sliding mode stops being determinate: Painleve; near it the normal force diverges).
PAINLEVE_MARGIN = 1e-3


@dataclass(frozen=True)
class Options:
    """Numerical settings of the hybrid solver (defaults: the module constants)."""

    rtol: float = RTOL
    atol: float = ATOL
    sample_dt: float = SAMPLE_DT
    friction: str = FRICTION_LAWS[0]     # params.FRICTION_LAWS: "no_slip" | "coulomb"
    spring_min_length: float = SPRING_MIN_LENGTH
    release_dip_max: float = RELEASE_DIP_MAX
    arm_height: float = ARM_HEIGHT
    step_timeout: float = STEP_TIMEOUT
    flight_max: float = FLIGHT_MAX
    zeno_impacts: int = ZENO_IMPACTS
    zeno_window: float = ZENO_WINDOW
    slide_speed_eps: float = SLIDE_SPEED_EPS
    painleve_margin: float = PAINLEVE_MARGIN

    def __post_init__(self):
        check_friction(self.friction)

    def with_values(self, **kw) -> "Options":
        return replace(self, **kw)

    @property
    def coulomb(self) -> bool:
        return self.friction == "coulomb"

    def phase_params(self, p: Params, model: str) -> np.ndarray:
        """The parameter vector ``gpar`` of ``integrator.run_phase`` (its P_* layout),
        on flat ground (a walk on a profile sets the ground's slots, P_SHIFT on, per
        phase)."""
        gpar = np.zeros(ig.GPAR_SIZE)
        gpar[:ig.P_SHIFT] = (p.mu, friction_ratio_min_force(p, model),
                             self.spring_min_length, self.release_dip_max, self.arm_height,
                             1.0 if self.coulomb else 0.0, self.slide_speed_eps,
                             self.painleve_margin)
        return gpar


@dataclass
class Touchdown:
    """State just after an impact that advanced the ring (before any lift-off)."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    rear: int            # spoke held behind (-1 if none was down)
    fore: int            # spoke that landed
    x_rear: float
    x_fore: float
    modes: tuple = (HELD, HELD)   # rear's and fore's contact mode after the impact


@dataclass
class WalkResult:
    steps: list[Step]
    failure: Failure | None
    events: list[Event]
    touchdowns: list[Touchdown]
    t: float
    q: np.ndarray
    qd: np.ndarray
    samples: dict | None = None
    max_drift: float = 0.0            # largest constraint residual met before a projection
    max_dip: float = 0.0              # deepest a released foot went below the floor [m]
    n_steps_integrator: int = 0
    n_rhs: int = 0
    off_profile: tuple | None = None  # (t, x): a landing beyond the terrain profile


class _OpenStep:
    __slots__ = ("t0", "spoke", "x", "flags", "dls", "peak_n", "peak_r", "slide",
                 "impact_r", "impact_e")

    def __init__(self, t0, spoke, x):
        self.t0, self.spoke, self.x = t0, spoke, x
        self.flags: list[str] = []
        self.dls = 0.0
        self.peak_n = 0.0
        self.peak_r = 0.0
        self.slide = 0.0
        self.impact_r = 0.0
        self.impact_e = 0.0

    def flag(self, name):
        if name not in self.flags:
            self.flags.append(name)


#: integrator.contact_force run as Python (the same arithmetic, so the same numbers):
#: from Python, calling the compiled function costs more than the formula.
_contact_force = ig.contact_force.py_func


def _foot_x(sys: System, q, k):
    b = sys.foot_body[k]
    return q[3 * b] - sys.foot_r[k] * math.sin(q[3 * b + 2])


def _front(sys: System, q) -> float:
    """x of the limb centre farthest ahead [m] (terrain_ahead's argument)."""
    return float(q[3 * sys.foot_body].max())


def _shift(q, dx):
    q = q.copy()
    q[0::3] += dx
    return q


def walk(sys: System, p: Params, q, qd, *, contacts, lead, t_end, t0=0.0,
         stop_after=None, count_from=-math.inf, opts: Options | None = None,
         record=False, open_step=False, on_samples=None,
         terrain: Profile = FLAT, terrain_ahead=None) -> WalkResult:
    """Follow the hybrid dynamics from (t0, q, qd).

    contacts: list of (spoke, floor x) held at the start, rear first, or (spoke, floor x,
    mode) with a sliding mode of dynamics (Coulomb friction only); lead: the spoke
    of the latest touchdown (the ring advances to lead + 1). When ``open_step`` the
    state is taken as just after the touchdown of ``lead`` (a step starts at t0 and
    the contact set is resolved first, as after an impact). ``stop_after``: return
    just after that many ring-advancing touchdowns (post-impact, unresolved).
    ``record``: sample the trajectory every opts.sample_dt plus the event instants and
    keep the samples (WalkResult.samples); ``on_samples(t, q, qd, foot_force, events,
    steps, foot_slide)``: be handed the same samples in consecutive chunks of about CHUNK_ROWS, in
    time order, as the walk goes, with the events and steps so far (then memory does
    not grow with t_end: the sample buffer holds the longest possible phase plus one
    chunk). ``terrain``: the ground (see the module docstring; held feet only, no
    Coulomb friction on it); the feet of ``contacts`` stand on it. ``terrain_ahead``:
    the ground as the walk goes, asked for before every phase with the x of the limb
    centre farthest ahead (terrain.GroundAhead.reach), in place of ``terrain``.
    """
    opts = opts or Options()
    if not opts.coulomb and any(len(c) > 2 and c[2] != HELD for c in contacts):
        raise InputError("a sliding foot needs friction 'coulomb'")
    if opts.coulomb and not terrain.flat:
        raise InputError("uneven ground is modelled with the feet held (friction "
                         "'no_slip'), not with Coulomb friction")
    q = np.array(q, float)
    if terrain_ahead is not None:
        terrain = terrain_ahead(_front(sys, q))
    w = _Walker(sys, p, opts, record, t_end, t0, on_samples, terrain, terrain_ahead)
    return w.run(t0, q, np.array(qd, float), contacts, lead, stop_after, open_step,
                 count_from)


class _Walker:
    def __init__(self, sys, p, opts, record, t_end, t0=0.0, on_samples=None,
                 terrain=FLAT, terrain_ahead=None):
        self.sys, self.p, self.opts, self.t_end = sys, p, opts, t_end
        self.keep, self.on_samples = record, on_samples
        self.record = record or on_samples is not None     # sampling on
        self.coulomb = opts.coulomb
        self.gpar = opts.phase_params(p, sys.model)   # the ground's slots are per phase
        self.ahead = terrain_ahead
        self.set_terrain(terrain)
        self.off_profile = None
        self.nq = sys.nq
        self.events: list[Event] = []
        self.steps: list[Step] = []
        self.touchdowns: list[Touchdown] = []
        self.impacts = deque(maxlen=max(1, opts.zeno_impacts))
        self.switches = deque(maxlen=max(1, opts.zeno_impacts))   # stick-slip changes
        self.drift = 0.0
        self.dip = 0.0
        self.n_int = 0
        self.n_rhs = 0
        if self.record:
            # a phase ends within step_timeout of its start (run: t_stop), so it
            # samples at most phase_rows; the buffer is emptied before it could overflow
            span = max(0.0, min(t_end - t0, opts.step_timeout))
            self.phase_rows = int(math.floor(span / opts.sample_dt)) + 2
            cap = self.phase_rows + CHUNK_ROWS
            self.s_t = np.empty(cap)
            self.s_y = np.empty((cap, 2 * self.nq))
            self.s_lam = np.empty((cap, 4))
            self.s_ff = np.zeros((cap, 8, 2))
            self.s_slide = np.zeros((cap, 8), np.int8)
        else:
            self.s_t = np.empty(0)
            self.s_y = np.empty((0, 2 * self.nq))
            self.s_lam = np.empty((0, 4))
        self.s_idx = 0
        self.k_sample = 0
        self.ev_rows: list[tuple] = []    # t, [q, qd], foot forces, foot sliding modes
        self.kept: list[tuple] = []       # chunks (t, [q, qd], foot forces, modes)

    # -- helpers ----------------------------------------------------------------------
    def set_terrain(self, terrain):
        self.terrain = terrain
        self.terr = terrain.arrays()
        self.gpar[ig.P_HSLOPE], self.gpar[ig.P_HCURV] = terrain.bounds()
        self.con_key, self.con, self.con_slopes = None, None, None   # phase_constraints

    def names(self):
        return tuple(SPOKES[c[0]] for c in self.contacts)

    def fail(self, reason, detail):
        n = len(self.steps)
        self.failure = Failure(reason, float(self.t), n, self.names(), detail)
        self.events.append(Event(float(self.t), "failure", "", f"{reason}: {detail}"))
        return True

    def local_contacts(self, x_ref, contacts=None):
        return [(k, x - x_ref, s) for k, x, s in
                (self.contacts if contacts is None else contacts)]

    def phase_constraints(self, x_ref):
        """``con`` of the current contacts (their floor points on the ground), and the
        phase's entries of gpar: its x shift, the surface slopes at the contacts. The
        last contact set's are kept: the impact, the contact resolution and the phase
        that follows a touchdown all use the same."""
        key = (x_ref, tuple(self.contacts))
        if key != self.con_key:
            local = self.local_contacts(x_ref)
            if self.terrain.flat:
                con, slopes = self.sys.constraints(local, self.p.mu), None
            else:
                h, slopes = self.terrain.evaluate([c[1] for c in self.contacts])
                con = self.sys.constraints(local, self.p.mu, heights=h)
            self.con_key, self.con, self.con_slopes = key, con, slopes
        if self.con_slopes is not None:
            self.gpar[ig.P_SHIFT] = x_ref
            self.gpar[ig.P_SLOPE:ig.P_SLOPE + len(self.con_slopes)] = self.con_slopes
        return self.con

    def forces_now(self, contacts=None, with_painleve=False):
        """lambda in the current contact set (or ``contacts``) at the current state;
        with_painleve: (qdd, lambda, painleve values)."""
        if contacts is None and not with_painleve and self.contacts:
            x_ref = self.contacts[0][1]
            con = self.phase_constraints(x_ref)
            qdd, lam = np.empty(self.nq), np.empty(2 * len(con[0]) + len(con[3]))
            if not accel(_shift(self.q, -x_ref), self.qd, self.sys.sysa, con, qdd, lam):
                raise FloatingPointError("singular constraint matrix J M^-1 J^T")
            return lam
        contacts = self.contacts if contacts is None else contacts
        x_ref = contacts[0][1] if contacts else 0.0
        args = (self.sys, _shift(self.q, -x_ref), self.qd,
                self.local_contacts(x_ref, contacts), self.p.mu)
        if with_painleve:
            return painleve_values(*args)
        return solve_accel(*args)[1]

    def normal_forces(self, lam):
        """The floor's normal force on each contact (along the surface's normal)."""
        if self.terrain.flat:
            return [lam[2 * i + 1] for i in range(len(self.contacts))]
        self.phase_constraints(self.contacts[0][1])
        return [_contact_force(lam, i, self.gpar, self.terr)[1]
                for i in range(len(self.contacts))]

    def add_event_sample(self):
        if not self.record:
            return
        ff = np.zeros((8, 2))
        slide = np.zeros(8, np.int8)
        if self.contacts:
            lam = self.forces_now()
            for i, (k, _, s) in enumerate(self.contacts):
                ff[k] = lam[2 * i:2 * i + 2]
                slide[k] = s
        self.ev_rows.append((float(self.t), np.concatenate([self.q, self.qd]), ff, slide))

    def step_flag(self, name, spoke):
        if self.open is not None:
            self.open.flag(name)
        self.events.append(Event(float(self.t), "flag", SPOKES[spoke], name))

    # -- contact resolution after an impact or a lift-off ------------------------------
    def resolve(self) -> bool:
        """Drop the feet whose normal force pulls (after an impact or an event); True
        when the walk ends (a sliding mode that is indeterminate)."""
        while self.contacts:
            if self.indeterminate_slide():
                return True
            lam = self.forces_now()
            lz = self.normal_forces(lam)
            if self.open is not None:
                self.open.peak_n = max(self.open.peak_n, max(lz))
            if min(lz) >= 0.0:
                return False
            if len(self.contacts) == 2:
                rear, fore = self.contacts
                if lz[0] < 0.0:            # rear leaves at once (zero-length DLS)
                    self.contacts = [fore]
                    self.step_flag("immediate_liftoff", rear[0])
                    self.events.append(Event(float(self.t), "liftoff", SPOKES[rear[0]],
                                             f"normal force {lz[0]:.4g} N right after impact"))
                else:                       # fore foot bounces off
                    self.contacts = [rear]
                    self.step_flag("fore_bounce", fore[0])
            else:
                k = self.contacts[0][0]
                self.contacts = []
                self.flight_start = self.t
                self.step_flag("flight", k)
        return False

    # -- Coulomb friction: stick and slip ---------------------------------------------
    def indeterminate_slide(self) -> bool:
        """A sliding foot whose normal compliance is not positive (beyond the margin)
        has no determinate sliding mode (Painleve), and its normal force no meaning:
        the walk ends (True) before its sign is read."""
        if not any(c[2] != HELD for c in self.contacts):
            return False
        _, lam, pv = self.forces_now(with_painleve=True)
        for i in range(len(self.contacts)):
            if pv[i] <= self.opts.painleve_margin:
                return self.fail("indeterminate_contact", self.painleve_text(i, pv[i], lam))
        return False

    def switch(self, i, mode, why) -> bool:
        """Contact i takes ``mode`` (HELD: pinned where its foot is now); True when the
        walk ends (stick-slip changes piling up, or an indeterminate sliding mode)."""
        k, _, old = self.contacts[i]
        x = _foot_x(self.sys, self.q, k)
        self.contacts[i] = (k, x, mode)
        if mode == HELD:
            x_ref = self.contacts[0][1]
            self.q, self.qd = project_state(self.sys, _shift(self.q, -x_ref), self.qd,
                                            self.local_contacts(x_ref), self.p.mu)
            self.q = _shift(self.q, x_ref)
        kind = "stick" if mode == HELD else "slide"
        self.events.append(Event(float(self.t), kind, SPOKES[k], why))
        self.switches.append(self.t)
        if (len(self.switches) == self.switches.maxlen
                and self.t - self.switches[0] < self.opts.zeno_window):
            return self.fail("zeno", f"{len(self.switches)} stick-slip changes within "
                                     f"{self.t - self.switches[0]:.3g} s")
        return mode != HELD and self.indeterminate_slide()

    def painleve_text(self, i, value, lam):
        k, _, s = self.contacts[i]
        b = self.sys.foot_body[k]
        return (f"foot {SPOKES[k]} sliding {'forward' if s > 0 else 'backward'} (along "
                f"{'+' if s > 0 else '-'}x) with mu = {self.p.mu:g}: its normal compliance "
                f"is {value:.4g} of the frictionless one (Painleve: no consistent or "
                f"several consistent contact modes); limb {b + 1} at theta = "
                f"{self.q[3 * b + 2]:.6g} rad, lambda = ({lam[2 * i]:.4g}, "
                f"{lam[2 * i + 1]:.4g}) N")

    def sliding_modes(self, i):
        """The sliding directions consistent for contact i from zero tangential
        velocity: the normal force does not pull, the compliance is positive, and the
        foot accelerates the way its friction assumes."""
        ok = []
        for s in (1, -1):
            trial = list(self.contacts)
            trial[i] = (trial[i][0], trial[i][1], s)
            qdd, lam, pv = self.forces_now(trial, with_painleve=True)
            k = trial[i][0]
            ax = foot_motion(self.sys, self.q, self.qd, qdd, k)[2]
            if lam[2 * i + 1] >= 0.0 and pv[i] > self.opts.painleve_margin and s * ax > 0:
                ok.append(s)
        return ok

    def start_sliding(self, i) -> bool:
        """A held foot's friction ratio reached mu (or exceeds it at a phase start)."""
        k = self.contacts[i][0]
        lam = self.forces_now()
        lx, lz = lam[2 * i], lam[2 * i + 1]
        if lz <= 0.0:         # both components reached zero together: it leaves
            return self.liftoff(i)
        why = f"|lambda_x/lambda_z| = |{lx:.4g}/{lz:.4g}| reached mu = {self.p.mu:g}"
        if abs(lx) <= self.p.mu * lz * (1 + 1e-6):   # on the cone's edge: slide away
            return self.switch(i, -1 if lx > 0 else 1, why)
        ways = self.sliding_modes(i)
        if len(ways) == 1:
            return self.switch(i, ways[0], why.replace("reached", "exceeds"))
        return self.fail("indeterminate_contact",
                         f"foot {SPOKES[k]} needs |lambda_x/lambda_z| = |{lx:.4g}/{lz:.4g}| "
                         f"> mu = {self.p.mu:g} and {'no' if not ways else 'either'} "
                         "sliding direction is consistent")

    def stop_sliding(self, i) -> bool:
        """A sliding foot's tangential velocity came back to zero: it sticks if its
        force then lies inside the cone (or pulls: it is about to leave), else it
        slides on, the one consistent way."""
        k, x, s = self.contacts[i]
        trial = list(self.contacts)
        trial[i] = (k, x, HELD)
        lam = self.forces_now(trial)
        lx, lz = lam[2 * i], lam[2 * i + 1]
        if lz < 0.0 or abs(lx) <= self.p.mu * lz:
            return self.switch(i, HELD, f"sliding stopped; |lambda_x/lambda_z| = "
                                        f"|{lx:.4g}/{lz:.4g}| inside mu = {self.p.mu:g}")
        ways = self.sliding_modes(i)
        if len(ways) == 1:
            return self.switch(i, ways[0], f"sliding stopped; held it would need "
                                           f"|{lx:.4g}/{lz:.4g}| > mu = {self.p.mu:g}")
        return self.fail("indeterminate_contact",
                         f"foot {SPOKES[k]} stopped sliding, would need |lambda_x/lambda_z| "
                         f"= |{lx:.4g}/{lz:.4g}| > mu = {self.p.mu:g} to stick, and "
                         f"{'no' if not ways else 'either'} sliding direction is consistent")

    # -- the main loop ----------------------------------------------------------------
    def run(self, t0, q, qd, contacts, lead, stop_after, open_step, count_from):
        sys, opts = self.sys, self.opts
        self.t, self.q, self.qd = t0, q, qd
        self.contacts = [(int(c[0]), float(c[1]), int(c[2]) if len(c) > 2 else HELD)
                         for c in contacts]
        self.lead = int(lead)
        self.failure = None
        self.flight_start = None
        self.open = _OpenStep(t0, self.lead, _foot_x(sys, q, self.lead)) if open_step else None
        self.last_td = t0
        self.last_x = self.contacts[0][1] if self.contacts else _foot_x(sys, q, self.lead)
        advances = 0
        self.advanced = False
        h = 1e-3
        self.add_event_sample()
        stop = self.resolve() if open_step else self.indeterminate_slide()
        while not stop:
            if self.ahead is not None:
                floor = self.ahead(_front(sys, self.q))
                if floor is not self.terrain:
                    self.set_terrain(floor)
            nc = len(self.contacts)
            x_ref = self.contacts[0][1] if nc else self.last_x
            if not nc:
                self.gpar[ig.P_SHIFT] = x_ref
            con = self.phase_constraints(x_ref)
            cspk = np.array([c[0] for c in self.contacts] + [-1] * (2 - nc), np.int64)
            lead_body = sys.foot_body[self.contacts[-1][0]] if nc else -1
            t_stop = min(self.t_end, self.last_td + opts.step_timeout)
            if nc == 0:
                t_stop = min(t_stop, self.flight_start + opts.flight_max)
            y = np.concatenate([_shift(self.q, -x_ref), self.qd])
            if self.record and self.s_idx + self.phase_rows > len(self.s_t):
                self.hand_on(final=False)
            i0 = self.s_idx
            (status, gi, t1, y1, h, self.k_sample, self.s_idx, pk_n, pk_r, n_acc, _,
             n_fev, drift, dip) = ig.run_phase(
                float(self.t), y, float(t_stop), h, opts.rtol, opts.atol,
                MAX_STEPS_PER_PHASE, sys.sysa, con, nc, cspk, sys.foot_body, sys.foot_r,
                lead_body, self.gpar, self.terr, opts.sample_dt if self.record else 0.0,
                self.k_sample, self.s_t, self.s_y, self.s_lam, self.s_idx)
            self.n_int += n_acc
            self.n_rhs += n_fev
            self.drift = max(self.drift, drift)
            self.dip = max(self.dip, dip)
            if self.record and self.s_idx > i0:
                rows = slice(i0, self.s_idx)
                self.s_y[rows, 0:self.nq:3] += x_ref
                for i, (k, _, s) in enumerate(self.contacts):
                    self.s_ff[rows, k] = self.s_lam[rows, 2 * i:2 * i + 2]
                    self.s_slide[rows, k] = s
            if self.open is not None:
                self.open.peak_n = max(self.open.peak_n, pk_n)
                self.open.peak_r = max(self.open.peak_r, pk_r)
                if nc == 2:
                    self.open.dls += t1 - self.t
            self.t = t1
            self.q = _shift(y1[:self.nq], x_ref)
            self.qd = y1[self.nq:].copy()
            self.track_slides()
            if status == ig.ST_END:
                if self.t >= self.t_end:
                    break
                if nc == 0 and self.t >= self.flight_start + opts.flight_max - 1e-12:
                    self.fail("flight", f"no foot down for {self.t - self.flight_start:.3g} s "
                                        f"(limit {opts.flight_max:g} s)")
                else:
                    self.fail("timeout", f"no touchdown within {opts.step_timeout:g} s "
                                         f"of the previous one")
                break
            if status == ig.ST_PENETRATION:
                k = gi - ig.G_FOOT
                depth = -(self.q[3 * sys.foot_body[k] + 1]
                          - sys.foot_r[k] * math.cos(self.q[3 * sys.foot_body[k] + 2])
                          - float(self.terrain.height(_foot_x(sys, self.q, k))))
                sank = (f"released foot {SPOKES[k]} sank {depth * 1e3:.3g} mm below the "
                        f"floor (limit {opts.release_dip_max * 1e3:g} mm)")
                if self.coulomb:
                    self.fail("indeterminate_contact", sank + ": it left the floor with "
                              "no consistent continuation")
                else:
                    self.fail("slip", sank + ": its tangential force did not vanish with "
                                      "the normal force, so the no-slip lift-off is "
                                      "inconsistent here (the foot would slide)")
                break
            if status != ig.ST_EVENT:
                self.fail("numerical", f"{ig.STATUS_TEXT[status]} at t = {self.t:.6g} s "
                                       f"(step size {h:.3g} s)")
                break
            self.add_event_sample()
            done = self.event(gi, x_ref)
            if done:
                break
            if self.advanced:
                self.advanced = False
                advances += self.t >= count_from
                if stop_after is not None and advances >= stop_after:
                    break
            stop = self.resolve()
        self.close_samples()
        return WalkResult(self.steps, self.failure, self.events, self.touchdowns, self.t,
                          self.q, self.qd, self.samples, self.drift, self.dip, self.n_int,
                          self.n_rhs, self.off_profile)

    def track_slides(self):
        """Sliding feet: add the distance slid in the phase to the open step, and move
        their contact point to where they are now."""
        for i, (k, x, s) in enumerate(self.contacts):
            if s != HELD:
                x_now = _foot_x(self.sys, self.q, k)
                if self.open is not None:
                    self.open.slide += abs(x_now - x)
                self.contacts[i] = (k, x_now, s)

    def event(self, gi, x_ref) -> bool:
        """Apply the event of guard gi at the current state; True when the walk ends."""
        sys, p = self.sys, self.p
        if gi < ig.G_NORMAL:
            return self.touchdown(gi - ig.G_FOOT)
        if gi < ig.G_SLIP:
            return self.liftoff(gi - ig.G_NORMAL)
        if gi < ig.G_SPIN:
            i = gi - ig.G_SLIP
            if self.coulomb:
                return (self.start_sliding(i) if self.contacts[i][2] == HELD
                        else self.stop_sliding(i))
            k = self.contacts[i][0]
            lam = self.forces_now()
            self.phase_constraints(self.contacts[0][1])
            lx, lz = ig.contact_force(lam, i, self.gpar, self.terr)
            along = "" if self.terrain.flat else " (along the ground's surface)"
            return self.fail("slip", f"foot {SPOKES[k]} needs |lambda_x/lambda_z| = "
                                     f"|{lx:.4g}/{lz:.4g}| = {abs(lx) / lz:.4g} > mu = "
                                     f"{p.mu:g}{along}")
        if gi == ig.G_SPIN:
            k = self.contacts[-1][0]
            b = sys.foot_body[k]
            x = _foot_x(sys, self.q, k)
            foot = np.array([x, float(self.terrain.height(x))])
            centre = self.q[3 * b:3 * b + 2]
            ahead = float(np.dot(centre - foot, [math.cos(p.slope), math.sin(p.slope)]))
            lean = math.degrees(math.atan2(ahead, float(np.dot(
                centre - foot, [-math.sin(p.slope), math.cos(p.slope)]))))
            if ahead < 0:
                return self.fail("stopped", f"limb {b + 1} on foot {SPOKES[k]} stopped "
                                            f"{-lean:.3g} deg before the vertical "
                                            f"(step {len(self.steps)})")
            return self.fail("rolled_back", f"limb {b + 1} on foot {SPOKES[k]} began "
                                            f"rotating backwards {lean:.3g} deg past "
                                            f"the vertical")
        if ig.G_PAINLEVE <= gi < ig.G_SPRING:
            i = gi - ig.G_PAINLEVE
            _, lam, pv = self.forces_now(with_painleve=True)
            return self.fail("indeterminate_contact", self.painleve_text(i, pv[i], lam))
        j = gi - ig.G_SPRING
        return self.fail("spring_collapse", f"spring {j} shorter than "
                                            f"{self.opts.spring_min_length:g} m")

    def out_of_turn(self, detail) -> bool:
        """A foot out of turn touched the floor: ``wrong_tip``, or ``fold`` for a walker
        whose limbs no pin holds together (tw4), where only its shape collapsing under
        its weight lets such a foot reach the floor."""
        if self.sys.model not in FREE_LIMB_MODELS:
            return self.fail("wrong_tip", detail)
        centres = self.q.reshape(-1, 3)[:, :2]
        spread = max(float(np.hypot(*(a - b))) for a in centres for b in centres)
        return self.fail("fold", f"{detail}; the limb centres are up to "
                                 f"{spread * 1e3:.0f} mm apart")

    def liftoff(self, i) -> bool:
        """Contact i's normal force fell through zero: the foot leaves."""
        k = self.contacts[i][0]
        if len(self.contacts) == 2 and i == 0:
            self.events.append(Event(float(self.t), "liftoff", SPOKES[k], "rear foot"))
        elif len(self.contacts) == 2:
            self.step_flag("fore_lift", k)
        else:
            self.flight_start = self.t
            self.step_flag("flight", k)
        del self.contacts[i]
        return False

    def touchdown(self, k) -> bool:
        sys = self.sys
        x = _foot_x(sys, self.q, k)
        if not self.terrain.covers(x, x):     # the profile ends before this landing
            self.off_profile = (float(self.t), x)
            return True
        front = self.contacts[-1][0] if self.contacts else None
        advance = False
        if front is not None:
            if k == (front - 1) % 8:
                return self.fail("rolled_back", f"foot {SPOKES[k]} behind the stance foot "
                                                f"{SPOKES[front]} touched the floor")
            if k != (front + 1) % 8:
                return self.out_of_turn(f"foot {SPOKES[k]} touched the floor while "
                                        f"{'+'.join(self.names())} stood; expected "
                                        f"{SPOKES[(front + 1) % 8]}")
            if len(self.contacts) == 2:
                rear = self.contacts[0][0]
                return self.out_of_turn(f"foot {SPOKES[k]}, the next in the ring, "
                                        f"touched the floor before the rear foot "
                                        f"{SPOKES[rear]} had lifted (three feet down "
                                        f"is outside the model)")
            advance = k == (self.lead + 1) % 8
            if not advance and k != self.lead:
                return self.out_of_turn(f"foot {SPOKES[k]} touched the floor; "
                                        f"expected {SPOKES[(self.lead + 1) % 8]}")
        else:
            if k == (self.lead + 1) % 8:
                advance = True
            elif k != self.lead:
                detail = (f"foot {SPOKES[k]} landed after a flight; expected "
                          f"{SPOKES[self.lead]} or {SPOKES[(self.lead + 1) % 8]}")
                if k == (self.lead - 1) % 8:
                    return self.fail("rolled_back", detail)
                return self.out_of_turn(detail)
        self.impacts.append(self.t)
        if (len(self.impacts) == self.impacts.maxlen
                and self.t - self.impacts[0] < self.opts.zeno_window):
            return self.fail("zeno", f"{len(self.impacts)} impacts within "
                                     f"{self.t - self.impacts[0]:.3g} s")
        x_new = _foot_x(sys, self.q, k)
        rear = self.contacts[-1] if self.contacts else None
        self.contacts = ([rear] if rear else []) + [(k, x_new, HELD)]
        x_ref = self.contacts[0][1]
        imp = unilateral_impact(sys, _shift(self.q, -x_ref), self.qd,
                                self.local_contacts(x_ref), coulomb=self.coulomb,
                                mu=self.p.mu)
        if not imp.determinate:
            return self.fail("indeterminate_contact", self.impact_text(k, imp))
        lost = 0.5 * float(np.sum(self.qd ** 2 / sys.minv) - np.sum(imp.qd ** 2 / sys.minv))
        self.qd = imp.qd
        px, pz = imp.impulse[-1]
        impact_r = abs(px) / pz if pz > 0 else 0.0
        detail = [] if advance else ["re-landing"]
        if pz < 0:     # no slip only (impact_modes): a grazing landing stopped by a pull
            detail.append(f"the no-slip impact pulls the foot (P = ({px:.3g}, {pz:.3g}) N s)")
        self.events.append(Event(float(self.t), "touchdown", SPOKES[k], "; ".join(detail)))
        kept = []
        for (spoke, x, _), mode in zip(self.contacts, imp.modes):
            if mode == FREE:
                self.events.append(Event(float(self.t), "liftoff", SPOKES[spoke],
                                         "released by the impact"))
            else:
                kept.append((spoke, x, mode))
        self.contacts = kept
        if self.open is not None:
            self.open.impact_r = max(self.open.impact_r, impact_r)
            self.open.impact_e += lost
        if advance:
            if self.open is not None:
                o = self.open
                T = self.t - o.t0
                self.steps.append(Step(t0=float(o.t0), T=float(T), S=float(x_new - o.x),
                                       dls_fraction=float(o.dls / T) if T > 0 else 0.0,
                                       peak_normal_force=float(o.peak_n),
                                       peak_friction_ratio=float(o.peak_r),
                                       stance=SPOKES[o.spoke], flags=list(o.flags),
                                       slide_distance=float(o.slide),
                                       impact_friction_ratio=float(o.impact_r),
                                       impact_energy_loss=float(o.impact_e)))
            self.open = _OpenStep(self.t, k, x_new)
            self.lead = k
            self.advanced = True
            self.last_td = self.t
            self.touchdowns.append(Touchdown(float(self.t), self.q.copy(), self.qd.copy(),
                                             rear[0] if rear else -1, k,
                                             rear[1] if rear else math.nan, x_new,
                                             tuple(imp.modes) if rear else (FREE,) + imp.modes))
        elif self.open is not None:
            self.open.x = x_new
        self.last_x = x_new
        if not self.contacts:
            self.flight_start = self.t
        else:
            self.flight_start = None
        self.add_event_sample()
        return False

    def hand_on(self, final: bool) -> None:
        """Pass the buffered samples on, merged in time order with the event samples,
        and empty the buffer. Periodic samples sort before event samples at equal times
        and events keep their order; event samples not before the next periodic sample
        (time k_sample * sample_dt) wait for the next call, so that the chunks, one after
        the other, are in that order too."""
        n = self.s_idx
        if final:
            ev, self.ev_rows = self.ev_rows, []
        else:
            t_next = self.k_sample * self.opts.sample_dt
            cut = next((i for i, r in enumerate(self.ev_rows) if r[0] >= t_next),
                       len(self.ev_rows))
            ev, self.ev_rows = self.ev_rows[:cut], self.ev_rows[cut:]
        t, y, ff = self.s_t[:n].copy(), self.s_y[:n].copy(), self.s_ff[:n].copy()
        slide = self.s_slide[:n].copy()
        self.s_ff[:n] = 0.0
        self.s_slide[:n] = 0
        self.s_idx = 0
        if ev:
            et = np.array([r[0] for r in ev])
            t = np.concatenate([t, et])
            y = np.concatenate([y, np.array([r[1] for r in ev])])
            ff = np.concatenate([ff, np.array([r[2] for r in ev])])
            slide = np.concatenate([slide, np.array([r[3] for r in ev])])
            key2 = np.concatenate([np.zeros(n), 1 + np.arange(len(ev))])
            order = np.lexsort((key2, t))
            t, y, ff, slide = t[order], y[order], ff[order], slide[order]
        if not len(t):
            return
        if self.keep:
            self.kept.append((t, y, ff, slide))
        if self.on_samples is not None:
            self.on_samples(t, y[:, :self.nq], y[:, self.nq:], ff, self.events, self.steps,
                            slide)

    def close_samples(self):
        self.samples = None
        if not self.record:
            return
        self.hand_on(final=True)
        if self.keep:
            k = self.kept
            t = np.concatenate([c[0] for c in k]) if k else np.zeros(0)
            y = np.concatenate([c[1] for c in k]) if k else np.zeros((0, 2 * self.nq))
            ff = np.concatenate([c[2] for c in k]) if k else np.zeros((0, 8, 2))
            slide = np.concatenate([c[3] for c in k]) if k else np.zeros((0, 8), np.int8)
            self.samples = {"t": t, "q": y[:, :self.nq], "qd": y[:, self.nq:],
                            "foot_force": ff, "foot_slide": slide}

    def impact_text(self, k, imp) -> str:
        law = f"Coulomb friction mu = {self.p.mu:g}" if self.coulomb else "no slip"
        what = ("no combination of contact modes is consistent" if imp.outcomes == 0
                else f"{imp.outcomes} combinations of contact modes are consistent and "
                     "disagree")
        return (f"touchdown of {SPOKES[k]} with {'+'.join(self.names())} down ({law}): "
                f"{what} (Painleve-type indeterminate impact)")
