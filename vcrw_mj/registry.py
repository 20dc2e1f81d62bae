"""The two engines by name, each imported only when a command or a study uses it, and
the Gymnasium environments by id, registered without importing them.

``reference`` is the exact rigid-impact solver (``reference_solver.engine``), ``mujoco``
the soft-contact engine (``vcrw_mj.engine``). Both modules offer the same calls,
``gait(model, p, method, ...)`` and ``simulate(model, p, duration, ...)``, and return
the records of ``reference_solver.records``.
"""
from __future__ import annotations

import importlib

from reference_solver.errors import InputError

ENGINES = ("reference", "mujoco")
_MODULES = {"reference": "reference_solver.engine", "mujoco": "vcrw_mj.engine"}
#: Each engine's default method for ``gait`` (MuJoCo has no Poincare map).
DEFAULT_METHOD = {"reference": "cycle", "mujoco": "simulate"}


def check_engine(name: str) -> str:
    if name not in ENGINES:
        raise InputError(f"unknown engine {name!r}; known: {', '.join(ENGINES)}")
    return name


def engine_module(name: str):
    """The module implementing engine ``name``."""
    mod = _MODULES[check_engine(name)]
    try:
        return importlib.import_module(mod)
    except ModuleNotFoundError as e:
        if e.name == mod:
            raise InputError(f"engine {name!r} is not available in this version") from None
        raise


#: Gymnasium environments by id and entry point (docs/gym.md); Gymnasium imports an
#: environment's module only when it is made.
GYM_ENVS = {"vcrw/VCRW3-v0": "vcrw_mj.gym.env:VCRW3Env"}


def register_gym_envs() -> None:
    """Register the environments with Gymnasium (idempotent). Called by ``import
    vcrw_mj.gym``, by ``import vcrw_mj`` when Gymnasium is already imported, and
    through the ``gymnasium.envs`` entry point (pyproject.toml), which Gymnasium reads
    only before 1.0."""
    import gymnasium
    for env_id, entry_point in GYM_ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)
