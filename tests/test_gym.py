"""``vcrw/VCRW3-v0``: Gymnasium's own checker, registration, the paper's controller as a
policy, termination on the engine's failures, the reward's energy term and rendering."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib import metadata

import gymnasium
import numpy as np
import pytest

from waiting import HANG_S

import vcrw_mj.gym as vg
from reference_solver.params import make_params
from reference_solver.records import FAILURE_REASONS
from vcrw_mj.engine import model as vm
from vcrw_mj.engine import vcrw3
from vcrw_mj.registry import GYM_ENVS
from xdisplay import walker_on_sky, xvfb

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _python(code: str, env=None) -> str:
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=HANG_S, env=env)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


def _episode(env, policy, seed=0):
    obs, info = env.reset(seed=seed)
    policy.reset()
    rewards, infos = [], [info]
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            return np.array(rewards), infos, terminated, truncated


@pytest.mark.slow
def test_check_env_passes_without_a_warning():
    """Gymnasium's checker, both render modes included (human in a virtual display)."""
    code = ("import json, warnings, gymnasium\n"
            "from gymnasium.utils.env_checker import check_env\n"
            "import vcrw_mj.gym\n"
            "with warnings.catch_warnings(record=True) as caught:\n"
            "    warnings.simplefilter('always')\n"
            "    env = gymnasium.make('vcrw/VCRW3-v0', render_mode='rgb_array')\n"
            "    check_env(env.unwrapped)\n"
            "    env.close()\n"
            "print(json.dumps([str(w.message) for w in caught]))\n")
    with xvfb() as display:
        caught = json.loads(_python(code, env={**os.environ, "DISPLAY": display}))
    assert caught == []


def test_registered_by_entry_point_and_on_import():
    """The package metadata names the gymnasium.envs entry point; importing vcrw_mj
    after gymnasium registers the id; 'vcrw_mj:vcrw/VCRW3-v0' works from a cold start."""
    eps = [ep for ep in metadata.entry_points(group="gymnasium.envs") if ep.name == "vcrw"]
    assert len(eps) == 1
    assert _python("import sys, gymnasium, vcrw_mj\n"
                   "print('vcrw/VCRW3-v0' in gymnasium.registry, 'mujoco' in sys.modules)") \
        == "True False"                  # registered, and still nothing heavy loaded
    assert _python("import vcrw_mj, gymnasium\nprint('vcrw/VCRW3-v0' in gymnasium.registry)") == "False"
    assert _python("import gymnasium\nenv = gymnasium.make('vcrw_mj:vcrw/VCRW3-v0')\n"
                   "print(env.unwrapped.__class__.__name__)") == "VCRW3Env"
    assert _python("import gymnasium\nfrom importlib import metadata\n"
                   "[ep.load()() for ep in metadata.entry_points(group='gymnasium.envs')]\n"
                   "print(gymnasium.spec('vcrw/VCRW3-v0').entry_point)") == GYM_ENVS[vg.ENV_ID]


def test_spaces_follow_the_model():
    env = gymnasium.make("vcrw/VCRW3-v0").unwrapped
    assert env.action_space.shape == (1,)
    assert (env.action_space.low, env.action_space.high) == (-1.0, 1.0)
    assert env.u_max == env.model.actuator_ctrlrange[0][1] > 0
    assert env.observation_space.shape == (len(vg.OBSERVATION),)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    # the observation is the start's paper coordinates (docs/gym.md's order)
    q, qd = vm.paper_from_state("vcrw3", env.model, env.data)
    np.testing.assert_allclose(obs[:3], [q[1], q[2], q[3] - q[0]], atol=1e-12)
    np.testing.assert_allclose(obs[8:11], qd[:3], atol=1e-12)
    assert info["x"] == pytest.approx(0.0, abs=0.05) and info["t"] == 0.0


