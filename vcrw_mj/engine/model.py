"""Compiled MuJoCo models of the walkers, with Params applied, and the state mapping.

The MJCF files in models/ hold the layout; ``build`` loads one as an MjSpec and writes
every physical value from Params and every contact value from ContactSettings before
compiling, so no number needs editing in XML; ``build(..., physics=True)`` leaves
out what only draws (``physics_only``), for the engine to step. ``qpos_from_paper`` and
``paper_from_state`` map between MuJoCo's joints and the paper's coordinates
q = [x1 z1 th1 ... x4 z4 th4] (+ x5 z5 th5 for VCRW3): renderers set qpos from logged
paper coordinates, so the two are exact inverses.

Joint conventions (models/vcrw1.xml): frame roots are planar (slide x, slide z, hinge
y); a hinge angle about +y is the paper's clockwise theta. The frames' bodies stand in
the nominal shape at qpos0 (centres at height L, limb 2 turned by -pi/4) and their
joints' refs equal that pose, so the root joints read the paper's x, z and theta
themselves. Limbs 3 and 4 are child bodies turned by -pi/2, so in VCRW2 their hinge
reads theta3 - theta1 + pi/2 (zero in the nominal shape). VCRW3's upper-body hinge, at
frame 1's centre in an unturned child body, reads theta5 - theta1. rw8 is one body on
limb 1's root joints (the other limbs at their nominal offsets); tw4's four limbs each
have their own planar root, so its joints are the paper's twelve coordinates as they are.
"""
from __future__ import annotations

import logging
import math
import os
from pathlib import Path

import mujoco
import numpy as np

from reference_solver.errors import InputError
from reference_solver.geometry import (NOMINAL_OFFSETS, SPOKES, SPRING_NAMES,
                                       coordinate_count, default_start, feet, spoke_limb,
                                       spoke_sign)
from reference_solver.params import ParameterError, Params, check_model
from reference_solver.terrain import FLAT, Profile, lift_onto

from . import heightfield, names
from .contact import DEFAULT, ContactSettings

#: MuJoCo's warning texts go to this logger (level INFO, silent unless configured)
#: instead of stderr and a MUJOCO_LOG.TXT in the user's folder: the engine reads
#: MuJoCo's warning counters itself and reports them as ``numerical`` failures.
MUJOCO_LOG = logging.getLogger("vcrw_mj.mujoco")
mujoco.set_mju_user_warning(lambda text: MUJOCO_LOG.info("MuJoCo: %s", text))

#: Angle of limb 3 (4) relative to limb 1 (2) in the nominal shape, built into the
#: child bodies' orientation (models/*.xml, euler="0 -90 0").
CHILD_OFFSET = -math.pi / 2
#: qpos address of frame 2's root (x2): VCRW3's torso hinge (qpos 4) sits in limb 1's
#: subtree, so it comes before frame 2 (models/vcrw3.xml).
_FRAME2_QPOS = {"vcrw1": 3, "vcrw2": 4, "vcrw3": 5}


#: Models whose joints carry a subset of the paper's coordinates as they are: rw8's
#: wheel (limb 1's x, z, theta; the other limbs follow) and tw4's four free limbs.
_PLAIN = {"rw8": [0, 1, 2], "tw4": list(range(12))}


#: Environment variable naming a folder of MJCF files (vcrw1.xml, ...) to use instead
#: of models/: a user's edited walkers, in every process a sweep starts too.
MODEL_DIR_ENV = "VCRW_MODEL_DIR"


class ModelFileError(InputError, ValueError):
    """An MJCF file that is missing, does not parse, or lacks the walker's elements
    (bad input: the CLI prints it as one line and exits 2)."""


def model_path(model: str) -> Path:
    folder = os.environ.get(MODEL_DIR_ENV) or names.MODEL_DIR
    return Path(folder) / f"{check_model(model)}.xml"


