"""Uneven ground in MuJoCo: the terrain profile as the floor's height field.

The floor geom of a walker (names.FLOOR) becomes a height field sampled from the
``reference_solver.terrain.Profile`` that the exact solver reads, every ``hfield_dx``
(a contact setting, vcrw_mj.engine.contact: 2 mm by default) along x over the
profile's extent, with two identical rows across (the walker is
planar). MuJoCo draws straight lines between the samples: a piecewise-linear floor,
within dx^2 / 8 max|h''| of the smooth profile (0.5 um for sigma = 5 mm, corr = 0.1 m
at the default 2 mm) and with slopes within dx / 2 max|h''|. The field is lowered by
the foot radius, so that a tip touches where the profile is, as on the flat floor.
Flat ground keeps the plane of models/scene.xml.

Two findings on MuJoCo 4.1 with the micrometre foot spheres (measured along walks on
rough ground, contact normals against the profile's):

* its native convex collision (nativeccd) places contacts of a 5 um sphere on a height
  field far off (normals tilted by tens of degrees, feet sinking through the field):
  terrain models use libccd's MPR instead (``USE_LIBCCD``), whose normals match the
  profile's to the interpolation error above (median 5e-4 rad);
* MuJoCo cuts the field into triangular prisms; a foot that rests within a few
  micrometres of a prism's side (a sample line, or the diagonal that splits a cell)
  also touches the neighbouring prism through that side, a contact with a nearly
  horizontal normal. On three walks of 5 s at 2 mm spacing that was 0.5 %, 0.7 % and
  5 % of the contact samples (a foot that lands in such a spot keeps it for its whole
  stance); the field's spacing, which sets how many such spots there are, is measured
  against the walk in docs/robustness.md.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from reference_solver.errors import InputError
from reference_solver.terrain import Profile

from . import names

#: Half width of the field across the walker (y) [m]; the walker is planar.
HFIELD_HALF_WIDTH = 0.05
#: Depth of the field's prisms below its lowest point [m]. Deep prisms keep MPR's
#: search direction near the vertical, so a foot meets their top faces.
HFIELD_BASE = 10.0
#: Name of the height field asset.
HFIELD_NAME = "terrain"
#: Collide the feet with the field through libccd's MPR, not MuJoCo's nativeccd.
USE_LIBCCD = True
#: The most samples a field may hold (MuJoCo keeps them as float32 in every model).
MAX_SAMPLES = 5_000_000


def grid(profile: Profile, dx: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample positions and heights of the field: every dx at odd multiples of dx / 2
    inside the profile's extent [m]. The default start's foot (x = 0) is then mid-cell,
    away from the prisms' sides."""
    lo, hi = profile.extent
    return window(profile, dx, math.ceil(lo / dx - 0.5), math.floor(hi / dx - 0.5))


def window(profile: Profile, dx: float, i0: int, i1: int) -> tuple[np.ndarray, np.ndarray]:
    """Samples i0..i1 of the field's grid (positions (i + 1/2) dx) and their heights."""
    n = i1 - i0 + 1
    if n > MAX_SAMPLES:
        raise InputError(f"the terrain's height field would hold {n} samples "
                         f"({n * dx:.4g} m at {dx:g} m), more than {MAX_SAMPLES}: "
                         "ask for a shorter walk or a coarser field")
    if n < 2:
        raise InputError(f"the terrain {profile.spec} is shorter than two height-field "
                         f"samples at {dx:g} m")
    x = (np.arange(i0, i1 + 1) + 0.5) * dx
    return x, profile.height(x)


def _elevation(z: np.ndarray) -> tuple[np.ndarray, float, float]:
    """MuJoCo's form of heights z: data in [0, 1], the range and the lowest height."""
    z0, z1 = float(z.min()), float(z.max())
    if z1 > z0:
        return (z - z0) / (z1 - z0), z1 - z0, z0
    return np.zeros_like(z), 1e-9, z0     # level: MuJoCo needs a positive range


def apply(spec: mujoco.MjSpec, profile: Profile, contact) -> None:
    """Make the spec's floor a height field of ``profile`` (nothing for flat ground),
    with the foot radius and spacing of the ``contact`` settings."""
    if profile.flat:
        return
    x, z = grid(profile, contact.hfield_dx)
    data, span, z0 = _elevation(z)
    spec.add_hfield(name=HFIELD_NAME, nrow=2, ncol=len(x),
                    size=[0.5 * (x[-1] - x[0]), HFIELD_HALF_WIDTH, span, HFIELD_BASE],
                    userdata=np.concatenate([data, data]).tolist())
    floor = spec.geom(names.FLOOR)
    floor.type = mujoco.mjtGeom.mjGEOM_HFIELD
    floor.hfieldname = HFIELD_NAME
    floor.pos = [0.5 * (x[0] + x[-1]), 0.0, z0 - contact.foot_radius]
    if USE_LIBCCD:
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_NATIVECCD


def move(m: mujoco.MjModel, profile: Profile, contact, centre: float) -> None:
    """Sample the compiled model's field afresh about x = ``centre`` (same number of
    samples): for drawing a long profile through a window that follows the walker
    (the renderer uploads the new data)."""
    n = int(m.hfield_ncol[0])
    dx = contact.hfield_dx
    i0 = int(round(centre / dx)) - n // 2
    x, z = window(profile, dx, i0, i0 + n - 1)
    data, span, z0 = _elevation(z)
    m.hfield_data[:] = np.concatenate([data, data])
    m.hfield_size[0][2] = span
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, names.FLOOR)
    m.geom_pos[floor] = (0.5 * (x[0] + x[-1]), 0.0, z0 - contact.foot_radius)


