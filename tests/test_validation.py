"""MuJoCo against the exact model over the whole table ``vcrw validate`` reports (both
walkers, Coulomb friction in both engines, mu = 2 and 10: Table I, the b x slope grid,
the off-grid points), on the descriptors that are sensitive to the physics (T, V,
the energy each impact takes, |Floquet| max) rather than S alone, with the tolerances
the documentation claims written here (README "How close is MuJoCo?"), not taken from
the code under test; and a check that a 1 % error in k, c or m in one engine only is
caught. MuJoCo walks WARMUP_S rather than 100 s: with Floquet multipliers near 0.6 the
start has decayed to 1e-4 of itself after 20 steps."""
import math

import pytest

from reference_solver import engine as ref
from reference_solver.params import make_params
from reference_solver.records import Failure
from vcrw_mj import engine as mj
from vcrw_mj.engine.contact import DEFAULT
from vcrw_mj.studies import validate as V

# The claims, README "How close is MuJoCo?":
TABLE_I_TV = 0.003      # T, S and V at Table I (relative)
ELSEWHERE_TV = 0.005    # T, S and V on the grid and off it (relative)
FLOQUET = 0.05          # |Floquet| max (absolute)
IMPACT_ENERGY = 0.003   # the energy an impact takes, Table I (relative)
IMPACT_ENERGY_ELSEWHERE = 0.01
NO_GAIT_SLOPE = 0.06    # neither engine walks there (the walking band's lower edge)
# The model family's claims, docs/family.md:
FAMILY_TV = {"rw8": 0.01, "tw4": 0.02}   # T, S and V (relative)
IMPACT_ENERGY_FAMILY = 0.02               # the energy an impact takes (relative)
WARMUP_S = 20.0


@pytest.fixture(scope="module")
def rows():
    return V.compare(V.points(), warmup=WARMUP_S, nthread=2)


def _claims(row):
    """The claim each compared quantity of a row must meet: (name, error, bound)."""
    table_i = row.point.where == "Table I"
    tv = TABLE_I_TV if table_i else ELSEWHERE_TV
    e = row.errors()
    return [("T", e["T"], tv), ("V", e["V"], tv), ("S", e["S"], tv),
            ("Floquet", e["Floquet"], FLOQUET),
            ("impact energy", e["impact loss"],
             IMPACT_ENERGY if table_i else IMPACT_ENERGY_ELSEWHERE)]


@pytest.mark.slow
def test_the_whole_table_meets_the_claims(rows):
    """Every row where the exact model walks: MuJoCo walks too and meets every claim;
    at slope 0.06 neither walks; the table has its 92 rows, both friction
    coefficients, and says which law and mu each row used."""
    passive = [r for r in rows if r.point.where != "family"]
    assert len(passive) == 2 * 2 * (1 + 19 + 3)
    assert {r.point.p.mu for r in passive} == {2.0, 10.0}
    bad = []
    for r in passive:
        if r.point.p.slope == NO_GAIT_SLOPE:
            assert r.ref.failure is not None and r.mj.failure is not None, r.point
            continue
        assert r.ref.failure is None and r.mj.failure is None, (r.point, r.mj.failure)
        bad += [(r.point.model, r.point.where, r.point.p.b, r.point.p.slope, r.point.p.mu,
                 name, f"{err:+.4f}") for name, err, bound in _claims(r) if abs(err) > bound]
    assert not bad, bad
    table = V.format_table(rows, DEFAULT)
    assert "coulomb" in table and " 10 " in table


@pytest.mark.slow
def test_the_family_rows_meet_their_claims(rows):
    """rw8 and tw4 (docs/family.md): both engines walk every row, T, S and V within
    FAMILY_TV of the exact model, the energy an impact takes within IMPACT_ENERGY_FAMILY,
    |Floquet| max within FLOQUET."""
    family = [r for r in rows if r.point.where == "family"]
    assert {r.point.model for r in family} == {"rw8", "tw4"}
    bad = []
    for r in family:
        assert r.ref.failure is None and r.mj.failure is None, (r.point, r.ref.failure,
                                                                r.mj.failure)
        e = r.errors()
        tv = FAMILY_TV[r.point.model]
        bad += [(r.point.model, r.point.p.slope, k, f"{e[k]:+.4f}") for k in ("T", "S", "V")
                if abs(e[k]) > tv]
        if abs(e["impact loss"]) > IMPACT_ENERGY_FAMILY:
            bad.append((r.point.model, r.point.p.slope, "impact energy", e["impact loss"]))
        if not abs(e.get("Floquet", math.inf)) <= FLOQUET:
            bad.append((r.point.model, r.point.p.slope, "Floquet", e.get("Floquet")))
    assert not bad, bad


@pytest.fixture(scope="module")
def table_i():
    """Both walkers at Table I, mu = 2: the exact cycle and MuJoCo's gait."""
    out = {}
    for model in V.MODELS:
        p = make_params(model)
        out[model] = (p, ref.gait(model, p, "cycle", friction=V.FRICTION),
                      mj.gait_batch(model, [p], nthread=1, warmup=WARMUP_S)[0])
    return out


def _violations(cycle, g):
    e = {"T": g.step_period / cycle.step_period - 1, "V": g.speed / cycle.speed - 1,
         "impact energy": (sum(s.impact_energy_loss for s in g.steps) / len(g.steps))
         / cycle.steps[0].impact_energy_loss - 1}
    bounds = {"T": TABLE_I_TV, "V": TABLE_I_TV, "impact energy": IMPACT_ENERGY}
    return [k for k in e if abs(e[k]) > bounds[k]]


def test_table_i_meets_the_claims(table_i):
    for model, (_, cycle, g) in table_i.items():
        assert g.failure is None
        assert not _violations(cycle, g), model


@pytest.mark.parametrize("name", ["k", "c", "m"])
@pytest.mark.parametrize("factor", [1.01, 0.99])
def test_a_one_percent_error_in_one_engine_fails_validation(table_i, name, factor):
    """k, c or m off by 1 % in MuJoCo only: at Table I some claimed quantity leaves
    its tolerance (T and V for k and c, about 0.53 % per %; the impact's energy for
    m, 0.6 % per %), in one walker at least: the validation table fails."""
    found = {}
    for model, (p, cycle, _) in table_i.items():
        wrong = p.with_values(**{name: getattr(p, name) * factor})
        g = mj.gait_batch(model, [wrong], nthread=1, warmup=WARMUP_S)[0]
        assert g.failure is None
        found[model] = _violations(cycle, g)
    assert any(found.values()), found


def test_a_row_where_only_one_engine_walks_fails_and_says_which(table_i):
    p, cycle, g = table_i["vcrw2"]
    stopped = type(g)(**{**vars(g), "steps": [], "failure": Failure("stopped", 1.0, 0)})
    row = V.Row(V.Point("vcrw2", "Table I", p, V.TABLE_I_TOL), cycle, stopped)
    ok, text = row.verdict
    assert not ok and "only reference walks" in text
    assert "only reference walks" in V.format_table([row], DEFAULT)
