"""Gait events and failures from MuJoCo's contact forces, robust to contact chatter.

MuJoCo reports forces, never events: a foot's normal force flickers to zero and back as
it unloads, and nothing says "the walker fell". ``Tracker`` turns blocks of samples
(paper coordinates, floor forces on the feet) into the shared records: touchdowns,
debounced lift-offs, steps (records.Step, the same descriptors as the reference) and
one records.Failure when the walk ends. It keeps its state between blocks, so a run
can be fed in chunks of any length.

Debounce: a foot is down from the first sample its normal force exceeds
CONTACT_FORCE_EPS; it lifts off only when the force then stays at or below it for
LIFTOFF_HOLD_S, or the tip rises LIFTOFF_RISE_M above the floor, whichever comes
first. The lift-off is dated at the start of that zero run. Shorter gaps are chatter
and are ignored. A touchdown is dated where the tip's height crosses zero, interpolated
between the last sample above the floor and the first with a contact force (the
floor sits at z = 0 for the tip whatever the foot radius, vcrw_mj.engine.model).

Phase descriptors the exact model has too (records.Step): MuJoCo's impact is not
instantaneous but lasts a few contact time constants, so the tracker takes each
touchdown's ``impact_window`` (IMPACT_TIMECONSTS contact time constants) as its soft
impact. A step's ``impact_energy_loss`` is, for the touchdown that ends it, the
mechanical energy (kinetic, gravitational, elastic) lost across that window less what
the dampers dissipated in it: the energy the impact took, as KE- - KE+ in the exact
model (the last step of a walk has none until its window has closed). ``peak_normal_force`` is the peak of
the feet's normal forces averaged over PEAK_AVERAGE_S, leaving out the window after
every rise of a foot's force from zero, touchdowns and micro-bounces alike (the exact
model's peak has no impulse in it, and its force does not flicker). ``slide_distance``
sums, over the feet that lift off in the step, how far each slid between its
touchdown and its last loaded sample (the net distance: a sticking soft contact
creeps back and forth by micrometres).

On uneven ground (``floor``, a reference_solver.terrain.Profile) heights are taken above
the profile under each tip, and the floor's force on a foot is split along the local
surface (tangential, normal), as in the exact solver.
"""
from __future__ import annotations

import heapq
import math

import numpy as np

from reference_solver.geometry import FREE_LIMB_MODELS, SPOKES
from reference_solver.params import Params
from reference_solver.records import Event, Failure, Step, friction_ratio_min_force
from reference_solver.terrain import FLAT, Profile

from . import event_scans as scan


def mechanical_energy(p: Params, model: str, q: np.ndarray, qd: np.ndarray,
                      spring_length: np.ndarray) -> np.ndarray:
    """Kinetic + gravitational + elastic energy [J] of sampled states in the paper's
    coordinates, (N, nq) -> (N,): limbs of mass m and inertia m a^2, VCRW3's upper
    body (m5, I5) at its centre of mass, the springs' k (l - L0)^2 / 2."""
    mass = [p.m] * 4 + ([p.m5] if model == "vcrw3" else [])
    inertia = [p.inertia] * 4 + ([p.I5] if model == "vcrw3" else [])
    e = 0.5 * p.k * np.sum((spring_length - p.L0) ** 2, axis=-1)
    gx, gz = p.g * np.sin(p.slope), -p.g * np.cos(p.slope)   # gravity in the slope frame
    for b, (mb, ib) in enumerate(zip(mass, inertia)):
        x, z, w = qd[..., 3 * b], qd[..., 3 * b + 1], qd[..., 3 * b + 2]
        e = e + 0.5 * mb * (x * x + z * z) + 0.5 * ib * w * w
        e = e - mb * (gx * q[..., 3 * b] + gz * q[..., 3 * b + 1])
    return e

