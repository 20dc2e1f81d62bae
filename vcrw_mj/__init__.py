"""MuJoCo side of vcrw: models, rollouts, gait events, control, logs, video, CLI."""
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("vcrw")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
