"""A virtual X display (Xvfb) for the tests that open windows, and a screenshot of it."""
from __future__ import annotations

import contextlib
import os
import shutil
import subprocess

import numpy as np

#: Size of the virtual screen [px].
SCREEN = (1280, 800)


@contextlib.contextmanager
def xvfb():
    """Start Xvfb on a free display number; yields its DISPLAY string (":N")."""
    exe = shutil.which("Xvfb")
    assert exe, "Xvfb is not installed (.ci/run installs it: apt-get install xvfb)"
    read, write = os.pipe()
    proc = subprocess.Popen([exe, "-displayfd", str(write), "-screen", "0",
                             f"{SCREEN[0]}x{SCREEN[1]}x24", "-nolisten", "tcp"],
                            pass_fds=(write,), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    os.close(write)
    try:
        with os.fdopen(read) as f:
            number = f.readline().strip()
        assert number, "Xvfb did not start"
        yield f":{number}"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def screenshot(display: str) -> np.ndarray:
    """The whole screen as an (H, W, 3) uint8 array."""
    from PIL import ImageGrab
    return np.asarray(ImageGrab.grab(xdisplay=display).convert("RGB"))


def walker_on_sky(rgb: np.ndarray) -> dict[str, int]:
    """Pixel counts that tell a drawn scene from a blank or black one: sky (the scene's
    blue gradient), frame 2's orange limbs and frame 1's blue ones (models/*.xml)."""
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    return {"sky": int(((b > 180) & (b > r + 25) & (g > 120)).sum()),
            "orange": int(((r > 150) & (g < 110) & (b < 80)).sum()),
            "blue": int(((b > 130) & (r < 80) & (g < 130)).sum())}
