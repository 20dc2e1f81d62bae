"""The MJCF model in your own MuJoCo loop: build VCRW2 with the package's
parameters, start it from the default start, and step it with plain ``mj_step``,
reading the foot forces by name.

    python examples/mujoco_loop.py

``build`` returns an ordinary ``mujoco.MjModel`` (models/vcrw2.xml with every value
of ``Params`` and the contact settings applied), so anything MuJoCo offers works on it:
the viewer, ``mujoco.rollout``, your own controller.
"""
import mujoco
import numpy as np

import vcrw_mj
from reference_solver.geometry import SPOKES, default_start
from vcrw_mj.engine.model import build, paper_from_state, set_paper_state
from vcrw_mj.engine.names import Layout

p = vcrw_mj.params("vcrw2", k=250)                   # Table I with a stiffer spring
m = build("vcrw2", p)
d = mujoco.MjData(m)
set_paper_state("vcrw2", m, d, *default_start("vcrw2", p))
layout = Layout.of("vcrw2", m)

stance = 0                                            # foot 1A stands at the start
touchdowns = []
while d.time < 10.0:
    mujoco.mj_step(m, d)
    nxt = (stance + 1) % 8                            # the next spoke in the ring
    if layout.foot_force(d, SPOKES[nxt])[1] > 1.0:    # its normal force above 1 N
        stance = nxt
        touchdowns.append(d.time)

q, _ = paper_from_state("vcrw2", m, d)
T = np.diff(touchdowns)
print(f"after {d.time:.1f} s: centre of frame 1 at x = {q[0]:.3f} m, "
      f"{len(touchdowns)} touchdowns, standing on {SPOKES[stance]}")
print(f"step period over the last five steps: {T[-5:].mean():.4f} s")
