"""Video speed on this machine: frames rendered per second at 640x480 (target: 60),
and a 10-s clip at 30 fps end to end, from a Run and from an MCAP log through
`vcrw render` (target: under 10 s). Prints one JSON object.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

from reference_solver.params import make_params  # noqa: E402
from vcrw_mj import engine  # noqa: E402
from vcrw_mj.engine import model as vm  # noqa: E402
from vcrw_mj.outputs.mcap_log import write_run  # noqa: E402
from vcrw_mj.outputs.video import FPS, HEIGHT, WIDTH, Renderer, render_run  # noqa: E402

DURATION_S = 10.0
RENDER_FRAMES = 300


def main() -> int:
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.
                            RawDescriptionHelpFormatter).parse_args()   # no options
    p = make_params("vcrw1")
    run = engine.simulate("vcrw1", p, DURATION_S)
    q = run.trajectory.q
    qpos = vm.qpos_from_paper("vcrw1", q[:: max(1, len(q) // RENDER_FRAMES)][:RENDER_FRAMES])
    r = Renderer("vcrw1", p, WIDTH, HEIGHT)
    r.frame(qpos[0], (q[0, 0], p.L), "warm-up")
    t, c = time.perf_counter(), time.process_time()
    for i, pose in enumerate(qpos):
        r.frame(pose, (q[0, 0], p.L), f"t = {i / FPS:.2f} s")
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    r.close()
    with tempfile.TemporaryDirectory() as folder:
        stats = render_run(run, os.path.join(folder, "walk.mp4"))
        log = os.path.join(folder, "run.mcap")
        write_run(run, log)
        t = time.perf_counter()
        cmd = subprocess.run([sys.executable, "-m", "vcrw_mj.cli", "render", log, "-o",
                              os.path.join(folder, "r.mp4")], capture_output=True, text=True)
        cli_s = time.perf_counter() - t
        if cmd.returncode != 0:
            print(cmd.stderr, file=sys.stderr)
            return 1
    print(json.dumps({
        "benchmark": "video", "gl": os.environ.get("MUJOCO_GL"), "cpu_count": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        "size": [WIDTH, HEIGHT], "fps": FPS,
        "render_only": {"frames": len(qpos), "frames_per_s": round(len(qpos) / wall, 1),
                        "cpu_ms_per_frame": round(1e3 * cpu / len(qpos), 2)},
        "clip_10s_from_run": {"frames": stats.frames, "total_s": round(stats.total_s, 2),
                              "render_frames_per_s": round(stats.render_fps, 1)},
        "clip_10s_vcrw_render_cli_s": round(cli_s, 2),
        "targets": {"frames_per_s": 60, "clip_total_s": 10}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
