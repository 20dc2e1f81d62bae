"""Result records shared by both engines: steps, failures, gaits, trajectories.

Both engines fill the same records, so the CLI, the logs, the sweeps and the
cross-validation read one format. All quantities are SI.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

#: Failure reasons, and what each means physically (README "When things go wrong").
FAILURE_REASONS = {
    "stopped": "the stance limb stopped before the vertical: the wheel came to rest",
    "rolled_back": "the wheel rotated backwards (theta decreasing) before the next step",
    "wrong_tip": "a foot other than the next one in the ring touched the floor",
    "fold": "the walker's shape collapsed under its weight: with no pin between its "
            "limbs (tw4), a foot out of turn reached the floor (a third foot down, or a "
            "sagging limb)",
    "slip": "the friction ratio |F_t/F_n| of a stance foot exceeded mu (no-slip reading; "
            "in MuJoCo, a foot slid farther than the stated distance)",
    "indeterminate_contact": "the rigid contact had no consistent or several consistent "
                             "modes (Painleve-type: a sliding foot whose friction makes "
                             "its normal compliance vanish, or an impact without one "
                             "outcome)",
    "flight": "no foot touched the floor for longer than a short hop",
    "spring_collapse": "a spring-damper shrank to zero length",
    "zeno": "impacts piled up in finite time (Zeno chatter)",
    "numerical": "the integration broke down (NaN, MuJoCo warning, step size underflow)",
    "timeout": "no touchdown within the allowed time for one step",
}

#: ``GaitResult.floquet_method`` of the exact solver: the eigenvalues of the
#: central-difference Jacobian of its Poincare map at the fixed point (cycle.py).
FLOQUET_POINCARE_JACOBIAN = "poincare_jacobian"

#: Flags a step may carry: departures from the nominal sequence that the walker survived.
STEP_FLAGS = ("fore_lift", "immediate_liftoff", "fore_bounce", "flight")

#: The friction ratio |F_t/F_n| of a foot counts (``Step.peak_friction_ratio`` in both
#: engines, and the exact model's no-slip slip check) only while its normal force
#: exceeds this share of the walker's weight (its total mass, VCRW3's upper body
#: included): the ratio diverges as every rear foot unloads, and its last instants are
#: left out.
FRICTION_RATIO_MIN_WEIGHT_SHARE = 0.10


def friction_ratio_min_force(p, model: str) -> float:
    """The normal force [N] above which a foot's friction ratio counts (Params p)."""
    return FRICTION_RATIO_MIN_WEIGHT_SHARE * (p.total_mass(model) * p.g)


@dataclass
class Failure:
    reason: str            # one of FAILURE_REASONS
    t: float               # simulated time of the failure [s]
    step: int              # steps completed before it
    contact: tuple[str, ...] = ()   # spokes in contact at that moment
    detail: str = ""       # a human sentence with the numbers behind it

    def to_json(self) -> dict:
        return {"reason": self.reason, "t": self.t, "step": self.step,
                "contact": list(self.contact), "detail": self.detail}


@dataclass
class Step:
    """One step: from a touchdown to the next."""

    t0: float                  # time of the touchdown that starts the step [s]
    T: float                   # step period [s]
    S: float                   # step length along x [m]
    dls_fraction: float        # share of T spent in double support [-]
    peak_normal_force: float   # largest normal force on any foot in the step [N]
    peak_friction_ratio: float  # largest checked |F_t/F_n| in the step [-]
    stance: str = ""           # spoke that landed at t0
    flags: list[str] = field(default_factory=list)
    energy_input: float | None = None   # VCRW3: integral |u (th1' - th5')| dt [J]
    slide_distance: float | None = None  # total tangential slide of feet down [m]
    #                                     (exact model; 0 under no slip)
    impact_energy_loss: float | None = None  # mechanical energy the impacts of the step
    #                                     took, the touchdown that ends it included
    #                                     (exact model: KE- - KE+ of each impulse) [J]
    impact_friction_ratio: float | None = None  # |P_t/P_n| of the landing impulse of
    #                                     the touchdown that ends the step (or of a
    #                                     re-landing in it, the largest; exact model) [-]

    @property
    def V(self) -> float:
        return self.S / self.T

    def to_json(self) -> dict:
        d = asdict(self)
        d["V"] = self.V
        return d


@dataclass
class Event:
    t: float
    kind: str      # "touchdown", "liftoff", "flag", "failure"; "slide", "stick" (Coulomb)
    spoke: str = ""
    detail: str = ""


