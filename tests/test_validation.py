"""MuJoCo against the exact reference on a small grid, with the tolerances of
vcrw_mj.studies.validate (1 % at Table I, 2 % elsewhere). MuJoCo walks WARMUP_S here rather
than 100 s: with Floquet multipliers near 0.6 the start has decayed to 1e-9 by then."""
import pytest

from vcrw_mj.studies import validate as V
from vcrw_mj.engine.contact import DEFAULT

WARMUP_S = 20.0

pytest.importorskip("reference_solver.engine")


@pytest.fixture(scope="module")
def rows():
    return V.compare(V.points(quick=True), warmup=WARMUP_S, nthread=2)


def test_small_grid_within_tolerance(rows):
    table = V.format_table(rows, DEFAULT)
    assert len(rows) == 6
    for r in rows:
        assert r.ref.failure is None and r.mj.failure is None, table
        assert r.verdict[0], table
    assert {r.tol for r in rows} == {V.TABLE_I_TOL, V.GRID_TOL}


def test_table_reports_disagreement_on_existence(rows):
    """A row where only one engine walks fails and says which."""
    r = rows[0]
    fake = V.Row(r.model, r.p, r.tol, r.ref, type(r.mj)(**{**vars(r.mj), "steps": []}))
    from reference_solver.records import Failure
    fake.mj.failure = Failure("stopped", 1.0, 0)
    ok, text = fake.verdict
    assert not ok and "only reference walks" in text
    assert "only reference walks" in V.format_table([fake], DEFAULT)