class _Elements:
    """Named lookups in a spec that fail with the file and the element's name, not
    with an AttributeError on None further down."""

    def __init__(self, s: mujoco.MjSpec, path: Path):
        self._s, self._path = s, path

    def __getattr__(self, kind: str):
        def find(name: str):
            element = getattr(self._s, kind)(name)
            if element is None:
                raise ModelFileError(f"{self._path} is not a VCRW walker: it has no "
                                     f"{kind} named {name!r}")
            return element
        return find


def load_spec(model: str) -> tuple[mujoco.MjSpec, Path]:
    """The model's MJCF as an MjSpec (from models/ or $VCRW_MODEL_DIR) and its path."""
    path = model_path(model)
    if not path.is_file():
        raise ModelFileError(f"MJCF file {path} does not exist")
    try:
        return mujoco.MjSpec.from_file(str(path)), path
    except ValueError as e:
        raise ModelFileError(f"MJCF file {path} does not parse: "
                             f"{' '.join(str(e).split())}") from None


def spec(model: str, p: Params, contact: ContactSettings | None = None,
         terrain: Profile = FLAT) -> mujoco.MjSpec:
    """The model's MjSpec with every parameter written in, not yet compiled; on uneven
    ground (``terrain``) the floor is its height field (vcrw_mj.engine.heightfield)."""
    c = DEFAULT if contact is None else contact
    raw, path = load_spec(model)
    s = _Elements(raw, path)
    c.apply_options(raw.option)
    raw.option.gravity = [p.g * math.sin(p.slope), 0.0, -p.g * math.cos(p.slope)]
    _masses(model, s, p)
    _stand(s, model, p)
    for i, body in enumerate(names.LIMB_BODIES):
        s.geom(names.BAR_GEOMS[i]).fromto = [*_local(model, i, -p.L), *_local(model, i, p.L)]
    for k, spoke in enumerate(SPOKES):
        i, r = spoke_limb(k), spoke_sign(k)
        foot = s.geom(names.foot_geom(spoke))
        foot.pos = _local(model, i, r * p.L)
        foot.size = [c.foot_radius, 0, 0]
        _contact_values(foot, p, c)
        s.geom(names.tip_geom(spoke)).pos = _local(model, i, r * p.L)
        s.site(names.foot_site(spoke)).pos = _local(model, i, r * p.L)
        s.site(names.attach_site(spoke)).pos = _local(model, i, r * p.b)
    springs = model != "rw8"     # rw8's tendons stay inert (models/rw8.xml)
    for spring in SPRING_NAMES:
        t = s.tendon(names.spring_tendon(spring))
        t.stiffness = [p.k if springs else 0.0, 0, 0]
        t.damping = [p.c if springs else 0.0, 0, 0]
        t.springlength = [p.L0, p.L0]
    floor = s.geom(names.FLOOR)
    floor.pos = [0, 0, -c.foot_radius]   # a tip touches when it reaches z = 0
    _contact_values(floor, p, c)
    heightfield.apply(raw, terrain, c)
    if model == "vcrw3":
        _upper_body(s, p)
    _start_key(s, model, p, terrain)
    return raw


def _masses(model: str, s: "_Elements", p: Params) -> None:
    """Each limb body carries m and m a^2 about its centre; rw8's one wheel all four."""
    if model == "rw8":
        bodies, n = (names.WHEEL_BODY,), len(names.LIMB_BODIES)
    else:
        bodies, n = names.LIMB_BODIES, 1
    for body in bodies:
        b = s.body(body)
        b.mass = n * p.m
        b.inertia = [n * p.inertia] * 3   # only the y component acts in the plane
        b.ipos = [0.0, 0.0, 0.0]


def _local(model: str, limb: int, r: float) -> list[float]:
    """The point at signed distance r along limb ``limb``'s A direction, in the frame of
    the body carrying it: its own body's local -z axis, except in rw8's wheel, where limb
    i lies at its nominal offset from limb 1 (theta_i = theta1 - offset_i)."""
    if model != "rw8":
        return [0.0, 0.0, -r]
    o = NOMINAL_OFFSETS[limb]
    return [r * math.sin(o), 0.0, -r * math.cos(o)]


