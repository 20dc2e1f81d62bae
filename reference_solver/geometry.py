"""Geometry of the VCRW shared by both engines (docs/model.md, "Bodies" and "elements").

Generalised coordinates are the paper's q = [x1 z1 th1 ... x4 z4 th4] (plus th5 for
VCRW3's upper body, appended as q[12]). x points down the slope, z is normal to it,
angles are clockwise positive. Spokes are named in ring (stance) order.
"""
from __future__ import annotations

import math

import numpy as np

from .params import Params

#: Spokes (feet) in ring order; spoke k belongs to limb k % 4, end "A" for k < 4.
SPOKES = ("1A", "2A", "3A", "4A", "1B", "2B", "3B", "4B")
#: The eight spring-dampers: pairs of neighbouring spokes in the ring (an octagon).
SPRINGS = tuple((k, (k + 1) % 8) for k in range(8))
SPRING_NAMES = tuple(f"{SPOKES[i]}-{SPOKES[j]}" for i, j in SPRINGS)
#: Limbs pinned together at a common centre: frame 1 = limbs 1, 3; frame 2 = 2, 4.
FRAMES = ((0, 2), (1, 3))
#: Walkers whose limbs no pin holds together (each limb a free body): a foot out of
#: turn reaching the floor means their shape has collapsed (failure ``fold``).
FREE_LIMB_MODELS = ("tw4",)
#: Nominal angle offsets of the eight-spoke shape, theta_i = theta1 - offset_i.
NOMINAL_OFFSETS = (0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4)


def spoke_index(name: str) -> int:
    return SPOKES.index(name)


def spoke_limb(k: int) -> int:
    """Limb index 0..3 of spoke k."""
    return k % 4


def spoke_sign(k: int) -> float:
    """+1 for an A end (pointing along (-sin, -cos) theta), -1 for a B end."""
    return 1.0 if k < 4 else -1.0


def limb_axis(theta: np.ndarray | float) -> np.ndarray:
    """Unit vector from a limb's centre to its A end: (-sin theta, -cos theta)."""
    return np.stack([-np.sin(theta), -np.cos(theta)], axis=-1)


def point_on_spoke(q: np.ndarray, k: int, r: float) -> np.ndarray:
    """Position of the point at distance r from the centre along spoke k.

    q may be (nq,) or (N, nq); r = L gives the foot, r = b the spring attachment.
    """
    i = spoke_limb(k)
    g = q[..., 3 * i:3 * i + 2]
    return g + spoke_sign(k) * r * limb_axis(q[..., 3 * i + 2])


def feet(q: np.ndarray, p: Params) -> np.ndarray:
    """All eight foot positions, shape (..., 8, 2), in ring order."""
    return np.stack([point_on_spoke(q, k, p.L) for k in range(8)], axis=-2)


def attachments(q: np.ndarray, p: Params) -> np.ndarray:
    """All eight spring attachment points, shape (..., 8, 2), in ring order."""
    return np.stack([point_on_spoke(q, k, p.b) for k in range(8)], axis=-2)


def spring_lengths(q: np.ndarray, p: Params) -> np.ndarray:
    """Lengths of the eight elements, shape (..., 8), in SPRINGS order."""
    s = attachments(q, p)
    return np.stack([np.linalg.norm(s[..., i, :] - s[..., j, :], axis=-1)
                     for i, j in SPRINGS], axis=-1)


def nominal_side(p: Params) -> float:
    """Side of the regular octagon of attachments, 2 b sin(pi/8) [m]."""
    return 2 * p.b * math.sin(math.pi / 8)


def upper_body_axis(theta5: np.ndarray | float) -> np.ndarray:
    """Unit vector from VCRW3's hinge along its upper body: (sin th5, cos th5),
    theta5 clockwise from the upward normal of the floor."""
    return np.stack([np.sin(theta5), np.cos(theta5)], axis=-1)


def coordinate_count(model: str) -> int:
    """12 for VCRW1/2, rw8 and tw4 (four limbs, whatever holds them together), 15 for
    VCRW3 (upper body x5, z5, theta5 appended)."""
    return 15 if model == "vcrw3" else 12


def default_start(model: str, p: Params) -> tuple[np.ndarray, np.ndarray]:
    """The default initial state of docs/model.md in the paper's coordinates.

    The nominal eight-spoke shape stands on foot 1A at x = 0 with theta1 = p.theta1 and
    the whole walker rotates rigidly, clockwise, about that foot at omega0. VCRW3's
    upper body starts upright (theta5 = 0) at rest relative to limb 1.
    Returns (q, qd), of length coordinate_count(model).
    """
    n = coordinate_count(model)
    q, qd = np.zeros(n), np.zeros(n)
    centre = -p.L * limb_axis(p.theta1)          # foot 1A = centre + L axis = 0
    bodies = [(centre, p.theta1 - o) for o in NOMINAL_OFFSETS]
    if model == "vcrw3":
        bodies.append((centre + p.d5 * upper_body_axis(0.0), 0.0))
    w = p.omega0
    for i, (pos, th) in enumerate(bodies):
        # clockwise rotation about the foot at the origin: v = w (r_z, -r_x)
        q[3 * i:3 * i + 3] = (pos[0], pos[1], th)
        qd[3 * i:3 * i + 3] = (w * pos[1], -w * pos[0], w)
    return q, qd


def drop_start(model: str, p: Params, height: float, spin: float = 0.0):
    """The release state of the drop test: the nominal shape at theta1 = p.theta1 with
    its lowest foot (1A) ``height`` above the floor, still or spinning rigidly about
    its centre at ``spin`` [rad/s] (clockwise positive). Returns (q, qd)."""
    n = coordinate_count(model)
    q, qd = np.zeros(n), np.zeros(n)
    centre = np.array([0.0, height + p.L * math.cos(p.theta1)])
    for i, o in enumerate(NOMINAL_OFFSETS):
        q[3 * i:3 * i + 3] = (centre[0], centre[1], p.theta1 - o)
        qd[3 * i + 2] = spin
    return q, qd
