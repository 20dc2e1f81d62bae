"""``vcrw/VCRW3-v0``: VCRW3 in MuJoCo as a Gymnasium environment (docs/gym.md).

The agent sets the upper-body torque u; the walker, its contacts and its failures are
the engine's: the model is vcrw_mj.engine.model.build of the parameters, stepped with
the closed-loop contact settings (contact.default_for("vcrw3")), and every sample goes
through the engine's event tracker (vcrw_mj.engine.events.Tracker), which reports steps
and ends the episode on any failure it knows (stopped, rolled back, flight, slip,
wrong tip, spring collapse, Zeno, numerical, timeout). One environment step holds the
torque for ``frame_skip`` MuJoCo steps.
"""
from __future__ import annotations

import math
import time

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from reference_solver.params import make_params
from vcrw_mj.engine import model as vm
from vcrw_mj.engine.contact import default_for
from vcrw_mj.engine.events import Tracker
from vcrw_mj.engine.names import START_KEY, Layout
from vcrw_mj.engine.rollout import Block, take_warnings

MODEL = "vcrw3"
#: MuJoCo steps per environment step: 40 x 0.5 ms, a 50 Hz control rate, as in
#: dm_control's walkers; the paper's law walks at every rate from 1 to 40 steps per
#: update (docs/gym.md gives the gaits and the cost of each).
FRAME_SKIP = 40
#: Episode length before truncation [s].
DURATION_S = 20.0

#: The observation, in order: coordinates and rates in the slope frame (x along the
#: slope, z normal to it), angles clockwise from the floor normal, wrapped to [-pi, pi).
#: x1 is left out (the floor is the same everywhere): info["x"] gives the position.
OBSERVATION = ("z1", "theta1", "x2-x1", "z2", "theta2", "theta3", "theta4", "theta5",
               "x1'", "z1'", "theta1'", "x2'", "z2'", "theta2'", "theta3'", "theta4'",
               "theta5'")
#: Bounds of each observation [m, rad, m/s, rad/s]; values beyond them are clipped.
POSITION_BOUND_M = 2.0
SPEED_BOUND_M_S = 20.0
RATE_BOUND_RAD_S = 200.0
_BOUND = np.array([POSITION_BOUND_M, math.pi, POSITION_BOUND_M, POSITION_BOUND_M]
                  + [math.pi] * 4
                  + [SPEED_BOUND_M_S, SPEED_BOUND_M_S, RATE_BOUND_RAD_S,
                     SPEED_BOUND_M_S, SPEED_BOUND_M_S] + [RATE_BOUND_RAD_S] * 4)
