"""A parameter study through the Python API: how the spring stiffness k changes
VCRW2's exact gait (step period, speed, stability), drawn to a figure.

    python examples/parameter_study.py [OUT_DIR]

Each point is one call of ``vcrw_mj.gait`` (the exact limit cycle, well under a
second). For a large grid, resumable and on many cores, use ``vcrw_mj.sweep``.
"""
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import vcrw_mj  # noqa: E402

out_dir = sys.argv[1] if len(sys.argv) > 1 else "."
os.makedirs(out_dir, exist_ok=True)
stiffness = [100, 150, 200, 300, 400, 600]          # N/m; Table I has 200

rows = []
for k in stiffness:
    g = vcrw_mj.gait("vcrw2", k=k)
    if g.failure is not None:
        print(f"k = {k:5.0f} N/m: no gait ({g.failure.reason})")
        continue
    rows.append((k, g.step_period, g.speed, g.floquet_max))
    print(f"k = {k:5.0f} N/m: T = {g.step_period:.4f} s, V = {g.speed:.4f} m/s, "
          f"|Floquet| max = {g.floquet_max:.3f}")

k, T, V, lam = zip(*rows)
fig, axes = plt.subplots(1, 3, figsize=(10, 3), constrained_layout=True)
for ax, y, label in zip(axes, (T, V, lam), ("step period T [s]", "speed V [m/s]",
                                             "largest |Floquet multiplier|")):
    ax.plot(k, y, "o-")
    ax.set_xlabel("spring stiffness k [N/m]")
    ax.set_ylabel(label)
axes[2].axhline(1.0, color="0.5", lw=0.8, ls="--")
fig.suptitle("VCRW2 on slope 0.1 rad, exact limit cycle")
path = os.path.join(out_dir, "stiffness_study.png")
fig.savefig(path, dpi=100)
print(f"wrote {path}")
