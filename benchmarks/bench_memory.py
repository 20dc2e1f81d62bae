"""Peak memory of a logged walk against its duration, both engines (targets: peak RSS
at 60 s and at 3600 s within 20 % of each other, and below 400 MB).

Runs ``vcrw simulate vcrw2 --engine E --duration D --log FILE`` (the defaults: dense
samples at the default --log-rate, streamed to the log as they are simulated) as a
child process for each engine and duration, and reads the child's own peak resident
memory (os.wait4). Also the log's size per simulated second and the wall time.
Prints one JSON object.

``python benchmarks/bench_memory.py [--durations 60,3600] [--engines mujoco,reference]``
(the hour of MuJoCo takes a few minutes).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

VCRW = Path(sys.executable).with_name("vcrw")
MODEL = "vcrw2"


def peak(engine: str, duration: float, folder: str) -> dict:
    log = os.path.join(folder, f"{engine}-{duration:g}.mcap")
    t = time.perf_counter()
    proc = subprocess.Popen([str(VCRW), "simulate", MODEL, "--engine", engine,
                             "--duration", f"{duration:g}", "--log", log],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env={**os.environ, "VCRW_PROGRESS": "0"})
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    err = proc.stderr.read().decode()
    if os.waitstatus_to_exitcode(status) not in (0, 3):
        raise RuntimeError(f"vcrw simulate failed: {err.strip()}")
    size = os.path.getsize(log)
    os.remove(log)
    return {"engine": engine, "duration_s": duration, "peak_rss_mb": round(usage.ru_maxrss / 1024, 1),
            "log_mb_per_simulated_s": round(size / 1e6 / duration, 4),
            "wall_s": round(wall, 1)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--durations", default="60,3600")
    ap.add_argument("--engines", default="mujoco,reference")
    args = ap.parse_args()
    durations = [float(d) for d in args.durations.split(",")]
    results = []
    with tempfile.TemporaryDirectory() as folder:
        for engine in args.engines.split(","):
            rows = [peak(engine, d, folder) for d in durations]
            lo, hi = min(r["peak_rss_mb"] for r in rows), max(r["peak_rss_mb"] for r in rows)
            results.append({"engine": engine, "runs": rows,
                            "peak_ratio_longest_to_shortest": round(
                                rows[-1]["peak_rss_mb"] / rows[0]["peak_rss_mb"], 3),
                            "flat_within_20_percent": hi <= 1.2 * lo,
                            "below_400_mb": hi < 400})
    print(json.dumps({"benchmark": "memory", "model": MODEL, "cpu_count": os.cpu_count(),
                      "load_average_1min": os.getloadavg()[0], "results": results}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