#: A foot touches the floor while its normal force exceeds this [N].
CONTACT_FORCE_EPS = 1e-6
#: A lift-off needs the force to stay zero this long [s] ... (an unloading rear foot
#: leaves with zero speed and hovers micrometres above the floor, bouncing, for ~10 ms)
LIFTOFF_HOLD_S = 30e-3
#: ... or the tip to rise this far above the floor [m].
LIFTOFF_RISE_M = 0.5e-3
#: A fore foot that leaves within this time of its touchdown "lifts off at once" [s].
IMMEDIATE_LIFTOFF_S = 5e-3
#: A foot sliding farther than this along x while down is a slip failure [m]. Walking
#: gaits on the validation grid slide at most 0.2 mm per stance (the unloading rear
#: foot; 2 mm and more only next to the steep end of the band, slope 0.3 and up).
SLIP_DISTANCE_M = 5e-3
#: The wheel rolling back: mean limb angular velocity below minus this [rad/s].
ROLLBACK_RATE = 0.1
#: The wheel stopped: |mean limb angular velocity| below this ...[rad/s]
STOP_RATE = 0.02
#: ... for this long [s].
STOP_HOLD_S = 0.5
#: A flight phase longer than this is a failure; shorter ones are flagged [s]. The
#: reference's limit (reference_solver.hybrid.FLIGHT_MAX), so both call the same hop
#: a failure.
FLIGHT_MAX_S = 0.2
#: No new step within this time is a timeout [s].
STEP_TIMEOUT_S = 5.0
#: More touchdowns than this within one step is Zeno chatter.
MAX_TOUCHDOWNS_PER_STEP = 20
#: A spring shorter than this has collapsed [m].
SPRING_COLLAPSE_M = 1e-4
#: MuJoCo's soft impact is taken to last this many contact time constants after a
#: touchdown (a critically damped contact has settled to 0.3 % after eight).
IMPACT_TIMECONSTS = 8.0
#: ``peak_normal_force`` is the peak of the normal forces averaged over this long [s].
PEAK_AVERAGE_S = 5e-3


def impact_window(contact) -> float:
    """The soft impact's length [s] for ContactSettings ``contact``."""
    return IMPACT_TIMECONSTS * contact.effective_timeconst


def _stance_at(tip: np.ndarray, fn: np.ndarray, fore: int) -> int:
    """The stance foot at one sample (tips (8, 2), normal forces (8,)): the foremost
    foot with a contact force, the one the wheel must pass over next (in double
    support the fore foot, whose limb is the exact solver's lead limb, however little
    it carries yet); in flight ``fore``, the last foot to land in turn."""
    down = np.flatnonzero(fn > CONTACT_FORCE_EPS)
    if len(down) == 0:
        return fore
    return int(down[np.argmax(tip[down, 0])])


def _past_vertical(tip: np.ndarray, stance: int, slope: float) -> bool:
    """Whether the centre of the stance foot's limb (the midpoint of its two tips) is
    ahead of the foot along the level (downhill), at one sample of tips (8, 2)."""
    foot = tip[stance]
    d = 0.5 * (foot + tip[(stance + 4) % 8]) - foot
    return d[0] * np.cos(slope) + d[1] * np.sin(slope) > 0


