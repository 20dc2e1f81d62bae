"""The one source of truth for every physical parameter of the VCRW models.

Table I of the paper, the readings of docs/model.md for what it leaves open, the
named presets, and the validation every engine relies on. Nothing else in the
package writes a physical constant down.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

from .errors import ParameterError

MODELS = ("vcrw1", "vcrw2", "vcrw3", "rw8", "tw4")
#: The walkers of the model family (docs/family.md): the rigid eight-legged rimless
#: wheel, VCRW1, VCRW2 and the four-frame tensegrity walker, from most to least rigid.
FAMILY = ("rw8", "vcrw1", "vcrw2", "tw4")
#: The walkers without a controller: they walk passively down a slope (a sweep's
#: default axis), and the batched trials of the studies of many short walks (mfpt,
#: basin) run them; VCRW3 needs its controller's own stepping loop.
PASSIVE_MODELS = tuple(m for m in MODELS if m != "vcrw3")
#: Models without spring-dampers: the springs' parameters do not apply to them.
SPRINGLESS_MODELS = ("rw8",)
#: Parameters of the spring-dampers (and of where they attach).
SPRING_PARAMS = ("b", "k", "c", "L0")

#: Friction laws of the exact model's feet: no slip (the paper's reading, the default:
#: a foot down is held until its normal force reaches zero) and Coulomb friction with
#: the coefficient mu (a foot slides where it would need more; docs/model.md).
FRICTION_LAWS = ("no_slip", "coulomb")

#: Largest |slope| on which the eight-spoke wheel can stand in double support:
#: half the 45-degree spoke angle (rad). Steeper slopes cannot hold it still.
MAX_STANDING_SLOPE = math.pi / 8

#: The specific resistance the paper reports for VCRW3 (Fig. 4.02 (d)).
PAPER_VCRW3_SR = 0.1054

#: The b values of Figs. 3-4 (not printed in the paper; docs/model.md's grid) [m].
DEFAULT_B_GRID = (0.16, 0.18, 0.20, 0.22, 0.24, 0.26, 0.28, 0.30)

#: Default slope range of a sweep, START:STOP:N (inclusive, rad): from near level
#: ground to half the largest standing slope, wide enough to bracket the gait's band.
DEFAULT_SLOPE_RANGE = "0.02:0.2:16"


@dataclass(frozen=True)
class Spec:
    """What a parameter means, its unit, and the open/closed interval it must lie in."""

    doc: str
    unit: str
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = True
    hi_open: bool = True
    vcrw3_only: bool = False

    def applies_to(self, model: str, name: str) -> bool:
        """Whether this parameter (called ``name``) is one of ``model``'s."""
        if self.vcrw3_only:
            return model == "vcrw3"
        return not (name in SPRING_PARAMS and model in SPRINGLESS_MODELS)

    def range_text(self) -> str:
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open else "]"
        return f"{left}{self.lo:g}, {self.hi:g}{right}"

    def contains(self, v: float) -> bool:
        lo_ok = v > self.lo if self.lo_open else v >= self.lo
        hi_ok = v < self.hi if self.hi_open else v <= self.hi
        return lo_ok and hi_ok


