"""Chunked runs of many walkers at once, on threads.

A run advances in chunks of CHUNK_S simulated seconds through the event-aware stepper
(vcrw_mj.engine.stepper: a compiled loop, one MjData per run); after each chunk the
samples go to the run's consumer (event tracking, trajectory recording), and runs whose
consumer says "done" drop out of the next chunk. The chunks of the active runs step in
parallel on ``nthread`` threads (the loop releases the GIL) while the consumers run
on the caller's thread, in turn (run_many), so results do not depend on the thread
count.
"""
from __future__ import annotations

import os
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from functools import cached_property, lru_cache
from typing import Callable

import mujoco
import numpy as np
from numba import njit

from reference_solver.params import Params
from reference_solver.terrain import FLAT, Profile

from . import model as vm
from .contact import ContactSettings
from .names import Layout
from .stepper import Ladder, advance

#: Simulated time per chunk [s]: long enough that Python's share is small, short
#: enough that finished runs stop soon and memory stays small.
CHUNK_S = 1.0
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


class Block:
    """One chunk of one run: each sample is the state before a step with the sensors
    computed at it. Paper coordinates are derived only when asked for."""

    def __init__(self, model: str, layout: Layout, d5: float, nq: int, nv: int,
                 state: np.ndarray, sensordata: np.ndarray):
        self.model, self.layout, self.d5, self._nq = model, layout, d5, nq
        self.t = state[:, 0]
        self._joints = state[:, 1:1 + nq + nv]
        self.sensordata = sensordata
        #: MuJoCo warnings raised during this chunk.
        self.warnings: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.t)

    def take(self, keep: np.ndarray) -> "Block":
        state = np.column_stack([self.t, self.qpos, self.qvel])[keep]
        return Block(self.model, self.layout, self.d5, self.qpos.shape[1],
                     self.qvel.shape[1], state, self.sensordata[keep])

    @cached_property
    def qpos(self) -> np.ndarray:
        return self._joints[:, :self._nq]

    @cached_property
    def qvel(self) -> np.ndarray:
        return self._joints[:, self._nq:]

    @cached_property
    def q(self) -> np.ndarray:
        return vm.paper_from_qpos(self.model, self.qpos, self.d5)

    @cached_property
    def qd(self) -> np.ndarray:
        return vm.paper_from_qvel(self.model, self.qpos, self.qvel, self.d5)

    def _unpack(self) -> None:
        """Sets finite, limb_rates, force, tips and spring_length at once, in one
        compiled pass over the samples (the event tracker asks for all of them at every
        block, and the Gymnasium environment's blocks are 40 samples long); each of
        them then reads as a plain attribute."""
        lay = self.layout
        a, b = _rate_columns(self.model)
        (self.finite, self.limb_rates, self.force, self.tips,
         self.spring_length) = _unpack_samples(self._joints, self._nq, self.sensordata,
                                               a, b, lay.force_at, lay.tip_at, lay.length)

    @cached_property
    def limb_rates(self) -> np.ndarray:
        """(N, 4) angular velocities of limbs 1..4 [rad/s] (vm.limb_rate_columns)."""
        self._unpack()
        return self.limb_rates

    @cached_property
    def finite(self) -> np.ndarray:
        self._unpack()
        return self.finite

    @cached_property
    def force(self) -> np.ndarray:
        """(N, 8, 2) floor force on the feet: tangential, normal [N] (Layout.foot_forces)."""
        self._unpack()
        return self.force

    @cached_property
    def tips(self) -> np.ndarray:
        """(N, 8, 2) tip positions (Layout.tips)."""
        self._unpack()
        return self.tips

    @cached_property
    def spring_length(self) -> np.ndarray:
        self._unpack()
        return self.spring_length

    @cached_property
    def spring_rate(self) -> np.ndarray:
        return self.layout.spring_rates(self.sensordata)


@lru_cache(maxsize=None)
def _rate_columns(model: str) -> tuple[np.ndarray, np.ndarray]:
    return vm.limb_rate_columns(model)