_LOW = -_BOUND     # the lower bounds, made once for the clip
#: Where the angles are in the observation (wrapped to [-pi, pi)).
_ANGLES = (1, 4, 5, 6, 7)
_ANGLES_AT = np.array(_ANGLES)


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles to [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


def observe(q: np.ndarray, qd: np.ndarray, wrapped: bool = True) -> np.ndarray:
    """The observation (OBSERVATION) from paper coordinates q, qd (15 each), unclipped."""
    pos = np.array([q[1], q[2], q[3] - q[0], q[4], q[5], q[8], q[11], q[14]])
    if wrapped:
        pos[_ANGLES_AT] = wrap(pos[_ANGLES_AT])
    return np.concatenate([pos, qd[[0, 1, 2, 3, 4, 5, 8, 11, 14]]])


def affine(f, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(A, c) with f(x) = A x + c for an affine f of n numbers, read off f itself."""
    c = np.asarray(f(np.zeros(n)), dtype=float)
    return np.column_stack([f(e) - c for e in np.eye(n)]), c


def observation_map(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(A, c): the unwrapped observation is A [qpos; qvel] + c. The engine's mapping
    (paper_from_qpos/qvel) is affine in the joints for every coordinate observed, so
    the map is read off it once and a step costs one product."""
    nq = m.nq

    def f(x):
        qpos, qvel = x[:nq], x[nq:]
        return observe(vm.paper_from_qpos(MODEL, qpos), vm.paper_from_qvel(MODEL, qpos, qvel),
                       wrapped=False)
    return affine(f, nq + m.nv)


def state_map(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(B, c): [qpos; qvel] = B obs + c with x1 = 0 (observe's inverse, paper_state then
    the engine's qpos_from_paper / qvel_from_paper)."""
    def f(obs):
        q, qd = paper_state(obs)
        return np.concatenate([vm.qpos_from_paper(MODEL, q), vm.qvel_from_paper(MODEL, qd)])
    return affine(f, len(OBSERVATION))


def paper_state(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Paper coordinates (x1 = 0) from an observation: observe's inverse up to x1 and the
    upper body's centre, which the joints imply (qpos_from_paper does not read them)."""
    z1, th1, dx, z2, th2, th3, th4, th5 = obs[:8]
    q = np.array([0.0, z1, th1, dx, z2, th2, 0.0, z1, th3, dx, z2, th4, 0.0, 0.0, th5])
    v = obs[8:]
    qd = np.array([v[0], v[1], v[2], v[3], v[4], v[5], v[0], v[1], v[6], v[3], v[4], v[7],
                   0.0, 0.0, v[8]])
    return q, qd


class VCRW3Env(gymnasium.Env):
    """VCRW3 walking under an agent's upper-body torque (docs/gym.md has the table).

    action: u / u_max in [-1, 1], u_max the motor's ctrlrange (models/vcrw3.xml).
    reward: forward progress of the centre of mass minus energy_weight * E / (M g) per
    step, E = integral of |u (theta1' - theta5')| (the motor's work, as in SR), so an
    episode's return is its distance times (1 - energy_weight * SR).
    Parameters: preset, slope and any of docs/model.md's names (make_params).
    """

    metadata = {"render_modes": ["human", "rgb_array"]}

    def __init__(self, render_mode: str | None = None, *, preset: str | None = None,
                 slope: float | None = None, frame_skip: int = FRAME_SKIP,
                 duration: float = DURATION_S, energy_weight: float = 1.0,
                 reset_noise_scale: float = 0.0, width: int = 640, height: int = 480,
                 **params: float):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        if not (int(frame_skip) == frame_skip and frame_skip >= 1):
            raise ValueError(f"frame_skip must be a positive integer, got {frame_skip!r}")
        if not 0 < duration < math.inf:
            raise ValueError(f"duration must be positive, got {duration!r}")
        for name, v in (("energy_weight", energy_weight),
                        ("reset_noise_scale", reset_noise_scale)):
            if not 0 <= v < math.inf:          # NaN fails too: every reward would be NaN
                raise ValueError(f"{name} must be a finite number of at least 0, got {v!r}")
        self.params = make_params(MODEL, preset, slope, **params)
        self.contact = default_for(MODEL)
        # MuJoCo's window draws this model; otherwise it only steps (frames come from
        # video.Renderer's own model), so it leaves out what only draws
        self.model = vm.build(MODEL, self.params, self.contact,
                              physics=render_mode != "human")
        most = self.model.vis.global_.offwidth, self.model.vis.global_.offheight
        for name, v, top in (("width", width, most[0]), ("height", height, most[1])):
            if not (isinstance(v, (int, np.integer)) and 16 <= v <= top):   # its buffer
                raise ValueError(f"{name} must be a whole number of pixels in [16, {top}], "
                                 f"got {v!r}")
        if render_mode == "human":     # MuJoCo's window ends the process without one
            from vcrw_mj.outputs.viewer import check_display
            check_display("python ...")
        self.data = mujoco.MjData(self.model)
        self.layout = Layout.of(MODEL, self.model)
        self.frame_skip, self.duration = int(frame_skip), float(duration)
        self.energy_weight, self.reset_noise_scale = float(energy_weight), float(reset_noise_scale)
        self.dt = self.model.opt.timestep * self.frame_skip
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.dt}
        self.render_mode, self.width, self.height = render_mode, int(width), int(height)
        self.u_max = float(self.model.actuator_ctrlrange[self.layout.motor][1])
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = spaces.Box(-_BOUND, _BOUND, dtype=np.float64)
        self._weight = self.params.total_mass(MODEL) * self.params.g     # M g [N]
        self._hinge = self.layout.qvel["th5"]       # its rate is theta5' - theta1'
        self._key = self.model.key(START_KEY).id
        self._obs_map, self._obs_offset = observation_map(self.model)
        m, d = self.model, self.data
        self._joints = np.empty(m.nq + m.nv)      # [qpos; qvel], the observation's input
        # what every step reads, fetched once (d's arrays are views of its memory)
        self._nq, self._nv, self._timestep = m.nq, m.nv, m.opt.timestep
        self._qpos, self._qvel, self._ctrl, self._com = d.qpos, d.qvel, d.ctrl, d.subtree_com
        from vcrw_mj.engine.stepper import Uniform     # numba: only once an env is made
        self._stepper = Uniform(m, self.data, self.layout)
        self._buf_state = np.empty((self.frame_skip, 1 + m.nq + m.nv))
        self._buf_sens = np.empty((self.frame_skip, m.nsensordata))
        self._renderer = None
        self._viewer = None
        self._wall = None
        self.tracker: Tracker | None = None

    # -- Gymnasium API ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._key)
        if self.reset_noise_scale > 0:
            d.qvel[:] += self.np_random.uniform(-self.reset_noise_scale,
                                                self.reset_noise_scale, m.nv)
        mujoco.mj_forward(m, d)
        take_warnings([d])
        self.tracker = Tracker(self.params, model=MODEL)
        self._events_seen = self._steps_seen = 0
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info(0.0, 0.0)

    def step(self, action):
        if self.tracker is None:
            raise RuntimeError("call reset() before step()")
        d, nq, dt = self.data, self._nq, self._timestep
        a = float(np.asarray(action, dtype=float).reshape(-1)[0])
        u = min(max(a, -1.0), 1.0) * self.u_max         # NaN stays NaN, as with np.clip
        x_before = self._com_x()
        self._ctrl[self.layout.motor] = u
        state, sens = self._buf_state, self._buf_sens
        self._stepper.record(state, sens)    # each row: the state before a step
        # the motor's work, rectangle rule on the timestep grid as in vcrw3._with_energy
        energy = float(np.abs(u * state[:, 1 + nq + self._hinge]).sum()) * dt
        # the tracker keeps values, never the block's arrays: the buffers serve again
        block = Block(MODEL, self.layout, self.params.d5, nq, self._nv, state, sens)
        block.warnings = take_warnings([d])
        terminated = self.tracker.feed(block)
        progress = self._com_x() - x_before
        reward = progress - self.energy_weight * energy / self._weight
        truncated = not terminated and d.time >= self.duration - 0.5 * dt
        if self.render_mode == "human":
            self.render()
        return (self._observation(), float(reward), bool(terminated), bool(truncated),
                self._info(u, energy))

    def render(self):
        if self.render_mode == "rgb_array":
            return self._rgb()
        if self.render_mode == "human":
            self._show()
        return None

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    # -- internals ----------------------------------------------------------------------
    def _com_x(self) -> float:
        return float(self._com[0, 0])

    def _observation(self) -> np.ndarray:
        x, nq = self._joints, self._nq
        x[:nq], x[nq:] = self._qpos, self._qvel
        obs = self._obs_map @ x + self._obs_offset
        obs[_ANGLES_AT] = wrap(obs[_ANGLES_AT])
        return np.minimum(np.maximum(obs, _LOW, out=obs), _BOUND, out=obs)   # clip

    def _info(self, u: float, energy: float) -> dict:
        tr = self.tracker
        events, steps = tr.events[self._events_seen:], tr.steps[self._steps_seen:]
        self._events_seen, self._steps_seen = len(tr.events), len(tr.steps)
        return {"x": self._com_x(), "t": float(self.data.time), "u": u, "energy": energy,
                "events": list(events), "steps": list(steps), "step_count": len(tr.steps),
                "failure": tr.failure}

    def _rgb(self) -> np.ndarray:
        from vcrw_mj.outputs.video import Renderer
        if self._renderer is None:     # its floor follows the camera
            self._renderer = Renderer(MODEL, self.params, self.width, self.height)
        d = self.data
        frame = self._renderer.frame(d.qpos, (self._com_x(), self.params.L))
        return np.flipud(frame).copy()     # OpenGL reads the bottom row first

    def _show(self) -> None:
        import mujoco.viewer
        if self._viewer is None:
            from vcrw_mj.outputs.viewer import track_camera
            self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
            track_camera(self._viewer, self.model)
        if self._wall is None or self.data.time == 0.0:   # a new episode: re-anchor the clock
            self._wall = time.perf_counter() - self.data.time
        self._viewer.sync()
        ahead = self.data.time - (time.perf_counter() - self._wall)
        if ahead > 0:                           # real time
            time.sleep(ahead)
