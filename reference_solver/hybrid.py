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
  (``rolled_back``), any other tip (``wrong_tip``), slip, spring collapse, Zeno
  impacts, a step longer than ``Options.step_timeout``, numerical breakdown.

Friction near lift-off: the tangential force of the rear foot does not vanish with
its normal force, so |lambda_x / lambda_z| diverges in the last instants of every
double support. The exact model holds the foot (no slip) until lambda_z = 0; the slip
check, and the reported peak friction ratio, count only while the foot's normal force
exceeds ``SLIP_CHECK_MIN_NORMAL_FRACTION`` of the walker's weight (default 10 %,
3.9 N for Table I), so the divergence of the final instants is left out. A
finite-friction engine will show a short slide there instead.

Lift-off (the paper's reading): at lambda_z = 0 the foot is released in both
directions. Its tangential force lambda_x is not zero then, so releasing it changes
the accelerations discontinuously, and the released rear foot typically sinks some
micrometres below the floor (about 0.02 mm for Table I) before the wheel's rotation
lifts it (the exact model has
no state "touching but sliding" for it to enter). Such a released foot is not a
touchdown candidate until it has risen above the floor; its depth is reported
(``WalkResult.max_dip``, and in the notes of a gait) and ``RELEASE_DIP_MAX`` bounds
it: a foot that sinks deeper (it keeps being pushed into the floor, a case where the
no-slip lift-off has no consistent continuation and a real foot would slide) ends the
walk as ``slip``.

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
from .dynamics import System, apply_impact, solve_accel
from .geometry import SPOKES
from .params import Params
from .records import Event, Failure, Step
from .terrain import FLAT, Profile

#: Slip is checked (and the friction ratio reported) only while a foot's normal force
#: exceeds this fraction of the walker's weight: see the module docstring.
SLIP_CHECK_MIN_NORMAL_FRACTION = 0.10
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


@dataclass(frozen=True)
class Options:
    """Numerical settings of the hybrid solver (defaults: the module constants)."""

    rtol: float = RTOL
    atol: float = ATOL
    sample_dt: float = SAMPLE_DT
    slip_min_normal_fraction: float = SLIP_CHECK_MIN_NORMAL_FRACTION
    spring_min_length: float = SPRING_MIN_LENGTH
    release_dip_max: float = RELEASE_DIP_MAX
    arm_height: float = ARM_HEIGHT
    step_timeout: float = STEP_TIMEOUT
    flight_max: float = FLIGHT_MAX
    zeno_impacts: int = ZENO_IMPACTS
    zeno_window: float = ZENO_WINDOW

    def with_values(self, **kw) -> "Options":
        return replace(self, **kw)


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
    __slots__ = ("t0", "spoke", "x", "flags", "dls", "peak_n", "peak_r")

    def __init__(self, t0, spoke, x):
        self.t0, self.spoke, self.x = t0, spoke, x
        self.flags: list[str] = []
        self.dls = 0.0
        self.peak_n = 0.0
        self.peak_r = 0.0

    def flag(self, name):
        if name not in self.flags:
            self.flags.append(name)


def _foot_x(sys: System, q, k):
    b = sys.foot_body[k]
    return q[3 * b] - sys.foot_r[k] * math.sin(q[3 * b + 2])


def _shift(q, dx):
    q = q.copy()
    q[0::3] += dx
    return q


def walk(sys: System, p: Params, q, qd, *, contacts, lead, t_end, t0=0.0,
         stop_after=None, count_from=-math.inf, opts: Options | None = None,
         record=False, open_step=False, terrain: Profile = FLAT) -> WalkResult:
    """Follow the hybrid dynamics from (t0, q, qd).

    contacts: list of (spoke, floor x) held at the start, rear first; lead: the spoke
    of the latest touchdown (the ring advances to lead + 1). When ``open_step`` the
    state is taken as just after the touchdown of ``lead`` (a step starts at t0 and
    the contact set is resolved first, as after an impact). ``stop_after``: return
    just after that many ring-advancing touchdowns (post-impact, unresolved).
    ``record``: sample the trajectory every opts.sample_dt plus the event instants.
    ``terrain``: the ground (see the module docstring); the feet of ``contacts`` stand
    on it.
    """
    opts = opts or Options()
    w = _Walker(sys, p, opts, record, t_end, terrain)
    return w.run(t0, np.array(q, float), np.array(qd, float), contacts, lead,
                 stop_after, open_step, count_from)


class _Walker:
    def __init__(self, sys, p, opts, record, t_end, terrain=FLAT):
        self.sys, self.p, self.opts, self.record, self.t_end = sys, p, opts, record, t_end
        weight = p.total_mass(sys.model) * p.g
        # (see integrator._guards) the last three are set for each phase
        self.gpar = np.array([p.mu, opts.slip_min_normal_fraction * weight,
                              opts.spring_min_length, opts.release_dip_max,
                              opts.arm_height, 0.0, 0.0, 0.0])
        self.terrain = terrain
        self.terr = terrain.arrays()
        self.off_profile = None
        self.nq = sys.nq
        self.events: list[Event] = []
        self.steps: list[Step] = []
        self.touchdowns: list[Touchdown] = []
        self.impacts = deque(maxlen=max(1, opts.zeno_impacts))
        self.drift = 0.0
        self.dip = 0.0
        self.n_int = 0
        self.n_rhs = 0
        if record:
            cap = int(math.floor(t_end / opts.sample_dt)) + 2
            self.s_t = np.empty(cap)
            self.s_y = np.empty((cap, 2 * self.nq))
            self.s_lam = np.empty((cap, 4))
            self.s_ff = np.zeros((cap, 8, 2))
        else:
            self.s_t = np.empty(0)
            self.s_y = np.empty((0, 2 * self.nq))
            self.s_lam = np.empty((0, 4))
        self.s_idx = 0
        self.k_sample = 0
        self.ev_rows: list[tuple[float, int, np.ndarray, np.ndarray]] = []

    # -- helpers ----------------------------------------------------------------------
    def names(self):
        return tuple(SPOKES[k] for k, _ in self.contacts)

    def fail(self, reason, detail):
        n = len(self.steps)
        self.failure = Failure(reason, float(self.t), n, self.names(), detail)
        self.events.append(Event(float(self.t), "failure", "", f"{reason}: {detail}"))
        return True

    def local_contacts(self, x_ref):
        return [(k, x - x_ref) for k, x in self.contacts]

    def phase_constraints(self, x_ref):
        """``con`` of the current contacts (their floor points on the ground), and the
        phase's entries of gpar: its x shift, the surface slopes at the contacts."""
        local = self.local_contacts(x_ref)
        if self.terrain.flat:
            return self.sys.constraints(local)
        h, s = self.terrain.evaluate([x for _, x in self.contacts])
        self.gpar[5] = x_ref
        self.gpar[6:6 + len(s)] = s
        return self.sys.constraints(local, heights=h)

    def forces_now(self):
        """(lambda, x_ref) in the current contact set at the current state."""
        x_ref = self.contacts[0][1] if self.contacts else 0.0
        _, lam = solve_accel(self.sys, _shift(self.q, -x_ref), self.qd,
                             self.local_contacts(x_ref))
        return lam

    def normal_forces(self, lam):
        """The floor's normal force on each contact (along the surface's normal)."""
        if self.terrain.flat:
            return [lam[2 * i + 1] for i in range(len(self.contacts))]
        self.phase_constraints(self.contacts[0][1])
        return [ig.contact_force(lam, i, self.gpar, self.terr)[1]
                for i in range(len(self.contacts))]

    def add_event_sample(self):
        if not self.record:
            return
        ff = np.zeros((8, 2))
        if self.contacts:
            lam = self.forces_now()
            for i, (k, _) in enumerate(self.contacts):
                ff[k] = lam[2 * i:2 * i + 2]
        self.ev_rows.append((float(self.t), len(self.ev_rows),
                             np.concatenate([self.q, self.qd]), ff))

    def step_flag(self, name, spoke):
        if self.open is not None:
            self.open.flag(name)
        self.events.append(Event(float(self.t), "flag", SPOKES[spoke], name))

    # -- contact resolution after an impact or a lift-off ------------------------------
    def resolve(self):
        while self.contacts:
            lam = self.forces_now()
            lz = self.normal_forces(lam)
            if self.open is not None:
                self.open.peak_n = max(self.open.peak_n, max(lz))
            if min(lz) >= 0.0:
                return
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

    # -- the main loop ----------------------------------------------------------------
    def run(self, t0, q, qd, contacts, lead, stop_after, open_step, count_from):
        sys, opts = self.sys, self.opts
        self.t, self.q, self.qd = t0, q, qd
        self.contacts = [(int(k), float(x)) for k, x in contacts]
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
        if open_step:
            self.resolve()
        while True:
            nc = len(self.contacts)
            x_ref = self.contacts[0][1] if nc else self.last_x
            if not nc:
                self.gpar[5] = x_ref
            con = self.phase_constraints(x_ref)
            cspk = np.array([k for k, _ in self.contacts] + [-1] * (2 - nc), np.int64)
            lead_body = sys.foot_body[self.contacts[-1][0]] if nc else -1
            t_stop = min(self.t_end, self.last_td + opts.step_timeout)
            if nc == 0:
                t_stop = min(t_stop, self.flight_start + opts.flight_max)
            y = np.concatenate([_shift(self.q, -x_ref), self.qd])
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
                for i, (k, _) in enumerate(self.contacts):
                    self.s_ff[rows, k] = self.s_lam[rows, 2 * i:2 * i + 2]
            if self.open is not None:
                self.open.peak_n = max(self.open.peak_n, pk_n)
                self.open.peak_r = max(self.open.peak_r, pk_r)
                if nc == 2:
                    self.open.dls += t1 - self.t
            self.t = t1
            self.q = _shift(y1[:self.nq], x_ref)
            self.qd = y1[self.nq:].copy()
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
                self.fail("slip", f"released foot {SPOKES[k]} sank {depth * 1e3:.3g} mm below "
                                  f"the floor (limit {opts.release_dip_max * 1e3:g} mm): its "
                                  "tangential force did not vanish with the normal force, so "
                                  "the no-slip lift-off is inconsistent here (the foot would "
                                  "slide)")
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
            self.resolve()
        self.close_samples()
        return WalkResult(self.steps, self.failure, self.events, self.touchdowns, self.t,
                          self.q, self.qd, self.samples, self.drift, self.dip, self.n_int,
                          self.n_rhs, self.off_profile)

    def event(self, gi, x_ref) -> bool:
        """Apply the event of guard gi at the current state; True when the walk ends."""
        sys, p = self.sys, self.p
        if gi < ig.G_NORMAL:
            return self.touchdown(gi - ig.G_FOOT)
        if gi < ig.G_SLIP:
            i = gi - ig.G_NORMAL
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
        if gi < ig.G_SPIN:
            i = gi - ig.G_SLIP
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
        j = gi - ig.G_SPRING
        return self.fail("spring_collapse", f"spring {j} shorter than "
                                            f"{self.opts.spring_min_length:g} m")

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
                return self.fail("wrong_tip", f"foot {SPOKES[k]} touched the floor while "
                                              f"{'+'.join(self.names())} stood; expected "
                                              f"{SPOKES[(front + 1) % 8]}")
            if len(self.contacts) == 2:
                rear = self.contacts[0][0]
                return self.fail("wrong_tip", f"foot {SPOKES[k]}, the next in the ring, "
                                              f"touched the floor before the rear foot "
                                              f"{SPOKES[rear]} had lifted (three feet down "
                                              f"is outside the model)")
            advance = k == (self.lead + 1) % 8
            if not advance and k != self.lead:
                return self.fail("wrong_tip", f"foot {SPOKES[k]} touched the floor; "
                                              f"expected {SPOKES[(self.lead + 1) % 8]}")
        else:
            if k == (self.lead + 1) % 8:
                advance = True
            elif k != self.lead:
                return self.fail("wrong_tip" if k != (self.lead - 1) % 8 else "rolled_back",
                                 f"foot {SPOKES[k]} landed after a flight; expected "
                                 f"{SPOKES[self.lead]} or {SPOKES[(self.lead + 1) % 8]}")
        self.impacts.append(self.t)
        if (len(self.impacts) == self.impacts.maxlen
                and self.t - self.impacts[0] < self.opts.zeno_window):
            return self.fail("zeno", f"{len(self.impacts)} impacts within "
                                     f"{self.t - self.impacts[0]:.3g} s")
        x_new = _foot_x(sys, self.q, k)
        rear = self.contacts[-1] if self.contacts else None
        self.contacts = ([rear] if rear else []) + [(k, x_new)]
        x_ref = self.contacts[0][1]
        qd_plus, _ = apply_impact(sys, _shift(self.q, -x_ref), self.qd,
                                  self.local_contacts(x_ref))
        self.qd = qd_plus
        self.events.append(Event(float(self.t), "touchdown", SPOKES[k],
                                 "" if advance else "re-landing"))
        if advance:
            if self.open is not None:
                o = self.open
                T = self.t - o.t0
                self.steps.append(Step(t0=float(o.t0), T=float(T), S=float(x_new - o.x),
                                       dls_fraction=float(o.dls / T) if T > 0 else 0.0,
                                       peak_normal_force=float(o.peak_n),
                                       peak_friction_ratio=float(o.peak_r),
                                       stance=SPOKES[o.spoke], flags=list(o.flags)))
            self.open = _OpenStep(self.t, k, x_new)
            self.lead = k
            self.advanced = True
            self.last_td = self.t
            self.touchdowns.append(Touchdown(float(self.t), self.q.copy(), self.qd.copy(),
                                             rear[0] if rear else -1, k,
                                             rear[1] if rear else math.nan, x_new))
        elif self.open is not None:
            self.open.x = x_new
        self.last_x = x_new
        self.flight_start = None
        self.add_event_sample()
        return False

    def close_samples(self):
        if not self.record:
            self.samples = None
            return
        n = self.s_idx
        t = self.s_t[:n]
        y = self.s_y[:n]
        ff = self.s_ff[:n]
        if self.ev_rows:
            et = np.array([r[0] for r in self.ev_rows])
            ey = np.array([r[2] for r in self.ev_rows])
            eff = np.array([r[3] for r in self.ev_rows])
            t = np.concatenate([t, et])
            y = np.concatenate([y, ey])
            ff = np.concatenate([ff, eff])
            # periodic samples before event samples at equal times; events in order
            key2 = np.concatenate([np.zeros(n), 1 + np.arange(len(et))])
            order = np.lexsort((key2, t))
            t, y, ff = t[order], y[order], ff[order]
        self.samples = {"t": t, "q": y[:, :self.nq], "qd": y[:, self.nq:], "foot_force": ff}
