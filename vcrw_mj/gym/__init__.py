"""Gymnasium environments of the walkers (docs/gym.md): ``vcrw/VCRW3-v0`` and the
paper's controller as a policy.

    import gymnasium, vcrw_mj.gym
    env = gymnasium.make("vcrw/VCRW3-v0")
    policy = vcrw_mj.gym.PaperPolicy(env)
"""
from .env import OBSERVATION, VCRW3Env
from .policy import PaperPolicy
from .registration import ENV_ID, register_envs

register_envs()

__all__ = ["ENV_ID", "OBSERVATION", "PaperPolicy", "VCRW3Env", "register_envs"]
