"""The MuJoCo engine: models built from Params, rollouts, gait events, VCRW3's control.

The same interface and records as ``reference_solver.engine``:
``gait(model, p, method)``, ``simulate(model, p, duration)`` and, for many parameter
sets on MuJoCo's threads, ``gait_batch(model, params_list)``; ``drop(model, p, height)``
the drop test. They load on first use
(PEP 562), so that ``vcrw_mj.engine.contact`` can be read without importing MuJoCo's
rollouts.
"""
__all__ = ["ENGINE", "GAIT_STEPS", "GAIT_WARMUP_S", "PERIOD_RTOL", "drop", "gait",
           "gait_batch", "simulate"]


def __getattr__(name: str):
    if name == "drop":              # the drop test (vcrw_mj.engine.drop_test)
        from .drop_test import drop
        return drop
    if name in __all__:
        from . import runs
        return getattr(runs, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
