"""The engine steps a physics-only model (vcrw_mj.engine.model.physics_only): the
walker file's model without what only draws. It must step as the full model does, to
the last bit: every walker's samples (qpos, qvel, sensordata), steps and failure are
the same with either, on flat and on uneven ground, and so is the Gymnasium
environment's episode."""
from __future__ import annotations

import numpy as np
import pytest

from reference_solver.params import MODELS, make_params
from reference_solver.terrain import parse_terrain
from vcrw_mj import engine
from vcrw_mj.engine import model as vm
from vcrw_mj.engine.events import Tracker

WALK_S = 4.0
ROUGH = "rough:sigma=0.004,corr=0.1,seed=3"
#: Walkers the MuJoCo engine walks on uneven ground (VCRW3's loop keeps the plane).
ROUGH_MODELS = [m for m in MODELS if m != "vcrw3"]


def _forced(monkeypatch, physics: bool) -> list[int]:
    """Make every vm.build compile the physics-only model or the full one; the
    geom counts of the models it compiles."""
    build, counts = vm.build, []

    def forced(*args, **kwargs):
        m = build(*args, **{**kwargs, "physics": physics})
        counts.append(m.ngeom)
        return m
    monkeypatch.setattr(vm, "build", forced)
    return counts


def _walk(monkeypatch, model: str, physics: bool, terrain=None):
    """engine.simulate of ``model`` on the full or the physics-only model: the samples
    its event tracker was fed (qpos, qvel, sensordata per block), the Run, and the
    geom counts of the models it stepped."""
    samples = []
    feed = Tracker.feed

    def recording(tracker, b):
        samples.append((b.qpos.copy(), b.qvel.copy(), b.sensordata.copy()))
        return feed(tracker, b)
    with monkeypatch.context() as patch:
        counts = _forced(patch, physics)
        patch.setattr(Tracker, "feed", recording)
        run = engine.simulate(model, make_params(model), WALK_S, terrain=terrain)
    return samples, run, counts


def _assert_same_walk(monkeypatch, model: str, terrain=None) -> None:
    full, run_full, geoms_full = _walk(monkeypatch, model, False, terrain)
    phys, run_phys, geoms_phys = _walk(monkeypatch, model, True, terrain)
    assert min(geoms_full) > max(geoms_phys)          # the two models did differ
    assert len(run_full.steps) >= 3 and run_full.failure is None
    assert len(full) == len(phys)
    for a, b in zip(full, phys):
        for x, y in zip(a, b):
            assert np.array_equal(x, y)
    assert [s.to_json() for s in run_full.steps] == [s.to_json() for s in run_phys.steps]


@pytest.mark.parametrize("model", MODELS)
def test_every_walker_steps_the_same_without_its_drawn_elements(monkeypatch, model):
    _assert_same_walk(monkeypatch, model)


@pytest.mark.parametrize("model", ROUGH_MODELS)
def test_the_same_on_uneven_ground(monkeypatch, model):
    _assert_same_walk(monkeypatch, model, parse_terrain(ROUGH))


def _episode(monkeypatch, physics: bool, steps: int = 100):
    """Observations, rewards and the final MuJoCo state of VCRW3-v0 under PaperPolicy."""
    import vcrw_mj.gym as vg
    with monkeypatch.context() as patch:
        counts = _forced(patch, physics)
        env = vg.VCRW3Env()
    policy = vg.PaperPolicy(env)
    obs, _ = env.reset(seed=0)
    out = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        out += [obs, np.array(reward)]
        assert not (terminated or truncated)
    d = env.data
    return out + [d.qpos.copy(), d.qvel.copy(), d.sensordata.copy()], counts


def test_the_gym_environment_steps_the_same(monkeypatch):
    full, geoms_full = _episode(monkeypatch, False)
    phys, geoms_phys = _episode(monkeypatch, True)
    assert geoms_full[0] > geoms_phys[0]
    assert all(np.array_equal(a, b) for a, b in zip(full, phys, strict=True))


def test_the_physics_model_keeps_what_the_engine_names():
    """What physics_only removes, per walker: no drawn geom, light, camera or unused
    site is left, every element the engine looks up by name is (names.Layout), and
    the full model, for drawing, keeps its geoms."""
    from vcrw_mj.engine.names import Layout
    for model in MODELS:
        p = make_params(model)
        full, phys = vm.build(model, p), vm.build(model, p, physics=True)
        Layout.of(model, phys)
        drawn = [g for g in range(full.ngeom)
                 if not (full.geom_contype[g] or full.geom_conaffinity[g])]
        assert drawn and full.nlight and full.ncam and full.ntex
        assert phys.ngeom == full.ngeom - len(drawn)
        assert phys.nlight == phys.ncam == phys.nmat == phys.ntex == 0
        assert phys.nsite == 16 and phys.nsensor == full.nsensor    # feet, attachments
