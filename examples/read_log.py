"""A log read back into arrays: walk VCRW1 for 10 s, write the MCAP log, read it
back, and compute from the arrays what a plot would show.

    python examples/read_log.py [OUT_DIR]

``read_log`` returns the same ``Run`` record the engines return; its ``trajectory``
holds numpy arrays in the paper's coordinates (t, q, qd, foot forces, spring lengths
and forces). The same log opens in Foxglove (docs/foxglove.md).
"""
import os
import sys

import numpy as np

import vcrw_mj
from vcrw_mj.outputs.mcap_log import read_log, write_run

out_dir = sys.argv[1] if len(sys.argv) > 1 else "."
os.makedirs(out_dir, exist_ok=True)
log = os.path.join(out_dir, "vcrw1_walk.mcap")

write_run(vcrw_mj.simulate("vcrw1", 10.0), log)

run = read_log(log)
tr = run.trajectory
print(f"{log}: {run.model}, {run.engine} engine, {len(tr.t)} samples over "
      f"{tr.t[-1]:.2f} s, {len(run.steps)} steps")

normal = tr.foot_force[:, :, 1]                      # (N, 8): normal force per foot [N]
feet_down = (normal > 0).sum(axis=1)
print(f"double support {np.mean(feet_down == 2):.1%} of the samples")
print(f"largest foot force {normal.max():.1f} N; spring tension "
      f"{tr.spring_force.min():.1f} .. {tr.spring_force.max():.1f} N")

T = np.array([s.T for s in run.steps])
print(f"step periods: first {T[0]:.4f} s, last {T[-1]:.4f} s")

table = os.path.join(out_dir, "vcrw1_theta1.csv")
np.savetxt(table, np.column_stack([tr.t, tr.q[:, 2], tr.qd[:, 2]]), delimiter=",",
           header="t [s],theta1 [rad],theta1' [rad/s]", comments="")
print(f"wrote {table}")
