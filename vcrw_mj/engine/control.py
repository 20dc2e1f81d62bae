"""VCRW3's controller for plain MuJoCo: state in, torque out, or MuJoCo's own control
callback.

``PaperControl`` wraps the engine's controller (vcrw_mj.engine.vcrw3.Controller, the
paper's input-output linearisation on the contact phase it senses) behind one call,
``torque(d)``:
the MjData's positions and velocities in (their stages computed, as after mj_step1),
the upper-body torque u [N m] out, also written to ``d.ctrl``. The law itself stays in
vcrw3.py, so the walk of ``vcrw simulate vcrw3 --engine mujoco`` and a plain
``mj_step`` loop under ``install`` are the same computation (tests/test_model_files.py
checks that they agree).

``install(m)`` makes it MuJoCo's control callback (mujoco.set_mjcb_control), so that
any loop of ``mj_step`` on that model, MuJoCo's viewer included, walks::

    m = mujoco.MjModel.from_xml_path("models/vcrw3.xml")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("start").id)
    control.install(m)
    mujoco.viewer.launch(m, d)

MuJoCo has one control callback per process: ``install`` replaces any other, and the
callback leaves every other model's ctrl alone.
"""
from __future__ import annotations

import mujoco

from reference_solver.params import Params, make_params
from reference_solver.vcrw3 import DEFAULT_READING

from .names import Layout, TORSO_HINGE
from .vcrw3 import MODEL, Controller


class PaperControl:
    """The paper's upper-body law on one compiled VCRW3 model.

    p supplies KP, KD and theta5d (default: VCRW3's default preset, the values the
    model file holds); liftoff the phase reading of the controller (vcrw3.Controller),
    as in the engine's walk."""

    def __init__(self, m: mujoco.MjModel, p: Params | None = None,
                 liftoff: str = DEFAULT_READING):
        self.m = m
        self.p = make_params(MODEL) if p is None else p
        self.layout = Layout.of(MODEL, m)
        self.liftoff = liftoff
        self._busy = False
        self.reset()

    def reset(self) -> None:
        """Forget the last torque and contact phase (a new walk from a new state)."""
        self._law = Controller(self.m, self.layout, self.p, self.liftoff)
        self._last_time = -1.0

    def torque(self, d: mujoco.MjData) -> float:
        """u [N m] for the state in d (position and velocity stages done); written to
        d.ctrl. A clock that went back (a reset) starts the law afresh."""
        if d.time < self._last_time:
            self.reset()
        self._last_time = d.time
        self._busy = True        # MuJoCo calls back from inside its own forward passes
        try:
            return self._law.torque(d)
        finally:
            self._busy = False

    def theta5(self, d: mujoco.MjData) -> tuple[float, float]:
        """(theta5 [rad], theta5' [rad/s]): the upper body's angle from the floor normal."""
        return self._law.theta5(d)

    def callback(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        """MuJoCo's control callback: acts on this model only, once per forward pass."""
        if m is self.m and not self._busy:
            self.torque(d)


def install(m: mujoco.MjModel, p: Params | None = None) -> PaperControl:
    """Make the paper's controller MuJoCo's control callback for model m; returns it."""
    if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, TORSO_HINGE) < 0:
        raise ValueError("the model has no upper-body hinge: it is not VCRW3")
    ctl = PaperControl(m, p)
    mujoco.set_mjcb_control(ctl.callback)
    return ctl


def uninstall() -> None:
    """Remove MuJoCo's control callback."""
    mujoco.set_mjcb_control(None)
