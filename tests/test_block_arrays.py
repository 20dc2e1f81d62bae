"""rollout.Block's per-sample arrays, unpacked in one compiled pass, equal the numpy
formulations they stand for (Layout's accessors, the limbs' rates from the joints),
value for value and in the same memory layout (sums over their rows, as in the
springs' energy, then add in the same order), for every walker, with non-finite
samples among them."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from reference_solver.params import MODELS, make_params
from vcrw_mj.engine import model as vm
from vcrw_mj.engine.names import START_KEY, Layout
from vcrw_mj.engine.rollout import Block


def _limb_rates_numpy(model, qvel):
    """Limb rates as the joints carry them (models/*.xml): tw4's four free limbs, rw8's
    one wheel, VCRW1's two frames, VCRW2/VCRW3's limbs 3 and 4 on hinges."""
    if model == "tw4":
        return qvel[..., 2::3].copy()
    w1 = qvel[..., 2]
    if model == "rw8":
        return np.stack([w1] * 4, axis=-1)
    f2 = {"vcrw1": 3, "vcrw2": 4, "vcrw3": 5}[model]
    w2 = qvel[..., f2 + 2]
    if model == "vcrw1":
        return np.stack([w1, w2, w1, w2], axis=-1)
    return np.stack([w1, w2, w1 + qvel[..., 3], w2 + qvel[..., f2 + 3]], axis=-1)


def _block(model, n):
    p = make_params(model)
    m = vm.build(model, p)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(START_KEY).id)
    state, sens = np.empty((n, 1 + m.nq + m.nv)), np.empty((n, m.nsensordata))
    for i in range(n):
        mujoco.mj_forward(m, d)
        state[i] = np.concatenate(([d.time], d.qpos, d.qvel))
        sens[i] = d.sensordata
        for _ in range(7):
            mujoco.mj_step(m, d)
    if n > 3:                                   # samples of a walk gone wrong
        state[1, 1 + m.nq] = np.nan
        state[2, -1] = -np.inf
        sens[3, :] = np.nan
    lay = Layout.of(model, m)
    return Block(model, lay, p.d5 if model == "vcrw3" else 0.0, m.nq, m.nv, state, sens), lay


def _same(a, b):
    return (a.shape == b.shape and a.dtype == b.dtype
            and a.tobytes() == b.tobytes()
            and (a.shape[0] < 2 or a.strides == b.strides))


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("n", [1, 40])
def test_block_arrays_equal_the_numpy_accessors(model, n):
    b, lay = _block(model, n)
    s = b.sensordata
    assert _same(b.force, lay.foot_forces(s))
    assert _same(b.tips, lay.tips(s))
    assert _same(b.spring_length, lay.spring_lengths(s))
    assert _same(b.limb_rates, _limb_rates_numpy(model, b.qvel))
    assert _same(b.finite, np.isfinite(b.qpos).all(axis=1) & np.isfinite(b.qvel).all(axis=1))
    if n > 3:
        assert list(b.finite[:4]) == [True, False, False, True]
