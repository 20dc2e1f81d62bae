"""Names of the MJCF elements that code refers to, and accessors that use them.

Code asks ``layout.foot_force(d, "2A")``, never ``d.sensordata[17]``. The names follow
the spokes and springs of reference_solver.geometry (ring order 1A 2A 3A 4A 1B 2B 3B 4B).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np

from reference_solver.geometry import SPOKES, SPRING_NAMES

MODEL_DIR = Path(__file__).resolve().parents[2] / "models"

#: Bodies: one per limb (limb 3 / limb 4 are children of limb 1 / limb 2; in tw4 all four
#: are free), VCRW3's torso, rw8's one rigid wheel that carries all four limbs.
LIMB_BODIES = ("limb1", "limb2", "limb3", "limb4")
TORSO_BODY = "torso"
WHEEL_BODY = "wheel"
#: Planar root joints (slide x, slide z, hinge y) of limbs 1..4: the two frames' roots
#: are limb 1 and limb 2 (rw8's wheel: limb 1 alone; tw4: all four limbs).
ROOT_JOINTS = tuple((f"x{i}", f"z{i}", f"th{i}") for i in range(1, 5))
#: The bodies on ROOT_JOINTS, in that order, of each model (the frames' roots).
ROOT_BODIES = {"vcrw1": LIMB_BODIES[:2], "vcrw2": LIMB_BODIES[:2], "vcrw3": LIMB_BODIES[:2],
               "rw8": (WHEEL_BODY,), "tw4": LIMB_BODIES}
#: VCRW2/VCRW3 hinges of limbs 3 and 4 at their frame centres; VCRW3's upper-body hinge.
LIMB_HINGES = ("th3", "th4")
TORSO_HINGE = "th5"
#: VCRW3's motor on the upper-body hinge.
HIP_MOTOR = "hip"
FLOOR = "floor"
CAMERA = "track"
#: The keyframe every walker file holds: the default start (docs/model.md).
START_KEY = "start"
BAR_GEOMS = tuple(f"bar{i}" for i in range(1, 5))
TORSO_GEOM = "torso"


def foot_geom(spoke: str) -> str:
    """The colliding sphere at a tip."""
    return f"foot_{spoke}"


def tip_geom(spoke: str) -> str:
    """The visible (non-colliding) ball at a tip."""
    return f"tip_{spoke}"


def foot_site(spoke: str) -> str:
    return f"foot_{spoke}"


def attach_site(spoke: str) -> str:
    """Where the springs attach, at distance b from the limb centre."""
    return f"att_{spoke}"


def spring_tendon(spring: str) -> str:
    return f"spring_{spring}"


def contact_sensor(spoke: str) -> str:
    """Contact sensor of a foot against the floor: found flag, net force (3)."""
    return f"contact_{spoke}"


def tip_sensor(spoke: str) -> str:
    """World position of a tip (framepos of its foot site)."""
    return f"tip_{spoke}"


def length_sensor(spring: str) -> str:
    return f"length_{spring}"


def rate_sensor(spring: str) -> str:
    return f"rate_{spring}"


def _id(m: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(m, obj, name)
    if i < 0:
        raise KeyError(f"the model has no {obj.name[6:].lower()} named {name!r}")
    return i


@dataclass(frozen=True)
class Layout:
    """Addresses of the named elements in one compiled model (the same for every model
    compiled from the same file, so one Layout serves a batch)."""

    model: str
    qpos: dict[str, int]          # joint name -> qpos address
    qvel: dict[str, int]          # joint name -> qvel address
    contact: np.ndarray           # (8,) sensordata address of each foot's sensor, ring order
    tip: np.ndarray               # (8,) sensordata address of each tip's position
    length: np.ndarray            # (8,) sensordata address of each spring's length
    rate: np.ndarray              # (8,) sensordata address of each spring's rate
    tendon: np.ndarray            # (8,) tendon ids, geometry.SPRINGS order
    foot: np.ndarray              # (8,) foot geom ids, ring order
    limb_body: np.ndarray         # (4,) body ids of limbs 1..4 (rw8: the wheel, four times)
    torso_body: int = -1
    motor: int = -1

    @classmethod
    def of(cls, model: str, m: mujoco.MjModel) -> "Layout":
        J, S, T, G, B = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_SENSOR,
                         mujoco.mjtObj.mjOBJ_TENDON, mujoco.mjtObj.mjOBJ_GEOM,
                         mujoco.mjtObj.mjOBJ_BODY)
        joints = [j for r in ROOT_JOINTS[:len(ROOT_BODIES[model])] for j in r]
        if model in ("vcrw2", "vcrw3"):
            joints += list(LIMB_HINGES)
        if model == "vcrw3":
            joints.append(TORSO_HINGE)
        jid = {j: _id(m, J, j) for j in joints}
        sadr = lambda name: int(m.sensor_adr[_id(m, S, name)])  # noqa: E731
        return cls(
            model=model,
            qpos={j: int(m.jnt_qposadr[i]) for j, i in jid.items()},
            qvel={j: int(m.jnt_dofadr[i]) for j, i in jid.items()},
            contact=np.array([sadr(contact_sensor(s)) for s in SPOKES]),
            tip=np.array([sadr(tip_sensor(s)) for s in SPOKES]),
            length=np.array([sadr(length_sensor(s)) for s in SPRING_NAMES]),
            rate=np.array([sadr(rate_sensor(s)) for s in SPRING_NAMES]),
            tendon=np.array([_id(m, T, spring_tendon(s)) for s in SPRING_NAMES]),
            foot=np.array([_id(m, G, foot_geom(s)) for s in SPOKES]),
            limb_body=np.array([_id(m, B, WHEEL_BODY if model == "rw8" else b)
                                for b in LIMB_BODIES]),
            torso_body=_id(m, B, TORSO_BODY) if model == "vcrw3" else -1,
            motor=_id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, HIP_MOTOR) if model == "vcrw3" else -1,
        )

    # -- accessors on sensordata (work on one sample (nsens,) or many (..., nsens)) ----
    # (8, 2) sensordata addresses of each foot's force and tip (x, z): one gather per
    # accessor, and what rollout.Block's compiled unpacking of a block reads
    @cached_property
    def force_at(self) -> np.ndarray:
        return np.column_stack([self.contact + 1, self.contact + 3])

    @cached_property
    def tip_at(self) -> np.ndarray:
        return np.column_stack([self.tip, self.tip + 2])

    def foot_forces(self, sensordata: np.ndarray) -> np.ndarray:
        """Floor force on every foot, (..., 8, 2): tangential (along x), normal (z).

        The contact sensor (geom1 = foot, geom2 = floor, netforce) reports the force in
        world coordinates with the foot-on-floor sign; the floor's force on the foot is
        its negative. The world frame is the slope frame, so x / z are along / normal.
        """
        return -sensordata[..., self.force_at]

    def foot_force(self, d: mujoco.MjData, spoke: str) -> np.ndarray:
        """(tangential, normal) floor force on one foot [N]."""
        return self.foot_forces(d.sensordata)[SPOKES.index(spoke)]

    def tips(self, sensordata: np.ndarray) -> np.ndarray:
        """(..., 8, 2) tip positions (x along, z normal to the slope) in ring order."""
        return sensordata[..., self.tip_at]

    def in_contact(self, sensordata: np.ndarray) -> np.ndarray:
        """(..., 8) bool: MuJoCo found a contact for each foot."""
        return sensordata[..., self.contact] > 0

    def spring_lengths(self, sensordata: np.ndarray) -> np.ndarray:
        return sensordata[..., self.length]

    def spring_rates(self, sensordata: np.ndarray) -> np.ndarray:
        return sensordata[..., self.rate]
