"""Gymnasium environments of the walkers (docs/gym.md): ``vcrw/VCRW3-v0`` and the
paper's controller as a policy. Importing this package registers the environment.

    import gymnasium, vcrw_mj.gym
    env = gymnasium.make("vcrw/VCRW3-v0")
    policy = vcrw_mj.gym.PaperPolicy(env)
"""
from vcrw_mj.registry import register_gym_envs

from .env import OBSERVATION, VCRW3Env
from .policy import PaperPolicy

ENV_ID = "vcrw/VCRW3-v0"
register_gym_envs()

__all__ = ["ENV_ID", "OBSERVATION", "PaperPolicy", "VCRW3Env"]
