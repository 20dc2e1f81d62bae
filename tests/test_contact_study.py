"""The contact study behind docs/contact_settings.md: its front says which settings keep
within vcrw validate's tolerances, and its throughput is walking steps per core-second
of the walks it measured."""
from __future__ import annotations

import math

import pytest

from reference_solver.params import make_params
from vcrw_mj.engine.contact import DEFAULT
from vcrw_mj.studies import contact_study as cs
from vcrw_mj.studies.validate import GRID_TOL, TABLE_I_TOL


def _measure(table_i: float, off_grid: float) -> cs.Measure:
    return cs.Measure(DEFAULT, [("vcrw1", "Table I", table_i, 0.0),
                                ("vcrw2", "off-grid", 0.0, off_grid)],
                      steps_per_s=800.0, cpu_ms_per_s=20.0, walking_per_core_s=100.0)


@pytest.mark.parametrize("table_i, off_grid, within", [
    (TABLE_I_TOL, -GRID_TOL, True),                 # at the tolerances: within
    (TABLE_I_TOL * 1.01, 0.0, False),
    (0.0, -GRID_TOL * 1.01, False),                 # the sign does not matter
    (math.nan, 0.0, False),                         # a walk that failed
])
def test_within_validation_is_validate_s_tolerances(table_i, off_grid, within):
    assert _measure(table_i, off_grid).within_validation is within


def test_throughput_is_walking_steps_per_cpu_second():
    """Walking steps per core-second times CPU seconds per simulated second is walking
    steps per simulated second, 1/T of the gait (within 5 %: the start's first steps
    are not the gait's)."""
    p = make_params("vcrw1").with_values(mu=2.0)
    pts = [("vcrw1", "Table I", p)]
    refs = cs.references(pts)
    r = cs.measure(DEFAULT, pts, refs, warmup=10.0)
    assert all(math.isfinite(e) and abs(e) < TABLE_I_TOL for e in r.errors[0][2:])
    per_simulated_s = r.walking_per_core_s * r.cpu_ms_per_s / 1e3
    T = refs[("vcrw1", p)].step_period
    assert per_simulated_s == pytest.approx(1 / T, rel=0.05)


def test_the_exact_solver_s_reference_line_is_its_walk():
    """Its CPU time per simulated second and its walking steps per core-second make
    1/T of VCRW2's gait (within 5 %)."""
    ms_per_s, per_core_s = cs.reference_cost()
    T = cs.references([("vcrw2", "Table I", make_params("vcrw2"))])[
        ("vcrw2", make_params("vcrw2"))].step_period
    assert ms_per_s / 1e3 * per_core_s == pytest.approx(1 / T, rel=0.05)