def _stand(s: _Elements, model: str, p: Params) -> None:
    """Place the frames so that qpos0 is the nominal shape standing on foot 1A (centres
    at height L), with joint refs that keep qpos equal to the paper's x, z, theta."""
    for body, (_, z, _) in zip(names.ROOT_BODIES[model], names.ROOT_JOINTS):
        s.body(body).pos = [0.0, 0.0, p.L]
        s.joint(z).ref = p.L


def _start_key(s: _Elements, model: str, p: Params, terrain: Profile = FLAT) -> None:
    """Keyframe ``start``: the default start (default_start) for these parameters,
    standing on the ground."""
    q, qd = default_start(model, p)
    q = lift_onto(terrain, q, feet(q, p))
    key = s.key(names.START_KEY)
    key.qpos = list(qpos_from_paper(model, q))
    key.qvel = list(qvel_from_paper(model, qd))


def _contact_values(geom, p: Params, c: ContactSettings) -> None:
    """Same values on both sides of the contact, so MuJoCo's mixing rules do not matter
    (and the feet's priority, models/*.xml, makes the feet's the contact's anyway)."""
    geom.friction = [p.mu, 0, 0]
    geom.solref = list(c.solref)
    geom.solimp = list(c.solimp)


def _upper_body(s: _Elements, p: Params) -> None:
    torso = s.body(names.TORSO_BODY)
    torso.mass = p.m5
    torso.inertia = [p.I5] * 3
    torso.ipos = [0.0, 0.0, p.d5]
    s.geom(names.TORSO_GEOM).fromto = [0, 0, 0, 0, 0, p.L5]


def build(model: str, p: Params, contact: ContactSettings | None = None,
          terrain: Profile = FLAT, *, physics: bool = False) -> mujoco.MjModel:
    """The compiled model of ``model`` with parameters ``p``, contact settings and
    ground. Values MuJoCo refuses (e.g. an inertia m a^2 below its mjMINVAL) are bad
    input. ``physics``: without what only draws (``physics_only``), the model the
    engine steps; the full model is for drawing and for users' own MuJoCo code."""
    s = spec(model, p, contact, terrain)
    if physics:
        physics_only(s)
    try:
        return s.compile()
    except ValueError as e:
        raise ParameterError(f"MuJoCo cannot build {model} with these parameters: "
                             f"{' '.join(str(e).split())}") from None


def physics_only(s: mujoco.MjSpec) -> mujoco.MjSpec:
    """Remove from ``s`` what only draws, so that a step does not place it and a copy
    of the model does not carry it: the geoms that collide with nothing and no other
    element names (each limb's bar, the tip balls, VCRW3's torso; the bodies' inertials
    are explicit), materials and textures (MuJoCo's ``discard_visual``; the sky's and
    the floor's textures are 5.5 MB, copied into every rung of a stepper's ladder),
    lights, cameras no sensor reads, and sites that nothing computes with (VCRW3's
    ``torso_com``). The steps are the same to the last bit
    (tests/test_physics_model.py). Besides the ids of the geoms and sites that stay,
    the compiled model differs in ``stat`` and ``dof_length``, which MuJoCo takes from
    the geoms' sizes and reads only to place the viewer's camera and to let bodies
    sleep (not enabled here)."""
    s.discard_visual()
    cameras, sites = _sensed(s, mujoco.mjtObj.mjOBJ_CAMERA), _used_sites(s)
    for element in [*s.lights, *(c for c in s.cameras if c.name not in cameras),
                    *(x for x in s.sites if x.name not in sites)]:
        s.delete(element)
    return s