@njit(cache=True, nogil=True)
def _unpack_samples(joints, nq, sens, rate_a, rate_b, force_at, tip_at, length_at):
    """Block's per-sample arrays from joints (N, nq + nv) and sens (N, nsens): each
    sample's joints all finite; limb rates qvel[a] (+ qvel[b] where b >= 0); the
    sensors at the addresses of Layout's accessors, the feet's forces negated as
    Layout.foot_forces does. Laid out in memory as numpy's gathers lay them out
    (sums over their rows then add in the same order as on the accessors' arrays)."""
    n = sens.shape[0]
    finite = np.empty(n, np.bool_)
    rates = np.empty((n, rate_a.shape[0]))
    force = np.empty((8, 2, n)).transpose((2, 0, 1))
    tips = np.empty((8, 2, n)).transpose((2, 0, 1))
    length = np.empty((8, n)).T
    for i in range(n):
        ok = True
        for j in range(joints.shape[1]):
            ok = ok and np.isfinite(joints[i, j])
        finite[i] = ok
        for limb in range(rate_a.shape[0]):
            r = joints[i, nq + rate_a[limb]]
            if rate_b[limb] >= 0:
                r = r + joints[i, nq + rate_b[limb]]
            rates[i, limb] = r
        for k in range(8):
            for c in range(2):
                force[i, k, c] = -sens[i, force_at[k, c]]
                tips[i, k, c] = sens[i, tip_at[k, c]]
            length[i, k] = sens[i, length_at[k]]
    return finite, rates, force, tips, length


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
             contact: ContactSettings, nthread: int | None = None,
             grounds: list[Profile] | None = None) -> None:
    """Advance every run until its consumer is done or t_max. ``models`` were built
    with ``contact`` and each with its ground of ``grounds`` (vcrw_mj.engine.model.build;
    None: all flat), which the stepper's event prediction measures the tips' heights
    from.

    The consumers (event tracking, a log) run while chunks step: the runs take turns
    on the threads, and a run is in line for its next chunk as soon as its last one
    is copied out, before that one is consumed. So a single walk's next chunk steps
    while its last is tracked and logged, and a run whose consumer then says "done"
    may have stepped one chunk too many, which is thrown away."""
    nthread = default_threads() if nthread is None else max(1, int(nthread))
    m0 = models[0]
    layout = Layout.of(model, m0)
    nq, nv = m0.nq, m0.nv
    if mujoco.mj_stateSize(m0, STATE_SPEC) != 1 + nq + nv:
        raise RuntimeError("unexpected MuJoCo state layout (time, qpos, qvel)")
    d5 = [p.d5 if model == "vcrw3" else 0.0 for p in params]
    grounds = [FLAT] * len(models) if grounds is None else grounds
    ladders = [Ladder(m, contact, g) for m, g in zip(models, grounds)]
    for lad, m, s in zip(ladders, models, states):
        mujoco.mj_setState(m, lad.data, s, STATE_SPEC)
    rows = int(np.ceil(CHUNK_S / contact.timestep)) + 2
    buffers = [(np.empty((rows, 1 + nq + nv)), np.empty((rows, m0.nsensordata)))
               for _ in range(min(nthread, len(models)))]

    def chunk(r: int, buf) -> int:
        lad = ladders[r]
        return advance(lad, layout, min(t_max, lad.data.time + CHUNK_S), *buf)

    def block(r: int, n: int, buf) -> Block:
        out, sens = buf
        b = Block(model, layout, d5[r], nq, nv, out[:n].copy(), sens[:n].copy())
        b.warnings = take_warnings([ladders[r].data])
        return b

    def unfinished(r: int) -> bool:
        return ladders[r].data.time < t_max - 0.5 * contact.timestep

    queue, free, flying, done = deque(range(len(models))), list(buffers), {}, set()

    def launch():
        while free and queue:
            r = queue.popleft()
            if r not in done:
                buf = free.pop()
                flying[pool.submit(chunk, r, buf)] = (r, buf)

    with ThreadPoolExecutor(max_workers=len(buffers)) as pool:
        launch()
        while flying:
            ready, _ = wait(flying, return_when=FIRST_COMPLETED)
            for f in sorted(ready, key=lambda f: flying[f][0]):
                r, buf = flying.pop(f)
                n = f.result()
                if r in done:                # it stepped past its end: thrown away
                    free.append(buf)
                    launch()
                    continue
                b = block(r, n, buf)
                free.append(buf)
                if unfinished(r):
                    queue.append(r)          # in line again before this block is consumed
                launch()
                if consumers[r](b):
                    done.add(r)


def take_warnings(datas: list[mujoco.MjData]) -> tuple[str, ...]:
    """Names of the MuJoCo warnings counted in ``datas`` since the last call (reset)."""
    names = []
    for d in datas:
        if not d.warning.number.any():      # the usual case, at the cost of one read
            continue
        for i in range(int(mujoco.mjtWarning.mjNWARNING)):
            if d.warning[i].number:
                names.append(mujoco.mjtWarning(i).name)
                d.warning[i].number = 0
    return tuple(dict.fromkeys(names))
