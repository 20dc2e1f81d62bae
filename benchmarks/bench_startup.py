"""Start-up cost of the command line, as whole processes (JSON on stdout).

- version_s: ``vcrw --version`` (target: at most 0.2 s);
- gait_vcrw2_s: ``vcrw gait vcrw2``, the exact limit cycle, with a warm compile cache
  (target: at most 0.8 s);
- import_vcrw_mj_s: ``python -c "import vcrw_mj"``, for comparison.

Each figure is the median of REPEATS runs after one warm-up run (which fills numba's
cache if it is cold). Ratios between them are meaningful on a busy machine; absolute
times are not.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

REPEATS = 7
BIN = os.path.join(os.path.dirname(sys.executable), "vcrw")


def _median_s(cmd: list[str]) -> float:
    subprocess.run(cmd, check=True, capture_output=True)          # warm-up
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.
                            RawDescriptionHelpFormatter).parse_args()   # no options
    out = {"benchmark": "startup", "repeats": REPEATS,
           "version_s": _median_s([BIN, "--version"]),
           "gait_vcrw2_s": _median_s([BIN, "gait", "vcrw2"]),
           "import_vcrw_mj_s": _median_s([sys.executable, "-c", "import vcrw_mj"]),
           "python_s": _median_s([sys.executable, "-c", "pass"])}
    out["targets"] = {"version_s": 0.2, "gait_vcrw2_s": 0.8}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
