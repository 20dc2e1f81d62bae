"""Gymnasium environments of the walkers (docs/gym.md): ``vcrw/VCRW3-v0`` and the
paper's controller as a policy.

    import gymnasium, vcrw_mj.gym
    env = gymnasium.make("vcrw/VCRW3-v0")
    policy = vcrw_mj.gym.PaperPolicy(env)

Importing this package registers the environment and loads nothing else: MuJoCo and
the environment's module load on first use of its names (so that ``import vcrw_mj``
can register it cheaply when Gymnasium is already imported).
"""
from .registration import ENV_ID, register_envs

register_envs()

_LAZY = {"VCRW3Env": "vcrw_mj.gym.env", "OBSERVATION": "vcrw_mj.gym.env",
         "PaperPolicy": "vcrw_mj.gym.policy"}
__all__ = ["ENV_ID", "register_envs", *sorted(_LAZY)]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
