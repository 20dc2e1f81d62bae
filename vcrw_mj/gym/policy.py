"""The paper's controller as a policy of ``vcrw/VCRW3-v0``: observation in, action out.

``PaperPolicy`` rebuilds the walker's state from the observation (x1 = 0: the floor is
the same everywhere; env.state_map) in its own MjData of the environment's model, and asks the
engine's controller (vcrw_mj.engine.control.PaperControl, the paper's input-output
linearisation) for the torque, returned as the action u / u_max. Between calls the
environment holds that torque for its frame_skip MuJoCo steps.
"""
from __future__ import annotations

import mujoco
import numpy as np

from vcrw_mj.engine.control import PaperControl

from .env import state_map


class PaperPolicy:
    """``action = policy(observation)``; call ``reset()`` when a new episode starts."""

    def __init__(self, env):
        e = env.unwrapped
        self.model, self.dt, self.u_max = e.model, e.dt, e.u_max
        self.data = mujoco.MjData(self.model)
        self._nq, self._qpos, self._qvel = self.model.nq, self.data.qpos, self.data.qvel
        self.control = PaperControl(self.model, e.params)
        self._map, self._offset = state_map(self.model)
        self.reset()

    def reset(self) -> None:
        self._t = 0.0
        self.control.reset()

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        m, d, nq = self.model, self.data, self._nq
        x = self._map @ np.asarray(observation, dtype=float) + self._offset
        self._qpos[:], self._qvel[:] = x[:nq], x[nq:]
        d.time = self._t
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        u = self.control.torque(d)
        self._t += self.dt
        return np.array([min(max(u / self.u_max, -1.0), 1.0)], dtype=np.float32)
