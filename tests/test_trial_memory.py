"""MuJoCo's batched trials give their memory back: a study's worker runs batch after
batch, each compiling its own models (a height field each), so what one batch frees
must not stay with the process, or the study's peak memory grows with its trials."""
from __future__ import annotations

import subprocess
import sys

SCRIPT = """
from reference_solver.params import Params
from reference_solver.terrain import RoughSpec
from vcrw_mj.engine.trials import trials
def rss_mib():
    return int(open('/proc/self/statm').read().split()[1]) * 4096 / 2**20
p = Params()
for k in range(3):
    trials('vcrw2', [p] * 8, [RoughSpec(0.006, 0.1, s) for s in range(8 * k, 8 * k + 8)],
           200, nthread=2)
    print(rss_mib())
"""


def test_resident_memory_stays_flat_over_batches():
    # measured: 201, 207, 207 MiB trimmed; 382, 449, 492 MiB when glibc kept the freed
    # heap. The process after its third batch may hold at most 10 % more than after
    # its first.
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         check=True, timeout=600).stdout.split()
    first, *_, last = map(float, out)
    assert last <= 1.10 * first, out
