"""The compiled-code cache never serves stale physics (reference_solver/jit.py).

numba inlines every compiled callee into its caller's cached library, so an edit of
dynamics.py must also invalidate release.py's cached ``released_lift`` (which calls
``dynamics.accel``). A copy of the package runs in subprocesses with its own cache
folder: cold, warm (the cache is used), then warm again after the spring law in the
copy's dynamics.py is made 1 % stiffer; the result must then equal the unedited
package's result with k x 1.01, to rounding.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import reference_solver

#: The spring law's stiffness term in dynamics.py, and the same term 1 % stiffer.
SPRING_TERM = "f = sp_k[j] * (ln - sp_L0[j])"
STIFFER = "f = 1.01 * sp_k[j] * (ln - sp_L0[j])"

#: Released-foot lift of a double-support state of VCRW2 (Table I, and k x 1.01), with
#: the compiled function's cache statistics.
PROBE = """
import json, math
import numpy as np
from reference_solver import release
from reference_solver.cycle import section_state
from reference_solver.dynamics import build_system
from reference_solver.params import make_params
z = [0.3, -0.45, -1.1, -1.9, 0.23, -1.8, -1.6, -2.0, -1.7]
out = {}
k0 = make_params("vcrw2").k
for name, k in (("table_i", k0), ("stiffer", k0 * 1.01)):
    p = make_params("vcrw2", k=k)
    sys = build_system("vcrw2", p)
    q, qd = section_state("vcrw2", p, z)
    con = sys.constraints([(0, 0.0), (1, z[4])])
    out[name] = release.released_lift(np.concatenate([q, qd]), 12, sys.sysa, con, 0)
st = release.released_lift.stats
out["hits"], out["misses"] = sum(st.cache_hits.values()), sum(st.cache_misses.values())
print(json.dumps(out))
"""


def _probe(pkg: Path, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(pkg), "NUMBA_CACHE_DIR": str(cache)}
    r = subprocess.run([sys.executable, "-c", PROBE], cwd=pkg, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_an_edit_of_dynamics_recompiles_its_callers(tmp_path):
    pkg = tmp_path / "pkg"
    shutil.copytree(Path(reference_solver.__file__).parent, pkg / "reference_solver",
                    ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "numba_cache"
    cold = _probe(pkg, cache)
    warm = _probe(pkg, cache)
    assert warm["hits"] > 0 and warm["misses"] == 0, warm     # the cache is in use
    assert warm["table_i"] == cold["table_i"]
    assert warm["stiffer"] != warm["table_i"]                  # the probe sees k
    dynamics = pkg / "reference_solver" / "dynamics.py"
    text = dynamics.read_text()
    assert text.count(SPRING_TERM) == 1, "the spring law moved: update SPRING_TERM"
    dynamics.write_text(text.replace(SPRING_TERM, STIFFER))
    edited = _probe(pkg, cache)
    assert edited["table_i"] == pytest.approx(cold["stiffer"], rel=1e-12, abs=1e-12)
    assert edited["hits"] == 0                                 # recompiled, not loaded


def test_the_integrators_fast_path_is_in_the_cache_key(tmp_path):
    """reduced.py's right-hand side is inlined into integrator.run_phase's cached
    library: an edit of it must change the digest that stamps every cached function."""
    from reference_solver.jit import SOURCE_DIGEST, source_digest
    pkg = tmp_path / "reference_solver"
    shutil.copytree(Path(reference_solver.__file__).parent, pkg,
                    ignore=shutil.ignore_patterns("__pycache__"))
    assert source_digest(pkg) == SOURCE_DIGEST
    reduced = pkg / "reduced.py"
    reduced.write_text(reduced.read_text() + "\n# an edit\n")
    assert source_digest(pkg) != SOURCE_DIGEST
