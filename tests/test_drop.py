"""The drop test: exact impulses and energies against the rigid-body derivation, MuJoCo
beside them, and the commands' outputs and one-line errors.

Released with theta1 = 0, every model lands on foot 1A, straight below its centre,
at v = sqrt(2 g H). The impact stops exactly the bodies the foot is joined to: rw8's
wheel (4 m), VCRW1's and VCRW2's frame 1 (2 m: limb 3 is pinned at the centre that
stops), tw4's limb 1 (m). So the floor's impulse is n m v and the impact takes n/4 of
the kinetic energy, n = 4, 2, 2, 1.
"""
import csv
import json
import math
import subprocess
import sys

import pytest

from reference_solver.drop_test import drop
from reference_solver.params import make_params

LANDING = {"rw8": 4, "vcrw1": 2, "vcrw2": 2, "tw4": 1}


@pytest.mark.parametrize("model", list(LANDING))
@pytest.mark.parametrize("height", [0.1, 0.4])
def test_exact_impulse_and_energy(model, height):
    p = make_params(model, slope=0.0)
    r = drop(model, p, height)
    v = math.sqrt(2 * p.g * height)
    n = LANDING[model]
    assert r.landing_foot == "1A"
    assert r.impact_speed == pytest.approx(v, rel=1e-7)
    assert r.impulse[1] == pytest.approx(n * p.m * v, rel=1e-7)
    assert abs(r.impulse[0]) < 1e-9
    assert r.kinetic_energy == pytest.approx(4 * p.m * p.g * height, rel=1e-7)
    assert r.energy_impact == pytest.approx(n / 4 * r.kinetic_energy, rel=1e-7)
    moved = [i for i, j in enumerate(r.limb_impulse) if j > 1e-9]
    assert len(moved) == {4: 4, 2: 2, 1: 1}[n]
    if model == "rw8":
        assert r.peak_spring_force == 0 and r.max_deformation == pytest.approx(0, abs=1e-12)
    else:   # the other frames go on falling: the springs stretch beyond the prestress
        assert r.peak_spring_force > r.spring_force_release > 0
        assert r.max_deformation > 0
        assert r.energy_damped > 0


def test_mujoco_drop_is_near_the_exact_one():
    from vcrw_mj.engine.drop_test import drop as mj_drop
    p = make_params("rw8", slope=0.0)
    exact, soft = drop("rw8", p, 0.3), mj_drop("rw8", p, 0.3)
    # the walker's change of momentum over 10 contact time constants: the exact impulse
    # and the over-damped contact's rebound, unfinished by then (+2.9 % at mj-contact-3,
    # drop_test.IMPULSE_TIMECONSTS; docs/family.md claims 4 %)
    assert soft.impulse[1] == pytest.approx(exact.impulse[1], rel=0.04)
    assert soft.energy_impact == pytest.approx(exact.energy_impact, rel=0.03)
    assert soft.peak_contact_force > exact.impulse[1] / (10 * soft.contact["timeconst"])
    p2 = make_params("vcrw1", slope=0.0)
    e2, s2 = drop("vcrw1", p2, 0.1), mj_drop("vcrw1", p2, 0.1)
    assert s2.peak_spring_force == pytest.approx(e2.peak_spring_force, rel=0.1)
    assert s2.max_deformation == pytest.approx(e2.max_deformation, rel=0.05)


def _vcrw(*args):
    return subprocess.run([sys.executable, "-m", "vcrw_mj", *args], capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("args, needle", [
    (["drop", "vcrw3", "--height", "0.1"], "invalid choice"),
    (["drop", "tw4", "--height", "-0.2"], "--height must be positive"),
    (["drop", "tw4", "--height", "abc"], "not a number"),
    (["drop", "rw8", "--height", "0.1", "--set", "k=100"], "no spring-dampers"),
    (["drop", "tw4", "--height", "0.1", "--set", "slope=0.1"], "level ground"),
    (["drop", "tw4", "--height", "0.1", "--spin", "-1"], "--spin"),
    (["gait", "tw4", "--set", "L5=0.2"], "applies only to vcrw3"),
    (["gait", "rw8", "--set", "c=1"], "no spring-dampers"),
    (["family", "--out", "/dev/null/x", "--slope", "0.1"], "cannot create"),
    (["family", "--out", "/tmp", "--slope", "0.1:0.2:x"], "must be an integer"),
])
def test_bad_input_is_one_line_and_exit_2(args, needle):
    r = _vcrw(*args)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr


def test_drop_json_and_table(tmp_path):
    r = _vcrw("drop", "tw4", "--height", "0.2", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["model"] == "tw4" and d["engine"] == "reference"
    assert d["impulse"][1] == pytest.approx(math.sqrt(2 * 9.81 * 0.2), rel=1e-7)
    out = tmp_path / "drops.csv"
    r = _vcrw("drop", "vcrw2", "--height", "0.1,0.2", "--engine", "reference",
              "--out", str(out))
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.open()))
    assert [float(x["height"]) for x in rows] == [0.1, 0.2]
    assert (tmp_path / "drops.png").stat().st_size > 0
    r = _vcrw("drop", "vcrw2", "--height", "0.1,0.2", "--engine", "reference",
              "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert [x["height"] for x in d["drops"]] == [0.1, 0.2] and str(out) in d["paths"]


@pytest.mark.parametrize("height", ["-1", "0"])
def test_family_checks_the_drop_heights_before_writing(tmp_path, height):
    """A bad --height is found before the comparison runs: the folder's old table
    stays, and nothing is added."""
    (tmp_path / "family.csv").write_text("old\n")
    r = _vcrw("family", "--out", str(tmp_path), "--slope", "0.1", "--height", height)
    assert r.returncode == 2 and "--height must be positive" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["family.csv"]
    assert (tmp_path / "family.csv").read_text() == "old\n"


def test_family_writes_its_tables_and_figures_with_every_model(tmp_path):
    """``vcrw family``: a row per model and slope, rw8's from the reference's limit
    cycle at its closed form; the drop table has every model in both engines."""
    from reference_solver.params import make_params
    from reference_solver.rimless import fixed_point
    r = _vcrw("family", "--out", str(tmp_path), "--slope", "0.08,0.1", "--height", "0.1")
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((tmp_path / "family.csv").open()))
    assert [(x["model"], float(x["slope"])) for x in rows] == [
        (m, s) for m in ("rw8", "vcrw1", "vcrw2", "tw4") for s in (0.08, 0.1)]
    assert all(x["status"] == "walking" for x in rows)
    for x in rows[:2]:
        g = fixed_point(make_params("rw8", slope=float(x["slope"])))
        assert float(x["T"]) == pytest.approx(g.step_period, rel=1e-6)
        assert float(x["impulse"]) == pytest.approx(g.impulse, rel=1e-6)
        assert float(x["ke_lost_fraction"]) == pytest.approx(g.energy_loss_fraction, rel=1e-6)
    drops = list(csv.DictReader((tmp_path / "drop.csv").open()))
    assert {(x["model"], x["engine"]) for x in drops} == {
        (m, e) for m in ("rw8", "vcrw1", "vcrw2", "tw4") for e in ("reference", "mujoco")}
    for name in ("family.png", "family.pdf", "drop.png", "drop.pdf", "family_edges.csv"):
        assert (tmp_path / name).stat().st_size > 0
    assert "rw8" in r.stdout
