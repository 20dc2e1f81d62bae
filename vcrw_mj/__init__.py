"""vcrw: the viscoelastically-combined rimless wheels in MuJoCo and in an exact solver.

The Python API (docs/python.md)::

    import vcrw_mj
    g = vcrw_mj.gait("vcrw2")                            # exact limit cycle
    m = vcrw_mj.gait("vcrw2", engine="mujoco")           # MuJoCo, paper's 100 s method
    run = vcrw_mj.simulate("vcrw1", 20.0, engine="mujoco", k=300)
    vcrw_mj.sweep("vcrw2", "sweep.csv", b=[0.2, 0.25], slope="0.08:0.16:5")
    vcrw_mj.validate().passed

Importing the package is cheap: MuJoCo, numba, Dask, matplotlib and Foxglove load
only when a call needs them. Rooms: ``engine`` (MuJoCo), ``outputs`` (logs, videos),
``studies`` (sweeps, validation, figures, demo), ``cli`` (the ``vcrw`` command).
"""
from reference_solver.errors import InputError, ParameterError
from reference_solver.params import Params
from reference_solver.records import Event, Failure, GaitResult, Run, Step, Trajectory

from .api import drop, drop_study, family, gait, params, simulate, sweep, validate
from .version import __version__

__all__ = ["Event", "Failure", "GaitResult", "InputError", "ParameterError", "Params",
           "Run", "Step", "Trajectory", "__version__", "drop", "drop_study", "family",
           "gait", "params", "simulate", "sweep", "validate"]
