"""MuJoCo's contact and integration settings for the walkers, versioned.

The only difference between the MuJoCo models and the exact reference is the contact
model, so these settings decide the fidelity. They are a frozen dataclass with a
version string: the validation table prints the version, and any change to a default
must come with a new version (published numbers stay reproducible).
How each setting moves the error is measured in docs/contact_settings.md.
"""
from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace

from reference_solver.params import ParameterError

#: At most this many doublings between the finest and the coarsest step.
MAX_RUNGS = 8

# MuJoCo's enum members by setting value; looked up when applied, so that reading the
# settings (the CLI's --set) does not import MuJoCo.
_CONES = {"elliptic": "mjCONE_ELLIPTIC", "pyramidal": "mjCONE_PYRAMIDAL"}
_INTEGRATORS = {"euler": "mjINT_EULER", "implicitfast": "mjINT_IMPLICITFAST",
                "implicit": "mjINT_IMPLICIT", "rk4": "mjINT_RK4"}


@dataclass(frozen=True)
class ContactSettings:
    """Foot-floor contact and integrator settings (SI units).

    timeconst is the contact's time constant (solref[0]): the stiffest that stays stable
    is two timesteps (MuJoCo clamps anything shorter to that, its refsafe rule).
    dampratio (solref[1]) is its damping ratio: critical damping (1) still lets a
    landing foot rebound with e^-2 = 13.5 % of its speed, 2 with 4.8 %, which is what
    makes MuJoCo's impact approach the exact model's perfectly inelastic one
    (docs/contact_settings.md, "Convergence"). foot_radius is the colliding sphere at
    each tip: the exact model has point feet, and each millimetre of radius shortens T
    by about 0.7 %. The floor is lowered by the radius so that a tip touches at z = 0.
    The friction coefficient is Params.mu, not a contact setting.

    Event-aware stepping (vcrw_mj.engine.stepper): ``timestep`` is the finest step,
    taken around touchdowns and lift-offs; in smooth phases the step doubles, one rung
    at a time, up to ``timestep_max``. A step never exceeds ``event_fraction`` of the
    predicted time to the next contact event (a free tip reaching the floor, a loaded
    foot's normal force in double support reaching zero), and stays at ``timestep``
    for ``event_hold`` after a foot's contact force appears or vanishes. The contact
    time constant follows the step (refsafe), so ``timeconst`` and ``dampratio`` apply
    at the finest step, where impacts happen; the coarser steps, where the feet are at
    rest, get two timesteps and ``smooth_dampratio`` (a higher ratio there would only
    soften the stance contact). ``timestep_max = timestep`` is uniform stepping.

    hfield_dx is the sample spacing of the height field that stands for uneven ground
    (vcrw_mj.engine.heightfield). It does nothing on the flat slope, so adding it left
    every published version's flat-ground numbers as they were, and no version changed
    for it (mj-contact-3 included).

    The field defaults are version mj-contact-2; DEFAULT below is the current default.
    """

    version: str = "mj-contact-2"
    timestep: float = 1e-3               # finest step [s]
    timeconst: float = 2e-3              # solref[0] [s]
    dampratio: float = 1.0               # solref[1] [-]
    solimp: tuple[float, ...] = (0.9, 0.95, 1e-3, 0.5, 2.0)
    foot_radius: float = 5e-6            # [m]
    cone: str = "elliptic"
    integrator: str = "rk4"
    impratio: float = 1.0
    noslip_iterations: int = 0
    iterations: int = 100                # solver iterations per step
    tolerance: float = 1e-10             # solver tolerance
    timestep_max: float = 1e-3           # coarsest step, timestep * 2^n [s]
    event_fraction: float = 0.5          # step / predicted time to the next event [-]
    event_hold: float = 4e-3             # finest steps after a contact starts or ends [s]
    smooth_dampratio: float = 1.0        # solref[1] at the coarser steps [-]
    hfield_dx: float = 2e-3              # uneven ground: height-field spacing [m]

    def __post_init__(self) -> None:
        if self.cone not in _CONES:
            raise ParameterError(f"contact cone must be one of {', '.join(_CONES)}, got {self.cone!r}")
        if self.integrator not in _INTEGRATORS:
            raise ParameterError(
                f"integrator must be one of {', '.join(_INTEGRATORS)}, got {self.integrator!r}")
        for name in ("timestep", "timeconst", "dampratio", "foot_radius", "impratio",
                     "tolerance", "timestep_max", "event_fraction", "smooth_dampratio",
                     "hfield_dx"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"contact setting {name} must be positive, got {getattr(self, name)!r}")
        for name, least in (("iterations", 1), ("noslip_iterations", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < least:
                raise ParameterError(f"contact setting {name} must be a whole number of at "
                                     f"least {least}, got {v!r}")
        if not self.event_hold >= 0:
            raise ParameterError(f"contact setting event_hold must be zero or positive, "
                                 f"got {self.event_hold!r}")
        if len(self.solimp) != 5:
            raise ParameterError(f"solimp needs 5 numbers, got {self.solimp!r}")
        ratio = self.timestep_max / self.timestep
        if not (ratio >= 1 and abs(ratio - 2 ** round(math.log2(ratio))) < 1e-9 * ratio):
            raise ParameterError(f"timestep_max ({self.timestep_max:g} s) must be timestep "
                                 f"({self.timestep:g} s) times a power of two")
        if ratio > 2 ** MAX_RUNGS:
            raise ParameterError(f"timestep_max / timestep is at most 2^{MAX_RUNGS}")

    @property
    def timesteps(self) -> tuple[float, ...]:
        """The steps of event-aware stepping, finest first: timestep * 2^j [s]."""
        n = round(math.log2(self.timestep_max / self.timestep))
        return tuple(self.timestep * 2 ** j for j in range(n + 1))

    @property
    def effective_timeconst(self) -> float:
        """The contact time constant MuJoCo applies at the finest step [s]: at least
        two timesteps (its refsafe rule)."""
        return max(self.timeconst, 2 * self.timestep)

    @property
    def solref(self) -> tuple[float, float]:
        return (self.timeconst, self.dampratio)

    def with_values(self, **values) -> "ContactSettings":
        """A copy with settings changed by name (unknown names raise ParameterError).
        A changed copy is marked in its version string so tables never pass it off as
        the default."""
        known = {f.name for f in fields(self)} - {"version"}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError(f"unknown contact setting {unknown[0]!r}; known: {', '.join(sorted(known))}")
        if ("timestep" in values and "timestep_max" not in values
                and self.timestep_max == self.timestep):      # uniform stays uniform
            values = {**values, "timestep_max": values["timestep"]}
        changed = {k: v for k, v in values.items() if getattr(self, k) != v}
        if not changed:
            return self
        tag = ",".join(f"{k}={v}" for k, v in sorted(changed.items()))
        return replace(self, version=f"{self.version}+{tag}", **changed)

    def as_dict(self) -> dict:
        return asdict(self)

    def apply_options(self, opt) -> None:
        """Write the solver/integrator part onto an MjSpec option or MjModel.opt."""
        import mujoco
        opt.timestep = self.timestep
        opt.cone = getattr(mujoco.mjtCone, _CONES[self.cone])
        opt.integrator = getattr(mujoco.mjtIntegrator, _INTEGRATORS[self.integrator])
        opt.impratio = self.impratio
        opt.noslip_iterations = self.noslip_iterations
        opt.iterations = self.iterations
        opt.tolerance = self.tolerance


#: The previous default: RK4 at 1 ms, uniform steps; within 1.04 % of the no-slip
#: reference on the whole validation grid at mu = 10.
CONTACT_V2 = ContactSettings()

#: The first published settings: implicitfast at 0.5 ms, as fast per simulated second
#: but 3 % off near the lower slope limit (b = 0.16, slope 0.09, VCRW2).
CONTACT_V1 = ContactSettings(version="mj-contact-1", timestep=5e-4, timeconst=1e-3,
                             integrator="implicitfast", timestep_max=5e-4)

#: The settings every command uses unless told otherwise (docs/contact_settings.md,
#: "The default"): event-aware RK4 from 0.25 ms at contact events to 2 ms between,
#: the impacts' contact over-damped (2) so that a landing foot hardly rebounds.
DEFAULT = ContactSettings(version="mj-contact-3", timestep=2.5e-4, timeconst=5e-4,
                          dampratio=2.0, timestep_max=2e-3, event_hold=8e-3)

#: For closed loops stepping with mj_step1 / mj_step2 (VCRW3's controller): MuJoCo's
#: split step cannot run RK4 (it falls back to Euler), so mj-contact-1's integration,
#: implicitfast at 0.5 ms, with a contact impedance (solimp) that rises from 0.1 at
#: zero penetration to 0.95 at 10 um. A foot unloading at MuJoCo's default impedance
#: (0.9 at zero penetration) sits a fraction of a micrometre deep while it still
#: carries tens of newtons, and its force jumps to zero each time the foot rises out
#: of the floor: VCRW3's rear foot then flickers out and leaves 25 ms early, where
#: the exact model holds it until its normal force reaches zero (docs/vcrw3.md).
#: With 0.1 at zero penetration the force fades to zero with the penetration; a
#: loaded foot, some micrometres deep, gets 0.95 as before.
CLOSED_LOOP_DEFAULT = ContactSettings(version="mj-contact-4", timestep=5e-4,
                                      timeconst=1e-3, integrator="implicitfast",
                                      timestep_max=5e-4,
                                      solimp=(0.1, 0.95, 1e-5, 0.5, 2.0))

#: MuJoCo's own defaults on the same model, for comparison tables.
MUJOCO_DEFAULT = ContactSettings(version="mujoco-default", timestep=2e-3, timeconst=0.02,
                                 dampratio=1.0, solimp=(0.9, 0.95, 1e-3, 0.5, 2.0),
                                 foot_radius=0.01, cone="pyramidal", integrator="euler",
                                 iterations=100, tolerance=1e-8, timestep_max=2e-3)

#: Every published version by name (``--set version=mj-contact-2``), so that numbers
#: measured with an older default stay reproducible.
VERSIONS = {c.version: c for c in (CONTACT_V1, CONTACT_V2, DEFAULT, CLOSED_LOOP_DEFAULT,
                                    MUJOCO_DEFAULT)}


def by_name(version: str) -> ContactSettings:
    """A published version of the settings by its name."""
    if version not in VERSIONS:
        raise ParameterError(f"unknown contact settings version {version!r}; known: "
                             f"{', '.join(VERSIONS)}")
    return VERSIONS[version]


def parse_setting(text: str) -> tuple[str, object]:
    """``NAME=VALUE`` for a contact setting (``--set``); ``version=NAME`` picks a
    published version as the base."""
    name, sep, value = text.partition("=")
    name = name.strip()
    known = {f.name: f for f in fields(ContactSettings)}
    if not sep or name not in known:
        raise ParameterError(f"malformed or unknown contact setting {text!r}; known: "
                             f"{', '.join(setting_names())}")
    value = value.strip()
    if name in ("cone", "integrator", "version"):
        return name, value
    try:
        if name == "solimp":
            return name, tuple(float(v) for v in value.split(","))
        if name in ("noslip_iterations", "iterations"):
            return name, int(value)
        return name, float(value)
    except ValueError:
        raise ParameterError(f"contact setting {name}: {value!r} is not a number") from None


def setting_names() -> list[str]:
    """The names of the contact settings (``--set NAME=VALUE`` with --engine mujoco)."""
    return [f.name for f in fields(ContactSettings)]


def is_setting(assignment: str) -> bool:
    """Whether a ``--set NAME=VALUE`` names a contact setting rather than a parameter."""
    return assignment.partition("=")[0].strip() in setting_names()


def from_values(values: Mapping, model: str | None = None) -> ContactSettings:
    """Settings from names and values (``{"timestep": 5e-4}``): the version named by
    ``version`` (default: the walker's own, default_for(model), or DEFAULT), changed by
    the other values."""
    values = dict(values)
    if "version" in values:
        base = by_name(values.pop("version"))
    else:
        base = DEFAULT if model is None else default_for(model)
    return base.with_values(**values)


def default_for(model: str) -> ContactSettings:
    """The settings a walker runs with unless told otherwise, and that its MJCF file
    carries: VCRW3's closed loop needs the split step (CLOSED_LOOP_DEFAULT), the passive
    walkers DEFAULT (a plain MJCF file steps uniformly, at DEFAULT's finest step)."""
    return CLOSED_LOOP_DEFAULT if model == "vcrw3" else DEFAULT
