"""Registration of ``vcrw/VCRW3-v0`` with Gymnasium, cheap to import (no MuJoCo).

Called by ``import vcrw_mj.gym``, by ``import vcrw_mj`` when Gymnasium is already
imported, and through the ``gymnasium.envs`` entry point of the package's metadata
(pyproject.toml), which Gymnasium releases before 1.0 load on import. Gymnasium 1.x
does not read entry points: ``gymnasium.make("vcrw_mj:vcrw/VCRW3-v0")`` imports the
package first, and so registers it, from a cold start.
"""
from __future__ import annotations

ENV_ID = "vcrw/VCRW3-v0"
ENTRY_POINT = "vcrw_mj.gym.env:VCRW3Env"


def register_envs() -> None:
    """Register the environments once (idempotent)."""
    import gymnasium
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT)