@dataclass
class Trajectory:
    """Samples of a run in the paper's coordinates, the same for both engines.

    q, qd: (N, nq) with nq = 12 (15 for VCRW3). foot_force: (N, 8, 2), the floor's
    force on each foot (its x and z components in the slope frame: tangential and
    normal on flat ground), zero when not in contact. spring_length, spring_force: (N, 8) in geometry.SPRINGS order, tension
    positive. u: (N,) VCRW3's torque, else None.
    """

    model: str
    engine: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    foot_force: np.ndarray
    spring_length: np.ndarray
    spring_force: np.ndarray
    u: np.ndarray | None = None
    events: list[Event] = field(default_factory=list)


@dataclass
class GaitResult:
    """What ``vcrw gait`` reports (docs/cli.md)."""

    model: str
    engine: str
    method: str
    params: dict
    steps: list[Step]
    failure: Failure | None = None
    period: int = 1
    multipliers: list[complex] | None = None
    floquet_method: str | None = None   # how the multipliers were found
    sr: float | None = None
    wall_time_s: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def status(self) -> str:
        return "failed" if self.failure is not None else "walking"

    @property
    def step_period(self) -> float | None:
        return float(np.mean([s.T for s in self.steps])) if self.steps else None

    @property
    def step_length(self) -> float | None:
        return float(np.mean([s.S for s in self.steps])) if self.steps else None

    @property
    def speed(self) -> float | None:
        if not self.steps:
            return None
        return sum(s.S for s in self.steps) / sum(s.T for s in self.steps)

    @property
    def floquet_max(self) -> float | None:
        return None if self.multipliers is None else float(max(abs(m) for m in self.multipliers))

    def to_json(self) -> dict:
        mult = None if self.multipliers is None else [
            [float(np.real(m)), float(np.imag(m))] for m in self.multipliers]
        return {
            "model": self.model, "engine": self.engine, "method": self.method,
            "slope": self.params.get("slope"), "params": self.params,
            "status": self.status,
            "failure": None if self.failure is None else self.failure.to_json(),
            "period": self.period, "steps": [s.to_json() for s in self.steps],
            "step_period": self.step_period, "step_length": self.step_length,
            "speed": self.speed, "floquet_max": self.floquet_max,
            "multipliers": mult, "floquet_method": self.floquet_method, "sr": self.sr, "wall_time_s": self.wall_time_s,
            "notes": self.notes,
        }


@dataclass
class Run:
    """What ``simulate`` returns in both engines: the samples, the steps, the end."""

    model: str
    engine: str
    params: dict
    trajectory: Trajectory | None
    steps: list[Step]
    failure: Failure | None
    duration: float          # simulated time actually covered [s]
    wall_time_s: float = 0.0
    contact: dict | None = None   # the engine's contact settings (MuJoCo), for logs
    terrain: object = None        # the ground walked on (reference_solver.terrain.Profile;
    #                               None: the flat slope)

    def to_json(self) -> dict:
        return {"model": self.model, "engine": self.engine, "params": self.params,
                "contact": self.contact,
                "terrain": None if self.terrain is None else self.terrain.spec,
                "status": "failed" if self.failure else "walking",
                "failure": None if self.failure is None else self.failure.to_json(),
                "steps": [s.to_json() for s in self.steps],
                "simulated_time_s": self.duration, "wall_time_s": self.wall_time_s}


@dataclass
class DropResult:
    """The drop test (``vcrw drop``): a fall from rest onto level ground, both engines.

    The exact engine gives the impact's impulse and energy (the impact is
    instantaneous: its contact force is unbounded, so ``peak_contact_force`` is None);
    MuJoCo gives the peak contact force, which depends on its contact stiffness
    (``contact``), and integrates its impulse over the contact's transient.
    """

    model: str
    engine: str
    params: dict
    height: float                  # lowest foot above the floor at release [m]
    spin: float                    # rotation rate at release, clockwise [rad/s]
    landing_foot: str              # the spoke that landed first
    t_impact: float                # time of the landing [s]
    impact_speed: float            # the foot's speed into the floor just before [m/s]
    impulse: list[float]           # floor's impulse on the walker (x, z) [N s]
    limb_impulse: list[float]      # |change of momentum| of limbs 1..4 at the impact [N s]
    kinetic_energy: float          # kinetic energy just before the impact [J]
    energy_impact: float           # kinetic energy the impact dissipated [J]
    energy_damped: float           # energy the dampers dissipated after it, in the window [J]
    peak_spring_force: float       # largest spring tension after the impact [N]
    spring_force_release: float    # largest spring tension at release (the prestress) [N]
    max_deformation: float         # largest |change of a spring's length| from release [m]
    peak_contact_force: float | None   # MuJoCo: largest normal force on a foot [N]
    contact: dict | None           # MuJoCo: contact settings (its stiffness)
    window: float                  # time followed after the impact [s]
    ended: str                     # how the window ended
    wall_time_s: float = 0.0

    def to_json(self) -> dict:
        return asdict(self)
