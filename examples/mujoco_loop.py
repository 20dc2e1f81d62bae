"""The MJCF model in your own MuJoCo loop: load models/vcrw2.xml with plain MuJoCo,
reset it to its keyframe ``start`` (the default start), step it with ``mj_step`` and
read the foot forces by name.

    python examples/mujoco_loop.py

The file stands alone: Table I, the slope 0.1 rad and the project's contact settings
are in it. To change a parameter, build the model from Params instead
(``vcrw_mj.engine.model.build("vcrw2", vcrw_mj.params("vcrw2", k=250))``): it is an
ordinary ``mujoco.MjModel`` too.
"""
from pathlib import Path

import mujoco
import numpy as np

from reference_solver.geometry import SPOKES
from vcrw_mj.engine.names import Layout

path = Path(__file__).resolve().parents[1] / "models" / "vcrw2.xml"
m = mujoco.MjModel.from_xml_path(str(path))
d = mujoco.MjData(m)
mujoco.mj_resetDataKeyframe(m, d, m.key("start").id)
layout = Layout.of("vcrw2", m)                        # named sensors, no raw indices

stance = 0                                            # foot 1A stands at the start
touchdowns = []
while d.time < 10.0:
    mujoco.mj_step(m, d)
    nxt = (stance + 1) % 8                            # the next spoke in the ring
    if layout.foot_force(d, SPOKES[nxt])[1] > 1.0:    # its normal force above 1 N
        stance = nxt
        touchdowns.append(d.time)

T = np.diff(touchdowns)
com_x = float(np.sum(m.body_mass[:, None] * d.xipos, axis=0)[0] / m.body_mass.sum())
print(f"after {d.time:.1f} s: centre of mass at x = {com_x:.3f} m (world frame), "
      f"{len(touchdowns)} touchdowns, standing on {SPOKES[stance]}")
print(f"step period over the last five steps: {T[-5:].mean():.4f} s")
