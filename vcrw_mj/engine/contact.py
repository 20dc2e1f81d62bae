"""MuJoCo's contact and integration settings for the walkers, versioned.

The only difference between the MuJoCo models and the exact reference is the contact
model, so these settings decide the fidelity. They are a frozen dataclass with a
version string: the validation table prints the version, and any change to a default
must come with a new version (published numbers stay reproducible).
How each setting moves the error is measured in docs/contact_settings.md.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

from reference_solver.params import ParameterError

# MuJoCo's enum members by setting value; looked up when applied, so that reading the
# settings (the CLI's --set) does not import MuJoCo.
_CONES = {"elliptic": "mjCONE_ELLIPTIC", "pyramidal": "mjCONE_PYRAMIDAL"}
_INTEGRATORS = {"euler": "mjINT_EULER", "implicitfast": "mjINT_IMPLICITFAST",
                "implicit": "mjINT_IMPLICIT", "rk4": "mjINT_RK4"}


@dataclass(frozen=True)
class ContactSettings:
    """Foot-floor contact and integrator settings (SI units).

    timeconst is the contact's time constant (solref[0]): the stiffest that stays stable
    is two timesteps (MuJoCo clamps anything shorter to that); dampratio 1 is critical
    damping, the closest MuJoCo gets to the reference's perfectly inelastic impact.
    foot_radius is the colliding sphere at each tip: the exact model has point feet, and
    each millimetre of radius shortens T by about 0.7 %. The floor is lowered by the
    radius so that a tip touches at z = 0. The friction coefficient is Params.mu, not a
    contact setting. hfield_dx is the sample spacing of the height field that stands
    for uneven ground (vcrw_mj.engine.heightfield; it does nothing on the flat slope).
    The field defaults are version mj-contact-2 (DEFAULT below).
    """

    version: str = "mj-contact-2"
    timestep: float = 1e-3               # [s]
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
    hfield_dx: float = 2e-3              # uneven ground: height-field spacing [m]

    def __post_init__(self) -> None:
        if self.cone not in _CONES:
            raise ParameterError(f"contact cone must be one of {', '.join(_CONES)}, got {self.cone!r}")
        if self.integrator not in _INTEGRATORS:
            raise ParameterError(
                f"integrator must be one of {', '.join(_INTEGRATORS)}, got {self.integrator!r}")
        for name in ("timestep", "timeconst", "dampratio", "foot_radius", "impratio",
                     "tolerance", "hfield_dx"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"contact setting {name} must be positive, got {getattr(self, name)!r}")
        if len(self.solimp) != 5:
            raise ParameterError(f"solimp needs 5 numbers, got {self.solimp!r}")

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


#: The settings every command uses unless told otherwise (docs/contact_settings.md):
#: RK4 at 1 ms, within 1.04 % of the reference on the whole validation grid.
DEFAULT = ContactSettings()

#: The first published settings: implicitfast at 0.5 ms, as fast per simulated second
#: but 3 % off near the lower slope limit (b = 0.16, slope 0.09, VCRW2).
CONTACT_V1 = ContactSettings(version="mj-contact-1", timestep=5e-4, timeconst=1e-3,
                             integrator="implicitfast")

#: For closed loops stepping with mj_step1 / mj_step2 (VCRW3's controller): MuJoCo's
#: split step cannot run RK4 (it falls back to Euler), so they keep mj-contact-1.
CLOSED_LOOP_DEFAULT = CONTACT_V1

#: MuJoCo's own defaults on the same model, for comparison tables.
MUJOCO_DEFAULT = ContactSettings(version="mujoco-default", timestep=2e-3, timeconst=0.02,
                                 dampratio=1.0, solimp=(0.9, 0.95, 1e-3, 0.5, 2.0),
                                 foot_radius=0.01, cone="pyramidal", integrator="euler",
                                 iterations=100, tolerance=1e-8)


def parse_setting(text: str) -> tuple[str, object]:
    """``NAME=VALUE`` for a contact setting (``--contact``)."""
    name, sep, value = text.partition("=")
    name = name.strip()
    known = {f.name: f for f in fields(ContactSettings)} 
    if not sep or name not in known or name == "version":
        raise ParameterError(f"malformed or unknown contact setting {text!r}; known: "
                             f"{', '.join(k for k in known if k != 'version')}")
    value = value.strip()
    if name in ("cone", "integrator"):
        return name, value
    try:
        if name == "solimp":
            return name, tuple(float(v) for v in value.split(","))
        if name in ("noslip_iterations", "iterations"):
            return name, int(value)
        return name, float(value)
    except ValueError:
        raise ParameterError(f"contact setting {name}: {value!r} is not a number") from None


def is_setting(assignment: str) -> bool:
    """Whether a ``--set NAME=VALUE`` names a contact setting rather than a parameter."""
    name = assignment.partition("=")[0].strip()
    return name in {f.name for f in fields(ContactSettings)} - {"version"}


def from_assignments(assignments: list[str]) -> ContactSettings | None:
    """DEFAULT changed by the contact settings among ``--set`` values (None if none)."""
    mine = [parse_setting(a) for a in assignments if is_setting(a)]
    return DEFAULT.with_values(**dict(mine)) if mine else None


def default_for(model: str) -> ContactSettings:
    """The settings a walker runs with unless told otherwise, and that its MJCF file
    carries: VCRW3's closed loop needs the split step (CLOSED_LOOP_DEFAULT), the passive
    walkers DEFAULT."""
    return CLOSED_LOOP_DEFAULT if model == "vcrw3" else DEFAULT
