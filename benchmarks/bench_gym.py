"""Throughput of ``vcrw/VCRW3-v0`` under PaperPolicy against raw MuJoCo (JSON on stdout).

The same compiled model (the environment's), the same simulated time: the environment
stepped by the paper's controller as a policy (observation, PaperPolicy, step with its
event tracking and reward), against a bare ``mj_step`` loop in C (``nstep``) and in
Python, with the torque held. Throughput is simulated seconds per wall second; pairs
are interleaved (the machine is shared) and the ratio is the median over the pairs.
The same ratio in processor time (time.process_time) is printed too: other users of
a shared machine disturb it less than the wall clock.
Target: the environment keeps at least half of the raw C loop's throughput.

    python benchmarks/bench_gym.py [--frame-skip N]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import mujoco

import vcrw_mj.gym as vg
from vcrw_mj.gym.env import FRAME_SKIP

WALK_S = 20.0        # simulated seconds per measurement (one episode)
REPEATS = 5


def _raw(env, python_loop: bool) -> tuple[float, float]:
    """(simulated s per wall s, per processor s)."""
    m, d = env.model, env.data
    mujoco.mj_resetDataKeyframe(m, d, m.key("start").id)
    nstep = int(round(WALK_S / m.opt.timestep))
    t, c = time.perf_counter(), time.process_time()
    if python_loop:
        for _ in range(nstep):
            mujoco.mj_step(m, d)
    else:
        mujoco.mj_step(m, d, nstep=nstep)
    return WALK_S / (time.perf_counter() - t), WALK_S / (time.process_time() - c)


def _env(env, policy) -> tuple[float, float, dict]:
    obs, info = env.reset(seed=0)
    policy.reset()
    steps, energy, x0 = 0, 0.0, info["x"]
    t, c = time.perf_counter(), time.process_time()
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        steps += 1
        energy += info["energy"]
        if terminated or truncated:
            break
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    p = env.params
    return info["t"] / wall, info["t"] / cpu, {"env_steps": steps, "walked_s": info["t"],
                              "distance_m": info["x"] - x0, "gait_steps": info["step_count"],
                              "sr": energy / (p.total_mass("vcrw3") * p.g * (info["x"] - x0)),
                              "failure": info["failure"] and info["failure"].reason}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frame-skip", type=int, default=FRAME_SKIP)
    args = ap.parse_args(argv)
    env = vg.VCRW3Env(frame_skip=args.frame_skip, duration=WALK_S)
    policy = vg.PaperPolicy(env)
    raw_c, raw_py, gym, raw_c_cpu, gym_cpu, last = [], [], [], [], [], {}
    for _ in range(REPEATS):
        rate, cpu = _raw(env, python_loop=False)
        raw_c.append(rate)
        raw_c_cpu.append(cpu)
        raw_py.append(_raw(env, python_loop=True)[0])
        rate, cpu, last = _env(env, policy)
        gym.append(rate)
        gym_cpu.append(cpu)
    ratios = [g / r for g, r in zip(gym, raw_c)]
    print(json.dumps({
        "benchmark": "gym_vcrw3_paper_policy",
        "frame_skip": args.frame_skip, "control_period_s": env.dt,
        "raw_c_loop_sim_s_per_wall_s": statistics.median(raw_c),
        "raw_python_loop_sim_s_per_wall_s": statistics.median(raw_py),
        "env_sim_s_per_wall_s": statistics.median(gym),
        "env_steps_per_s": statistics.median(gym) / env.dt,
        "ratio_env_to_raw_c": statistics.median(ratios),
        "ratio_env_to_raw_python": statistics.median(g / r for g, r in zip(gym, raw_py)),
        "ratio_env_to_raw_c_processor_time": statistics.median(
            g / r for g, r in zip(gym_cpu, raw_c_cpu)),
        "target_ratio": 0.5, "last_episode": last}, indent=1))
    env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