class Tracker:
    """Turns samples into steps, events and at most one failure (see module doc)."""

    def __init__(self, p: Params, t0: float = 0.0, stance: str = "1A",
                 keep_events: bool = True, impact_window: float = 0.0,
                 model: str = "vcrw2", floor: Profile = FLAT):
        """``model``: which walker (its total mass sets where a foot's friction ratio
        counts, records.friction_ratio_min_force; VCRW1 and VCRW2 weigh the same; a foot
        out of turn is ``fold`` for walkers of free limbs (tw4), as in the reference,
        reference_solver.hybrid); ``impact_window``: the soft impact's length (module
        docstring); ``floor``: the ground (reference_solver.terrain.Profile; flat by
        default)."""
        self.p = p
        self.floor = floor
        self.impact_window = impact_window
        self.last_rose = -np.inf         # latest time a foot's force rose from zero
        self.impacts: list[dict] = []    # soft impacts whose energy is still open
        self.last_sample: tuple | None = None   # (t, energy, damper power) of the last
        self.slide = 0.0
        # tip x at each foot's last loaded sample before its latest fall to zero
        self.x_loaded = np.zeros(8)
        self.fn_tail = [np.zeros(0), np.zeros((0, 8))]   # the last PEAK_AVERAGE_S of samples
        self.ratio_min_force = friction_ratio_min_force(p, model)
        self.out_of_turn = "fold" if model in FREE_LIMB_MODELS else "wrong_tip"
        k0 = SPOKES.index(stance)
        self.down = np.zeros(8, bool)
        self.down[k0] = True
        self.raw = self.down.copy()
        self.fore = k0                 # last spoke that landed as the next in the ring
        self.rear: int | None = None   # the stance foot before it
        self.td_time = np.full(8, t0)
        self.td_x = np.zeros(8)
        self.pending: dict[int, float] = {}   # foot -> start time of its zero run
        self.step_t0: float | None = None     # open step: time of its touchdown
        self.step_rear_lift: float | None = None
        self.step_flags: list[str] = []
        self.step_touchdowns = 0
        self.peak_fn = 0.0
        self.peak_ratio = 0.0
        self.last_new_step = t0
        self.flight_since: float | None = None
        self.stop_since: float | None = None
        self.steps: list[Step] = []
        #: (time, rear spoke index) of every touchdown that advanced the ring
        self.touchdowns: list[tuple[float, int]] = []
        self.events: list[Event] = []
        self.keep_events = keep_events
        self.failure: Failure | None = None
        self.t_end = t0
        self.prev_t = t0
        self.prev_z: np.ndarray | None = None   # tip heights at the last sample seen
        self.prev_x: np.ndarray | None = None   # tip x along the floor there
        self.off_profile: tuple[float, float] | None = None   # (t, x) a tip left the ground

    # -- public -----------------------------------------------------------------------
    def feed(self, b) -> bool:
        """Process a block of samples (vcrw_mj.engine.rollout.Block: t, tips, limb_rates,
        force, finite, spring_length). Returns True once the walk has failed."""
        if self.failure is not None or len(b.t) == 0:
            return self.failure is not None
        t, tip, force = b.t, b.tips, b.force
        z = tip[..., 1]
        if not self.floor.flat:    # heights above the ground, forces in its local frame
            if self._left_profile(t, tip):
                return True
            h, s = self.floor.evaluate(tip[..., 0])
            z = z - h
            c = 1.0 / np.sqrt(1.0 + s * s)
            force = np.stack([(force[..., 0] + s * force[..., 1]) * c,
                              (force[..., 1] - s * force[..., 0]) * c], axis=-1)
        if self.prev_z is None:
            self.td_x[:] = tip[0, :, 0]
            self.prev_z, self.prev_t, self.prev_x = z[0], float(t[0]), tip[0, :, 0]
        self._t, self._z = t, z
        x, fx, fn = tip[..., 0], force[..., 0], force[..., 1]
        # contact flags, their changes in time order, and the samples clear of a soft
        # impact: impact_window after any foot's force rose from zero (touchdowns, and
        # the micro-bounces the debounce leaves out)
        raw, changes, self.last_rose, self._clear = scan.contacts(
            t, fn, self.raw, self.last_rose, self.impact_window + PEAK_AVERAGE_S,
            CONTACT_FORCE_EPS)
        # the normal forces averaged over PEAK_AVERAGE_S (peak_normal_force)
        self._fn_mean = self._averaged(t, fn)
        bad = self._first_bad(t, b.finite, b.limb_rates, b.spring_length, tip, fn,
                              getattr(b, "warnings", ()))
        # the transitions in time order (already in heap order)
        heap: list[tuple[int, int, int, float]] = [   # (index, order, foot, dated time)
            (i, order, k, float(t[i])) for i, order, k in changes.tolist()]
        # zero runs carried over from the last block
        for k, since in list(self.pending.items()):
            self._schedule_liftoff(heap, k, since, 0, t, raw, tip)
        cursor = 0
        while heap:
            i, order, k, date = heapq.heappop(heap)
            if bad is not None and bad[0] <= i:
                break
            if order == 1:                       # force rose above zero
                if self.down[k]:
                    self.pending.pop(k, None)    # chatter: still down
                    continue
                # the debounced state changes here: check the samples before it
                if self._advance(cursor, i, t, x, fn, fx):
                    return True
                cursor = i
                self._touchdown(k, self._touch_time(i, k), tip[i])
            elif order == 0:                     # force fell to zero
                if self.down[k]:
                    self.pending[k] = date
                    # where it left (slide_distance): the sample before, not the block's
                    # last loaded one, which may be its next stance a turn later
                    self.x_loaded[k] = x[i - 1, k] if i else self.prev_x[k]
                    self._schedule_liftoff(heap, k, date, i, t, raw, tip)
                continue
            else:                                # confirmed lift-off
                if not (self.down[k] and self.pending.get(k) == date):
                    continue
                if self._advance(cursor, i, t, x, fn, fx):
                    return True
                cursor = i
                del self.pending[k]
                self._liftoff(k, date)
            if self.failure is not None:
                return True
        end = len(t) if bad is None else bad[0]
        if self._advance(cursor, end, t, x, fn, fx):
            return True
        if bad is not None:
            self.fail(bad[1], float(t[bad[0]]), bad[2])
            return True
        self._impact_energy(b)
        self.raw = raw[-1].copy()
        self.t_end = float(t[-1])
        self.prev_z, self.prev_t, self.prev_x = z[-1].copy(), float(t[-1]), x[-1].copy()
        return False

    def _touch_time(self, i: int, k: int) -> float:
        """When foot k's tip crossed z = 0 before sample i (linear interpolation)."""
        t1, z1 = float(self._t[i]), float(self._z[i, k])
        t0, z0 = ((float(self._t[i - 1]), float(self._z[i - 1, k])) if i > 0
                  else (self.prev_t, float(self.prev_z[k])))
        if z0 > 0.0 >= z1 and t1 > t0:
            return t0 + (t1 - t0) * z0 / (z0 - z1)
        return t1

    def finish(self, t: float) -> None:
        """Close the run at time t: no partial step is reported."""
        self.t_end = t

    def fail(self, reason: str, t: float, detail: str) -> None:
        """Record the walk's failure, unless one is recorded already (the first
        stands); also for a failure found outside the samples (VCRW3's controller)."""
        if self.failure is None:
            contact = tuple(SPOKES[k] for k in np.flatnonzero(self.down))
            self.failure = Failure(reason, float(t), len(self.steps), contact, detail)
            self._event(t, "failure", "", f"{reason}: {detail}")

    # -- internals --------------------------------------------------------------------
    def _left_profile(self, t, tip) -> bool:
        """Whether a tip has gone past the ends of the profile (the walk cannot go on:
        the caller reports a profile too short for it, not a failure of the walker)."""
        lo, hi = self.floor.extent
        x = tip[..., 0]
        out = (x < lo) | (x > hi)
        if not out.any():
            return False
        i, k = np.argwhere(out)[0]
        self.off_profile = (float(t[i]), float(x[i, k]))
        return True

    def _schedule_liftoff(self, heap, k, since, i0, t, raw, tip) -> None:
        """Push the confirmation of foot k's zero run (started at time ``since``) at the
        first index >= i0 where it has lasted LIFTOFF_HOLD_S or the tip has risen
        LIFTOFF_RISE_M, unless the force comes back first."""
        i = scan.liftoff_at(t, self._z, raw, k, since, i0, LIFTOFF_HOLD_S, LIFTOFF_RISE_M)
        if i >= 0:
            heapq.heappush(heap, (i, 2, k, since))

    def _first_bad(self, t, finite, limb_rates, spring_length, tip, fn, warnings=()):
        """Earliest sample of numerical trouble, rolling back or a collapsed spring.
        A MuJoCo warning is dated at the end of its block (MuJoCo does not say when).
        A wheel that turns back is ``stopped`` if its stance limb had not passed the
        vertical over its foot when it turned, else ``rolled_back`` (as the exact
        solver names them)."""
        found = []
        if warnings:
            found.append((len(t) - 1, "numerical", f"MuJoCo warning {', '.join(warnings)}"))
        rate = np.add.reduce(limb_rates, axis=1) / limb_rates.shape[1]   # mean, cheaper
        nb, back, j, hit, since, short = scan.trouble(
            t, self.t_end, finite, rate, spring_length, ROLLBACK_RATE, STOP_RATE,
            STOP_HOLD_S, math.nan if self.stop_since is None else self.stop_since,
            SPRING_COLLAPSE_M)
        self.stop_since = None if math.isnan(since) else since
        if nb >= 0:
            found.append((nb, "numerical", "NaN in the state" if not finite[nb]
                          else "MuJoCo reset the state (bad acceleration)"))
        if back >= 0:             # j: the sample it turned back at
            stance = _stance_at(tip[j], fn[j], self.fore)
            if _past_vertical(tip[j], stance, self.p.slope):
                found.append((back, "rolled_back", f"mean limb rate {rate[back]:.3f} "
                              f"rad/s < -{ROLLBACK_RATE} rad/s past the vertical over "
                              f"the stance foot {SPOKES[stance]}"))
            else:
                found.append((back, "stopped", f"the stance limb on foot "
                              f"{SPOKES[stance]} turned back before the vertical over "
                              f"it (mean limb rate {rate[back]:.3f} rad/s)"))
        if hit >= 0:
            found.append((hit, "stopped", f"|mean limb rate| < {STOP_RATE} rad/s for "
                          f"{STOP_HOLD_S} s"))
        if short >= 0:
            found.append((short, "spring_collapse", f"a spring is shorter than "
                          f"{SPRING_COLLAPSE_M} m"))
        return min(found) if found else None

    def _advance(self, a: int, b: int, t, x, fn, fx) -> bool:
        """Checks on samples [a, b), over which the debounced contact state is fixed
        (x, fn, fx: the tips along the floor, the normal and tangential forces)."""
        if b <= a:
            return False
        # only while loaded: a released foot moves freely until its lift-off is
        # confirmed (VCRW3's torque swings it fast within LIFTOFF_HOLD_S)
        open_step = self.step_t0 is not None
        k, i, peak, ratio = scan.stretch(
            a, b, x, fn, fx, self.down, self.td_x, SLIP_DISTANCE_M, CONTACT_FORCE_EPS,
            open_step, self._fn_mean, self._clear, self.ratio_min_force)
        if k >= 0:                           # the first foot in ring order that slid
            self.fail("slip", float(t[i]), f"foot {SPOKES[k]} slid "
                       f"{abs(x[i, k] - self.td_x[k]) * 1e3:.1f} mm > "
                       f"{SLIP_DISTANCE_M * 1e3:g} mm")
            return True
        if self.flight_since is not None and t[b - 1] - self.flight_since > FLIGHT_MAX_S:
            self.fail("flight", self.flight_since + FLIGHT_MAX_S,
                       f"no foot down for more than {FLIGHT_MAX_S} s")
            return True
        if t[b - 1] - self.last_new_step > STEP_TIMEOUT_S:
            self.fail("timeout", self.last_new_step + STEP_TIMEOUT_S,
                       f"no new step within {STEP_TIMEOUT_S} s")
            return True
        if open_step:        # the peaks of the stretch: -inf where there is none
            self.peak_fn = max(self.peak_fn, peak)
            self.peak_ratio = max(self.peak_ratio, ratio)
        return False

    def _event(self, t: float, kind: str, spoke: str = "", detail: str = "") -> None:
        if self.keep_events:
            self.events.append(Event(t, kind, spoke, detail))

    def _touchdown(self, k: int, t: float, tip_now: np.ndarray) -> None:
        front = self._front()           # before foot k counts as down
        self.down[k] = True
        self.td_time[k] = t
        self.td_x[k] = tip_now[k, 0]
        self._event(t, "touchdown", SPOKES[k])
        flew = self.flight_since is not None
        self.flight_since = None
        nxt = (self.fore + 1) % 8
        if k == nxt:
            if self.step_t0 is not None:
                if flew:
                    self.step_flags.append("flight")
                self._close_step(t, tip_now[k, 0] - tip_now[self.fore, 0])
            elif flew:
                self.step_flags.append("flight")
            if self.impact_window > 0 and self.step_t0 is not None:   # it closed a step
                self.impacts.append({"t": t, "until": t + self.impact_window,
                                     "step": len(self.steps) - 1})
            self.rear, self.fore = self.fore, k
            self.touchdowns.append((t, self.rear))
            self.step_t0, self.step_rear_lift = t, None
            self.step_touchdowns = 1
            self.last_new_step = t
            if not self.down[self.rear]:
                self.step_rear_lift = t     # landed in flight: no double support
            return
        self.step_touchdowns += 1
        if k == self.fore:
            self.step_flags.append("fore_bounce")
            if flew:
                self.step_flags.append("flight")
            if self.step_touchdowns > MAX_TOUCHDOWNS_PER_STEP:
                self.fail("zeno", t, f"more than {MAX_TOUCHDOWNS_PER_STEP} touchdowns "
                           "in one step")
            return
        if k == (front - 1) % 8:
            self.fail("rolled_back", t, f"foot {SPOKES[k]} behind the stance foot "
                       f"{SPOKES[front]} touched the floor")
            return
        self.fail(self.out_of_turn, t, f"foot {SPOKES[k]} touched the floor (out of "
                   f"ring order); the next in the ring is {SPOKES[nxt]}")

    def _front(self) -> int:
        """The foremost foot down, as the exact solver's last contact: the fore foot, or
        the rear one while the fore foot has lifted again (in flight, the last to land in
        turn). The foot behind it touching is ``rolled_back`` (docs/model.md), in both
        engines whatever the wheel's rate then."""
        if not self.down[self.fore] and self.rear is not None and self.down[self.rear]:
            return self.rear
        return self.fore

    def _averaged(self, t: np.ndarray, fn: np.ndarray) -> np.ndarray:
        """(N, 8) normal forces averaged (time-weighted, whole intervals) over the
        PEAK_AVERAGE_S before each sample: MuJoCo's soft contact force flickers from
        step to step, most where the step size changes (the contact's stiffness
        follows it); the exact model's does not. The same for blocks of any length."""
        mean, *self.fn_tail = scan.averaged(*self.fn_tail, t, fn, PEAK_AVERAGE_S)
        return mean

    def _liftoff(self, k: int, date: float) -> None:
        # the distance the foot slid while down, touchdown to its last loaded sample
        self.slide += abs(float(self.x_loaded[k]) - float(self.td_x[k]))
        self.down[k] = False
        self._event(date, "liftoff", SPOKES[k])
        if self.step_t0 is not None:
            if k == self.rear and self.step_rear_lift is None:
                self.step_rear_lift = date
            elif k == self.fore:
                quick = date - self.td_time[k] < IMMEDIATE_LIFTOFF_S
                flag = "immediate_liftoff" if quick else "fore_lift"
                if flag not in self.step_flags:
                    self.step_flags.append(flag)
                self._event(date, "flag", SPOKES[k], flag)
        if not self.down.any():
            self.flight_since = date

    def _close_step(self, t: float, S: float) -> None:
        T = t - self.step_t0
        lift = self.step_rear_lift
        dls = T if lift is None else min(lift, t) - self.step_t0
        self.steps.append(Step(
            t0=self.step_t0, T=T, S=float(S), dls_fraction=max(0.0, dls) / T,
            peak_normal_force=self.peak_fn, peak_friction_ratio=self.peak_ratio,
            stance=SPOKES[self.fore], flags=list(dict.fromkeys(self.step_flags)),
            slide_distance=self.slide))
        self.step_flags = []
        self.peak_fn = 0.0
        self.peak_ratio = 0.0
        self.slide = 0.0

    def _impact_energy(self, b) -> None:
        """Advance the soft impacts' energy balance over this block (module docstring).
        Needs the block's state (q, qd, springs); synthetic blocks without it skip, and
        so does a tracker with no impact window (it never opens an impact)."""
        if self.impact_window <= 0 or not hasattr(b, "qd"):
            self.impacts.clear()
            return
        t = b.t
        if self.impacts:
            e = mechanical_energy(self.p, b.model, b.q, b.qd, b.spring_length)
            pw = self.p.c * np.sum(b.spring_rate ** 2, axis=1)
            if self.last_sample is not None:        # the sample before this block
                t0, e0, p0 = self.last_sample
                t, e, pw = np.r_[t0, t], np.r_[e0, e], np.r_[p0, pw]
            for imp in list(self.impacts):
                if "e0" not in imp:              # the last sample before the landing
                    i = max(int(np.searchsorted(t, imp["t"])) - 1, 0)
                    imp.update(e0=float(e[i]), dissipated=0.0, t_last=float(t[i]),
                               p_last=float(pw[i]))
                a = int(np.searchsorted(t, imp["t_last"], side="right"))
                j = int(np.searchsorted(t, imp["until"]))   # first sample past the window
                tt = np.r_[imp["t_last"], t[a:j + 1]]
                pp = np.r_[imp["p_last"], pw[a:j + 1]]
                imp["dissipated"] += float(np.sum(0.5 * (pp[1:] + pp[:-1]) * np.diff(tt)))
                imp["t_last"], imp["p_last"] = float(tt[-1]), float(pp[-1])
                if j < len(t):                   # closed: the step this touchdown ended
                    self.steps[imp["step"]].impact_energy_loss = (
                        imp["e0"] - float(e[j]) - imp["dissipated"])
                    self.impacts.remove(imp)
        last = slice(len(b.t) - 1, len(b.t))
        self.last_sample = (float(b.t[-1]),
                            float(mechanical_energy(self.p, b.model, b.q[last], b.qd[last],
                                                    b.spring_length[last])[0]),
                            float(self.p.c * np.sum(b.spring_rate[-1] ** 2)))