def _sensed(s: mujoco.MjSpec, kind: mujoco.mjtObj) -> set[str]:
    """Names of the elements of ``kind`` that a sensor reads or measures from."""
    return ({x.objname for x in s.sensors if x.objtype == kind}
            | {x.refname for x in s.sensors if x.reftype == kind})


def _used_sites(s: mujoco.MjSpec) -> set[str]:
    """Names of the sites that sensors, tendon paths, actuators or equality
    constraints name: the sites whose positions enter the dynamics or the sensors."""
    used = _sensed(s, mujoco.mjtObj.mjOBJ_SITE)
    for t in s.tendons:
        for w in t.path:
            if w.type == mujoco.mjtWrap.mjWRAP_SITE:
                used.add(w.target.name)
            if w.sidesite is not None:
                used.add(w.sidesite.name)
    for a in s.actuators:
        if a.trntype in (mujoco.mjtTrn.mjTRN_SITE, mujoco.mjtTrn.mjTRN_SLIDERCRANK):
            used.add(a.target)
        used |= {a.refsite, a.slidersite}
    for e in s.equalities:
        if e.objtype == mujoco.mjtObj.mjOBJ_SITE:
            used |= {e.name1, e.name2}
    return used - {""}      # an actuator's unset refsite, not a site


# -- the paper's coordinates <-> MuJoCo's state ---------------------------------------
def _checked(model: str, q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    n = coordinate_count(check_model(model))
    if q.shape[-1] != n:
        raise ValueError(f"{model} has {n} paper coordinates, got an array of shape {q.shape}")
    return q


def qpos_from_paper(model: str, q: np.ndarray) -> np.ndarray:
    """MuJoCo qpos (joint order of the model) from paper coordinates, (..., nq_paper).

    Works on one state or a batch. Coordinates the joints do not carry (x3 = x1, z3 = z1,
    and for VCRW1 theta3 = theta1 - pi/2, ...; VCRW3's x5, z5) are implied by the rest
    and are not read: the caller's q must satisfy the model's constraints.
    """
    q = _checked(model, q)
    if model in _PLAIN:
        return q[..., _PLAIN[model]]
    cols = [q[..., 0], q[..., 1], q[..., 2]]
    if model != "vcrw1":
        cols.append(q[..., 8] - q[..., 2] - CHILD_OFFSET)
    if model == "vcrw3":   # the torso is in limb 1's subtree: its hinge precedes frame 2
        cols.append(q[..., 14] - q[..., 2])
    cols += [q[..., 3], q[..., 4], q[..., 5]]
    if model != "vcrw1":
        cols.append(q[..., 11] - q[..., 5] - CHILD_OFFSET)
    return np.stack(cols, axis=-1)


def qvel_from_paper(model: str, qd: np.ndarray) -> np.ndarray:
    """MuJoCo qvel from paper velocities (same layout as qpos: all joints are 1-dof)."""
    qd = _checked(model, qd)
    if model in _PLAIN:
        return qd[..., _PLAIN[model]]
    cols = [qd[..., 0], qd[..., 1], qd[..., 2]]
    if model != "vcrw1":
        cols.append(qd[..., 8] - qd[..., 2])
    if model == "vcrw3":
        cols.append(qd[..., 14] - qd[..., 2])
    cols += [qd[..., 3], qd[..., 4], qd[..., 5]]
    if model != "vcrw1":
        cols.append(qd[..., 11] - qd[..., 5])
    return np.stack(cols, axis=-1)


def paper_from_qpos(model: str, qpos: np.ndarray, d5: float = 0.0) -> np.ndarray:
    """Paper coordinates from qpos, (..., nq). d5 places VCRW3's upper-body centre."""
    check_model(model)
    qpos = np.asarray(qpos, dtype=float)
    if model == "tw4":
        return qpos.copy()
    x1, z1, th1 = qpos[..., 0], qpos[..., 1], qpos[..., 2]
    if model == "rw8":
        return np.stack([c for o in NOMINAL_OFFSETS for c in (x1, z1, th1 - o)], axis=-1)
    f2 = _FRAME2_QPOS[model]
    x2, z2, th2 = qpos[..., f2], qpos[..., f2 + 1], qpos[..., f2 + 2]
    if model == "vcrw1":
        th3, th4 = th1 + CHILD_OFFSET, th2 + CHILD_OFFSET
    else:
        th3 = th1 + qpos[..., 3] + CHILD_OFFSET
        th4 = th2 + qpos[..., f2 + 3] + CHILD_OFFSET
    cols = [x1, z1, th1, x2, z2, th2, x1, z1, th3, x2, z2, th4]
    if model == "vcrw3":
        th5 = th1 + qpos[..., 4]
        cols += [x1 + d5 * np.sin(th5), z1 + d5 * np.cos(th5), th5]
    return np.stack(cols, axis=-1)


def paper_from_qvel(model: str, qpos: np.ndarray, qvel: np.ndarray, d5: float = 0.0) -> np.ndarray:
    """Paper velocities from qpos and qvel, (..., nv)."""
    check_model(model)
    qvel = np.asarray(qvel, dtype=float)
    if model == "tw4":
        return qvel.copy()
    if model == "rw8":
        return np.concatenate([qvel[..., :3]] * 4, axis=-1)
    f2 = _FRAME2_QPOS[model]
    x1, z1, w1 = qvel[..., 0], qvel[..., 1], qvel[..., 2]
    x2, z2, w2 = qvel[..., f2], qvel[..., f2 + 1], qvel[..., f2 + 2]
    if model == "vcrw1":
        w3, w4 = w1, w2
    else:
        w3, w4 = w1 + qvel[..., 3], w2 + qvel[..., f2 + 3]
    cols = [x1, z1, w1, x2, z2, w2, x1, z1, w3, x2, z2, w4]
    if model == "vcrw3":
        th5 = np.asarray(qpos, dtype=float)[..., 2] + np.asarray(qpos, dtype=float)[..., 4]
        w5 = w1 + qvel[..., 4]
        cols += [x1 + d5 * np.cos(th5) * w5, z1 - d5 * np.sin(th5) * w5, w5]
    return np.stack(cols, axis=-1)


def limb_rate_columns(model: str) -> tuple[np.ndarray, np.ndarray]:
    """(a, b), (4,) each: limb i's angular velocity [rad/s] is qvel[a[i]], plus
    qvel[b[i]] where b[i] >= 0 (limbs 3 and 4 of VCRW2/VCRW3: their frame's rate plus
    their hinge's); rollout.Block reads them off a block's samples."""
    check_model(model)
    none = [-1] * 4
    if model == "tw4":
        return np.array([2, 5, 8, 11]), np.array(none)
    if model == "rw8":
        return np.array([2] * 4), np.array(none)
    f2 = _FRAME2_QPOS[model]
    a = np.array([2, f2 + 2, 2, f2 + 2])
    if model == "vcrw1":
        return a, np.array(none)
    return a, np.array([-1, -1, 3, f2 + 3])


def paper_from_state(model: str, m: mujoco.MjModel, d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """(q, qd) in the paper's coordinates from a model and its data."""
    d5 = _torso_com_distance(model, m)
    return (paper_from_qpos(model, d.qpos, d5),
            paper_from_qvel(model, d.qpos, d.qvel, d5))


def set_paper_state(model: str, m: mujoco.MjModel, d: mujoco.MjData,
                    q: np.ndarray, qd: np.ndarray | None = None) -> None:
    """Write paper coordinates (and velocities) into d, then mj_forward."""
    d.qpos[:] = qpos_from_paper(model, q)
    d.qvel[:] = 0.0 if qd is None else qvel_from_paper(model, qd)
    mujoco.mj_forward(m, d)


def _torso_com_distance(model: str, m: mujoco.MjModel) -> float:
    if model != "vcrw3":
        return 0.0
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, names.TORSO_BODY)
    return float(m.body_ipos[b][2])
