"""The steady gait of rw8, the rigid eight-legged rimless wheel, in closed form.

docs/rw8.md derives every formula here; the tests hold both engines to them. The
wheel is one rigid body of mass M = 4 m and central inertia I = 4 m a^2 with eight
spokes of length L, 2 alpha = pi/4 apart, on a slope phi. Its inertia about a foot is
J = I + M L^2. Each step is an inverted-pendulum swing about one foot, from the spoke
at -alpha to the normal of the floor to +alpha, then an impact on the next foot:

* impact (angular momentum about the new foot, the rear foot taking no impulse):
  omega+ = eta omega-, eta = (I + M L^2 cos 2 alpha) / J;
* swing (energy): omega-^2 = omega+^2 + (4 M g L / J) sin alpha sin phi;
* fixed point: omega-^2 = 4 M g L sin alpha sin phi / (J (1 - eta^2));
* step period T = integral over the swing of d psi / omega(psi), by Gauss-Legendre;
* step length S = 2 L sin alpha; Floquet multiplier eta^2 of the map on omega+;
* lowest slope: the hub must pass over the foot, (1/2) J omega+^2 > M g L (1 -
  cos(alpha - phi)), i.e. (2 beta + 1) sin alpha sin phi + cos alpha cos phi > 1 with
  beta = eta^2 / (1 - eta^2), phi_min = delta - acos(1 / R).

Angles are clockwise positive, x down the slope, as everywhere in the package.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .params import Params

#: Half the angle between neighbouring spokes [rad].
ALPHA = math.pi / 8
#: Gauss-Legendre nodes of the step-period quadrature (the integrand is smooth and
#: positive on a walking gait: 64 nodes reach round-off).
QUADRATURE_NODES = 64


@dataclass(frozen=True)
class RimlessGait:
    """rw8's fixed point at one slope (SI units)."""

    slope: float
    eta: float                 # omega+ / omega- at an impact [-]
    omega_minus: float         # rotation rate just before an impact [rad/s]
    omega_plus: float          # ... just after [rad/s]
    step_period: float         # T [s]
    step_length: float         # S [m]
    speed: float               # S / T [m/s]
    floquet: float             # multiplier of the map on omega+, eta^2 [-]
    energy_loss_fraction: float  # kinetic energy lost per impact, 1 - eta^2 [-]
    impulse: float             # impulse of the floor on the wheel at an impact [N s]
    min_slope: float           # lowest slope with a gait [rad]

    def to_json(self) -> dict:
        return asdict(self)


def _masses(p: Params) -> tuple[float, float, float]:
    """(M, I, J): mass, central inertia and inertia about a foot."""
    M, I = 4 * p.m, 4 * p.inertia
    return M, I, I + M * p.L ** 2


def eta(p: Params) -> float:
    """Ratio of the rotation rates after and before an impact."""
    M, I, J = _masses(p)
    return (I + M * p.L ** 2 * math.cos(2 * ALPHA)) / J


def min_slope(p: Params) -> float:
    """The lowest slope on which the fixed point carries the hub over the foot [rad]."""
    e2 = eta(p) ** 2
    beta = e2 / (1 - e2)
    a = (2 * beta + 1) * math.sin(ALPHA)
    b = math.cos(ALPHA)
    return math.atan2(a, b) - math.acos(1 / math.hypot(a, b))


def omega_squared(p: Params, psi, omega_plus: float):
    """omega^2 over the swing at spoke angle psi from the floor's normal (energy)."""
    M, _, J = _masses(p)
    return omega_plus ** 2 + 2 * M * p.g * p.L / J * (
        math.cos(p.slope - ALPHA) - np.cos(np.asarray(psi) + p.slope))


def fixed_point(p: Params) -> RimlessGait:
    """rw8's steady gait at p.slope; ValueError below the lowest slope."""
    phi_min = min_slope(p)
    if not p.slope > phi_min:
        raise ValueError(f"rw8 has no gait at slope {p.slope:g} rad: the lowest is "
                         f"{phi_min:.6g} rad")
    M, _, J = _masses(p)
    e = eta(p)
    w_minus = math.sqrt(4 * M * p.g * p.L * math.sin(ALPHA) * math.sin(p.slope)
                        / (J * (1 - e * e)))
    w_plus = e * w_minus
    x, w = np.polynomial.legendre.leggauss(QUADRATURE_NODES)
    psi = ALPHA * x               # [-alpha, alpha]
    T = float(np.sum(ALPHA * w / np.sqrt(omega_squared(p, psi, w_plus))))
    S = 2 * p.L * math.sin(ALPHA)
    # the centre's velocity turns by 2 alpha and shrinks: impulse = M |v+ - v-|
    v_minus, v_plus = w_minus * p.L, w_plus * p.L
    impulse = M * math.sqrt(v_minus ** 2 + v_plus ** 2
                            - 2 * v_minus * v_plus * math.cos(2 * ALPHA))
    return RimlessGait(slope=p.slope, eta=e, omega_minus=w_minus, omega_plus=w_plus,
                       step_period=T, step_length=S, speed=S / T, floquet=e * e,
                       energy_loss_fraction=1 - e * e, impulse=impulse,
                       min_slope=phi_min)