@dataclass(frozen=True)
class Params:
    """Physical parameters (SI units). Defaults are Table I and docs/model.md.

    The four limbs share m, a, b, L as in Table I. ``slope`` is phi, the angle of the
    floor (x points down the slope). VCRW3's upper-body fields are ignored by VCRW1/2.
    """

    m: float = 1.0        # limb mass [kg]
    a: float = 0.15       # limb radius of gyration about its centre [m]
    b: float = 0.25       # spring attachment distance from the limb centre [m]
    L: float = 0.3        # half length of a limb (centre to tip) [m]
    k: float = 200.0      # spring stiffness [N/m]
    c: float = 10.0       # damper coefficient [N s/m]
    L0: float = 0.1       # spring natural length [m]
    g: float = 9.81       # gravity [m/s^2] (not printed in the paper)
    mu: float = 2.0       # foot-floor friction coefficient [-] (not in the paper)
    omega0: float = 1.5   # initial rigid rotation rate about foot 1A [rad/s]
    theta1: float = 0.0   # initial angle of limb 1 [rad]
    slope: float = 0.1    # floor angle phi [rad]
    # VCRW3 upper body and controller (Section IV)
    L5: float = 0.3       # upper-body length [m]
    m5: float = 1.0       # upper-body mass [kg]
    I5: float = 0.0225    # upper-body inertia about its own COM [kg m^2]
    d5: float = 0.3       # COM distance from the hinge [m]; docs/model.md reading: L5
    KP: float = 100.0     # PD stiffness [1/s^2]
    KD: float = 20.0      # PD damping [1/s]
    theta5d: float = 0.3  # target upper-body angle [rad]

    # -- construction -------------------------------------------------------------
    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParameterError(f"parameter {f.name} must be a number, got {v!r}")
            if not math.isfinite(v):
                raise ParameterError(f"parameter {f.name} must be finite, got {v!r}")
            spec = SPECS[f.name]
            if not spec.contains(float(v)):
                raise ParameterError(
                    f"parameter {f.name}={v:g} is outside its range {spec.range_text()} "
                    f"{spec.unit}: {spec.doc}")
        if self.b > self.L:
            raise ParameterError(
                f"parameter b={self.b:g} must lie in (0, L={self.L:g}] m: the spring "
                "attachment sits on the limb")
        if self.d5 > self.L5:
            raise ParameterError(
                f"parameter d5={self.d5:g} must lie in [0, L5={self.L5:g}] m: the "
                "upper body's centre of mass sits on the link")

    def with_values(self, **values: float) -> "Params":
        """A copy with some values changed, validated (unknown names raise)."""
        unknown = sorted(set(values) - set(SPECS))
        if unknown:
            raise ParameterError(
                f"unknown parameter {unknown[0]!r}; known: {', '.join(SPECS)}")
        return replace(self, **{k: float(v) for k, v in values.items()})

    def as_dict(self, model: str | None = None) -> dict[str, float]:
        """The parameters that matter to ``model`` (all when None)."""
        d = asdict(self)
        if model is not None:
            d = {k: v for k, v in d.items() if SPECS[k].applies_to(model, k)}
        return d

    # -- derived quantities -------------------------------------------------------
    @property
    def inertia(self) -> float:
        """Limb moment of inertia about its centre, m a^2 [kg m^2]."""
        return self.m * self.a ** 2

    def total_mass(self, model: str) -> float:
        """Mass of the whole walker [kg] (the M of specific resistance)."""
        return 4 * self.m + (self.m5 if model == "vcrw3" else 0.0)


_POS = dict(lo=0.0)
SPECS: dict[str, Spec] = {
    "m": Spec("limb mass", "kg", **_POS),
    "a": Spec("limb radius of gyration", "m", **_POS),
    "b": Spec("spring attachment distance from the limb centre", "m", **_POS),
    "L": Spec("limb half length", "m", **_POS),
    "k": Spec("spring stiffness", "N/m", lo=0.0, lo_open=False),
    "c": Spec("damper coefficient", "N s/m", lo=0.0, lo_open=False),
    "L0": Spec("spring natural length", "m", **_POS),
    "g": Spec("gravity", "m/s^2", **_POS),
    "mu": Spec("friction coefficient", "-", lo=0.0, lo_open=False),
    "omega0": Spec("initial rotation rate", "rad/s", lo=-10.0, hi=10.0,
                   lo_open=False, hi_open=False),
    "theta1": Spec("initial angle of limb 1 (foot 1A must be the lowest)", "rad",
                   lo=-math.pi / 8, hi=math.pi / 8),
    "slope": Spec("floor angle (the wheel cannot stand beyond pi/8)", "rad",
                  lo=-MAX_STANDING_SLOPE, hi=MAX_STANDING_SLOPE),
    "L5": Spec("upper-body length", "m", vcrw3_only=True, **_POS),
    "m5": Spec("upper-body mass", "kg", vcrw3_only=True, **_POS),
    "I5": Spec("upper-body inertia about its centre of mass", "kg m^2",
               vcrw3_only=True, **_POS),
    "d5": Spec("upper-body COM distance from its hinge", "m", lo=0.0, lo_open=False,
               vcrw3_only=True),
    "KP": Spec("PD stiffness", "1/s^2", vcrw3_only=True, **_POS),
    "KD": Spec("PD damping", "1/s", vcrw3_only=True, **_POS),
    "theta5d": Spec("target upper-body angle", "rad", lo=-math.pi / 2, hi=math.pi / 2,
                    vcrw3_only=True),
}

#: Named parameter sets per model. ``paper`` is what the paper prints (Table I,
#: phi = 0.1 for the passive walkers, level ground and Section IV for VCRW3).
PRESETS: dict[str, dict[str, dict[str, float]]] = {
    "vcrw1": {"paper": {}},
    "vcrw2": {"paper": {}},
    # The model family (docs/family.md): Table I's limbs, the paper's slope.
    "rw8": {"paper": {}},
    "tw4": {"paper": {}},
    # VCRW3 (docs/vcrw3.md; `python -m reference_solver.vcrw3_study` prints the numbers):
    # the paper's theta5d = 0.3 gives no level gait in the exact model under docs/model.md's
    # readings, so beside `paper` there are, per reading of the upper body's COM, the
    # smallest theta5d with a stable 4-step cycle (bisection to 1e-4 rad, rounded into
    # the walking side) and the theta5d whose SR equals PAPER_VCRW3_SR.
    "vcrw3": {"paper": {"slope": 0.0},
              "walk_min": {"slope": 0.0, "theta5d": 0.3407},
              "paper_sr": {"slope": 0.0, "theta5d": 0.4808},
              "walk_min_d5_half": {"slope": 0.0, "d5": 0.15, "theta5d": 0.7882},
              "paper_sr_d5_half": {"slope": 0.0, "d5": 0.15, "theta5d": 1.3392}},
}

