"""Chunked rollouts of many walkers at once through mujoco.rollout (MuJoCo's threads).

A run advances in chunks of CHUNK_S simulated seconds; after each chunk the samples go
to the run's consumer (event tracking, trajectory recording), and runs whose consumer
says "done" drop out of the next chunk. One rollout call serves every active run, each
with its own compiled model (same file, so the same sizes), on ``nthread`` threads.
"""
from __future__ import annotations

import os
from functools import cached_property
from typing import Callable

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from reference_solver.params import Params

from . import model as vm
from .names import Layout

#: Simulated time per rollout call [s]: long enough that Python's share is small, short
#: enough that finished runs stop soon and memory stays small.
CHUNK_S = 1.0
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


class Block:
    """One chunk of one run: each sample is the state before a step with the sensors
    computed at it. Paper coordinates are derived only when asked for."""

    def __init__(self, model: str, layout: Layout, d5: float, nq: int, nv: int,
                 state: np.ndarray, sensordata: np.ndarray):
        self.model, self.layout, self.d5 = model, layout, d5
        self.t = state[:, 0]
        self.qpos, self.qvel = state[:, 1:1 + nq], state[:, 1 + nq:1 + nq + nv]
        self.sensordata = sensordata
        #: MuJoCo warnings raised during this chunk, when they can be told apart (one
        #: run in the rollout call; in a batch a warning's run is unknown, and the
        #: tracker relies on MuJoCo's reset after bad accelerations and on NaN checks).
        self.warnings: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.t)

    def take(self, keep: np.ndarray) -> "Block":
        state = np.column_stack([self.t, self.qpos, self.qvel])[keep]
        return Block(self.model, self.layout, self.d5, self.qpos.shape[1],
                     self.qvel.shape[1], state, self.sensordata[keep])

    @cached_property
    def q(self) -> np.ndarray:
        return vm.paper_from_qpos(self.model, self.qpos, self.d5)

    @cached_property
    def qd(self) -> np.ndarray:
        return vm.paper_from_qvel(self.model, self.qpos, self.qvel, self.d5)

    @cached_property
    def limb_rates(self) -> np.ndarray:
        """(N, 4) angular velocities of limbs 1..4 [rad/s]."""
        return vm.limb_rates(self.model, self.qvel)

    @cached_property
    def finite(self) -> np.ndarray:
        return np.isfinite(self.qpos).all(axis=1) & np.isfinite(self.qvel).all(axis=1)

    @cached_property
    def force(self) -> np.ndarray:
        """(N, 8, 2) floor force on the feet: tangential, normal [N]."""
        return self.layout.foot_forces(self.sensordata)

    @cached_property
    def tips(self) -> np.ndarray:
        return self.layout.tips(self.sensordata)

    @cached_property
    def spring_length(self) -> np.ndarray:
        return self.layout.spring_lengths(self.sensordata)

    @cached_property
    def spring_rate(self) -> np.ndarray:
        return self.layout.spring_rates(self.sensordata)


Consumer = Callable[[Block], bool]     # returns True when the run is done


def initial_state(model: str, m: mujoco.MjModel, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """MuJoCo's full physics state (time 0) from paper coordinates."""
    d = mujoco.MjData(m)
    vm.set_paper_state(model, m, d, q, qd)
    s = np.empty(mujoco.mj_stateSize(m, STATE_SPEC))
    mujoco.mj_getState(m, d, s, STATE_SPEC)
    return s


def default_threads() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else os.cpu_count() or 1)


def run_many(model: str, models: list[mujoco.MjModel], params: list[Params],
             states: list[np.ndarray], consumers: list[Consumer], t_max: float,
             nthread: int | None = None) -> list[np.ndarray]:
    """Advance every run until its consumer is done or t_max; returns final states."""
    nthread = default_threads() if nthread is None else max(1, int(nthread))
    m0 = models[0]
    layout = Layout.of(model, m0)
    nq, nv = m0.nq, m0.nv
    if mujoco.mj_stateSize(m0, STATE_SPEC) != 1 + nq + nv:
        raise RuntimeError("unexpected MuJoCo state layout (time, qpos, qvel)")
    d5 = [p.d5 if model == "vcrw3" else 0.0 for p in params]
    datas = [mujoco.MjData(m0) for _ in range(min(nthread, len(models)))]
    state = [s.copy() for s in states]
    active = list(range(len(models)))
    nstep = max(1, int(round(CHUNK_S / m0.opt.timestep)))
    with mj_rollout.Rollout(nthread=len(datas)) as roller:
        while active:
            init = np.stack([state[r] for r in active])
            out_state, out_sens = roller.rollout([models[r] for r in active], datas, init,
                                                  nstep=nstep)
            raised = take_warnings(datas)
            still = []
            for j, r in enumerate(active):
                pre = np.vstack([init[j][None], out_state[j, :-1]])  # state each sensor saw
                block = Block(model, layout, d5[j], nq, nv, pre, out_sens[j])
                if len(active) == 1:
                    block.warnings = raised
                state[r] = out_state[j, -1].copy()
                done = consumers[r](block)
                if not done and state[r][0] < t_max - 0.5 * m0.opt.timestep:
                    still.append(r)
            active = still
    return state


def take_warnings(datas: list[mujoco.MjData]) -> tuple[str, ...]:
    """Names of the MuJoCo warnings counted in ``datas`` since the last call (reset)."""
    names = []
    for d in datas:
        for i in range(int(mujoco.mjtWarning.mjNWARNING)):
            if d.warning[i].number:
                names.append(mujoco.mjtWarning(i).name)
                d.warning[i].number = 0
    return tuple(dict.fromkeys(names))
