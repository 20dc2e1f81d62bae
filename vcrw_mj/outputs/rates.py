"""The rates a log is written at (vcrw_mj.outputs.mcap_log), in a module of their own
so that the command line's help and the API can name them without loading numpy."""
from __future__ import annotations

import math

from reference_solver.errors import InputError

#: Rate of the dense samples that ``vcrw simulate --log`` writes [Hz] (the writer's
#: own default is every sample). 100 Hz keeps a log near 0.04 MB per simulated second
#: in either engine, a fifth of MuJoCo's every-sample size (docs/logs.md); the steps,
#: events and failure are computed from every sample whatever the rate.
LOG_RATE_HZ = 100.0
#: Rate of the per-sample JSON channels for Foxglove's plots [Hz] (the exact samples
#: are on /vcrw/samples; printing numbers is what logging costs).
PLOT_RATE_HZ = 30.0
#: Rate of the 3D-scene messages [Hz]: a video's frame rate; the exact samples are
#: on /vcrw/samples.
SCENE_RATE_HZ = 30.0


def check_rate(rate: float | None, what: str = "sample rate") -> None:
    """A rate is None (every sample) or a positive finite number of hertz."""
    number = isinstance(rate, (int, float)) and not isinstance(rate, bool)
    if rate is not None and not (number and 0 < rate < math.inf):
        raise InputError(f"{what} must be a positive number of Hz (or None for every "
                         f"sample), got {rate!r}")