#: The preset a command uses when none is named (VCRW3: the paper's values do not walk;
#: `paper_sr` walks and reproduces the paper's specific resistance, docs/vcrw3.md).
DEFAULT_PRESET = {"vcrw1": "paper", "vcrw2": "paper", "vcrw3": "paper_sr",
                  "rw8": "paper", "tw4": "paper"}


def check_friction(friction: str) -> str:
    if friction not in FRICTION_LAWS:
        raise ParameterError(f"unknown friction law {friction!r}; known: "
                             f"{', '.join(FRICTION_LAWS)}")
    return friction


def check_model(model: str) -> str:
    if model not in MODELS:
        raise ParameterError(f"unknown model {model!r}; known: {', '.join(MODELS)}")
    return model


def make_params(model: str, preset: str | None = None, slope: float | None = None,
                **values: float) -> Params:
    """Parameters of ``model``: preset (default preset when None), then ``slope``,
    then individual values. Names that do not apply to the model are refused."""
    check_model(model)
    name = DEFAULT_PRESET[model] if preset is None else preset
    if name not in PRESETS[model]:
        raise ParameterError(
            f"unknown preset {name!r} for {model}; known: {', '.join(PRESETS[model])}")
    for key in values:
        if key in SPECS and not SPECS[key].applies_to(model, key):
            raise ParameterError(f"parameter {key} is not one of {model}'s: "
                                 + _not_applying(model, key))
    merged = dict(PRESETS[model][name])
    if slope is not None:
        merged["slope"] = slope
    merged.update(values)
    return Params().with_values(**merged)


def _not_applying(model: str, key: str) -> str:
    if SPECS[key].vcrw3_only:
        return "it applies only to vcrw3"
    return f"{model} has no spring-dampers ({', '.join(SPRING_PARAMS)} do not apply)"


def unknown_parameter(name: str, model: str | None = None, also: str = "") -> str:
    """The error text for a parameter name that does not exist: the names ``model``
    takes (every name when None), then ``also`` (other names the option takes)."""
    if model in MODELS:
        known = f"{model}'s: {', '.join(k for k in SPECS if SPECS[k].applies_to(model, k))}"
    else:
        known = f"known: {', '.join(SPECS)}"
    return f"unknown parameter {name!r}; {known}" + (f"; {also}" if also else "")


def parse_assignment(text: str, model: str | None = None, also: str = "") -> tuple[str, float]:
    """``NAME=VALUE`` as given to ``--set``; raises ParameterError when malformed
    (an unknown name: ``unknown_parameter``'s text)."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ParameterError(f"malformed --set {text!r}: expected NAME=VALUE")
    if name not in SPECS:
        raise ParameterError(unknown_parameter(name, model, also))
    return name, parse_number(value, f"--set {name}")


def check_no_repeats(texts: list[str]) -> None:
    """``--set m=1 --set m=2`` is refused: which one was meant is not ours to guess."""
    seen: dict[str, str] = {}
    for text in texts:
        name = text.partition("=")[0].strip()
        if name in seen:
            raise ParameterError(f"--set {name} is given twice ({seen[name]} and {text})")
        seen[name] = text


def parse_assignments(texts: list[str], model: str | None = None,
                      also: str = "") -> dict[str, float]:
    """Several ``--set NAME=VALUE`` (no name twice) as a dict (``model``, ``also``: as
    for parse_assignment)."""
    check_no_repeats(texts)
    return dict(parse_assignment(t, model, also) for t in texts)


def parse_number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ParameterError(f"{what}: {text.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise ParameterError(f"{what}: {text.strip()!r} is not a finite number")
    return v


def parse_list(text: str, what: str) -> list[float]:
    """A comma-separated list ``0.1,0.2`` or an inclusive range ``START:STOP:N``."""
    text = text.strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ParameterError(f"{what}: malformed range {text!r}: expected START:STOP:N")
        start, stop = (parse_number(p, what) for p in parts[:2])
        try:
            n = int(parts[2])
        except ValueError:
            raise ParameterError(f"{what}: N in {text!r} must be an integer") from None
        if n < 1:
            raise ParameterError(f"{what}: N in {text!r} must be at least 1")
        if n == 1:
            return [start]
        return [start + (stop - start) * i / (n - 1) for i in range(n)]
    items = [p for p in text.split(",")]
    if not text or any(not p.strip() for p in items):
        raise ParameterError(f"{what}: malformed list {text!r}")
    return [parse_number(p, what) for p in items]