def test_paper_policy_at_every_mujoco_step_is_the_engine_walk():
    """With the torque updated every MuJoCo step (frame_skip=1), PaperPolicy, which sees
    only observations, drives the walker as the engine's closed loop does."""
    env = vg.VCRW3Env(frame_skip=1, duration=2.0)
    rewards, infos, terminated, truncated = _episode(env, vg.PaperPolicy(env))
    dt = env.model.opt.timestep
    run = vcrw3.walk(make_params("vcrw3"), 2.0 + dt)     # its last sample: the state at 2 s
    assert truncated and not terminated
    # The policy's own MjData solves the contacts without the walk's warm start: the
    # torques agree to the solver's tolerance: ~1e-8 N m, a few 1e-6 N m at an impact.
    du = np.abs(np.array([i["u"] for i in infos[1:]]) - run.trajectory.u[:-1])
    assert du.max() < 1e-4 and np.median(du) < 1e-6, (du.max(), np.median(du))
    q_end, _ = vm.paper_from_state("vcrw3", env.model, env.data)
    np.testing.assert_allclose(q_end, run.trajectory.q[-1], atol=1e-6)
    # the energy term is SR's: the motor's work over the walk equals the engine's
    energy = sum(i["energy"] for i in infos)
    tr = run.trajectory
    engine_energy = np.sum(np.abs(tr.u * (tr.qd[:, 2] - tr.qd[:, 14]))[:-1]) * dt
    assert energy == pytest.approx(engine_energy, rel=1e-6)
    p = env.params
    progress = infos[-1]["x"] - infos[0]["x"]
    assert rewards.sum() == pytest.approx(progress - energy / (p.total_mass("vcrw3") * p.g), abs=1e-9)


@pytest.mark.slow
def test_paper_policy_walks_level_ground_10_s():
    env = gymnasium.make("vcrw/VCRW3-v0", duration=10.0)
    rewards, infos, terminated, truncated = _episode(env, vg.PaperPolicy(env))
    assert truncated and not terminated
    assert infos[-1]["t"] == pytest.approx(10.0, abs=1e-9) and infos[-1]["failure"] is None
    assert infos[-1]["step_count"] >= 15
    assert sum(len(i["steps"]) for i in infos) == infos[-1]["step_count"]
    assert any(e.kind == "touchdown" for i in infos for e in i["events"])
    x = np.array([i["x"] for i in infos])
    per_second = int(round(1.0 / env.unwrapped.dt))
    assert (np.diff(x[::per_second]) > 0).all()
    assert 0 < rewards.sum() < x[-1] - x[0]         # progress less the energy term


def test_no_torque_ends_the_episode_with_an_engine_failure():
    """Without the upper body's torque VCRW3 on level ground stops: the episode ends
    (terminated, not truncated) with the failure the event tracker reports."""
    env = gymnasium.make("vcrw/VCRW3-v0")
    env.reset(seed=0)
    while True:
        obs, reward, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["failure"].reason in FAILURE_REASONS
    assert info["t"] < env.unwrapped.duration


def test_reset_is_seeded_and_noise_is_optional():
    env = vg.VCRW3Env(reset_noise_scale=0.05)
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    c, _ = env.reset(seed=4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    quiet = vg.VCRW3Env()
    np.testing.assert_array_equal(quiet.reset(seed=3)[0], quiet.reset(seed=4)[0])


@pytest.mark.parametrize("kwargs, message", [({"render_mode": "video"}, "render_mode"),
                                             ({"frame_skip": 0}, "frame_skip"),
                                             ({"duration": -1.0}, "duration"),
                                             ({"theta5d": 9.0}, "theta5d"),
                                             ({"energy_weight": float("nan")},
                                              "energy_weight"),
                                             ({"energy_weight": -1.0}, "energy_weight"),
                                             ({"reset_noise_scale": -1.0},
                                              "reset_noise_scale"),
                                             ({"reset_noise_scale": float("nan")},
                                              "reset_noise_scale"),
                                             ({"width": 0}, "width"),
                                             ({"height": 10_000}, "height"),
                                             ({"width": 64.5}, "width")])
def test_bad_arguments_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        vg.VCRW3Env(**kwargs)


def test_a_window_without_a_display_is_a_value_error(monkeypatch):
    """MuJoCo's window, without a display, ends the whole process; the environment
    refuses first, with an error a caller can catch."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="needs a display"):
        vg.VCRW3Env(render_mode="human")


def test_rgb_array_shows_the_walker_on_the_sky():
    env = gymnasium.make("vcrw/VCRW3-v0", render_mode="rgb_array", width=320, height=240)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    counts = walker_on_sky(frame)
    assert counts["sky"] > 2000 and counts["orange"] > 20 and counts["blue"] > 20, counts
    # the sky is at the top of the picture (rows in reading order)
    assert walker_on_sky(frame[:60])["sky"] > walker_on_sky(frame[-60:])["sky"]
