"""Uneven ground in the exact solver, checked against what must hold whatever the
numerics: a straight incline is a steeper flat slope, a held foot stays where it
landed on the profile, lift-off is the normal force along the surface reaching zero,
and sigma = 0 is the flat slope bit for bit. The cross-validation against MuJoCo on
seeded profiles is the last test."""
from __future__ import annotations

import math

import numpy as np
import pytest

from reference_solver import engine
from reference_solver.geometry import SPOKES, feet
from reference_solver.params import make_params
from reference_solver.terrain import RoughSpec, parse_terrain

DELTA = 0.03          # the incline's extra angle [rad]


def _incline(tmp_path, delta=DELTA):
    """A profile that is a straight line falling at angle delta in the slope frame."""
    x = np.linspace(-2.0, 40.0, 43)
    path = tmp_path / "incline.csv"
    path.write_text("x,z\n" + "".join(f"{a!r},{-math.tan(delta) * a!r}\n"
                                      for a in x.tolist()))
    return parse_terrain(f"file:{path}")


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_a_straight_incline_is_a_steeper_slope(tmp_path, model):
    p = make_params(model)
    on_line = engine.simulate(model, p, 25.0, terrain=_incline(tmp_path))
    flat = engine.simulate(model, p.with_values(slope=p.slope + DELTA), 25.0)
    assert on_line.failure is None and flat.failure is None
    # both converge to the same gait from different starts: compare the last steps
    T_line = np.array([s.T for s in on_line.steps[-5:]])
    T_flat = np.array([s.T for s in flat.steps[-5:]])
    np.testing.assert_allclose(T_line, T_flat.mean(), rtol=1e-7)
    # step length along x is the step along the incline times cos(delta)
    S_line = np.mean([s.S for s in on_line.steps[-5:]])
    S_flat = np.mean([s.S for s in flat.steps[-5:]])
    assert S_line == pytest.approx(S_flat * math.cos(DELTA), rel=1e-7)
    # the peak normal force along the surface is the flat slope's normal force (to the
    # accuracy of the peak's interpolation between integration steps, about 1e-5)
    N_line = np.mean([s.peak_normal_force for s in on_line.steps[-5:]])
    N_flat = np.mean([s.peak_normal_force for s in flat.steps[-5:]])
    assert N_line == pytest.approx(N_flat, rel=1e-4)


def test_held_feet_stay_where_they_landed_and_leave_at_zero_normal_force():
    p = make_params("vcrw2")
    run = engine.simulate("vcrw2", p, 10.0, terrain=RoughSpec(0.004, 0.1, 2))
    assert run.failure is None and len(run.steps) >= 15
    tr, prof = run.trajectory, run.terrain
    ft = feet(tr.q, p)                                  # (N, 8, 2)
    down = np.linalg.norm(tr.foot_force, axis=2) > 0    # samples a foot is held
    checked = 0
    for k in range(8):
        idx = np.flatnonzero(down[:, k])
        if len(idx) == 0:
            continue
        # runs of consecutive held samples: one stance each
        for run_idx in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
            xz = ft[run_idx, k]
            assert np.ptp(xz[:, 0]) < 1e-9 and np.ptp(xz[:, 1]) < 1e-9   # pinned
            assert abs(xz[0, 1] - prof.height(xz[0, 0])) < 1e-9           # on the ground
            checked += 1
    assert checked >= 15
    # at a rear foot's lift-off the normal force along the surface is zero, while its
    # z component is not (the surface is tilted there)
    lifts = [e for e in tr.events if e.kind == "liftoff" and e.detail == "rear foot"]
    assert len(lifts) >= 10
    for ev in lifts:
        i = int(np.flatnonzero(tr.t == ev.t)[0])         # the event's sample
        k = SPOKES.index(ev.spoke)
        lx, lz = tr.foot_force[i, k]
        s = float(prof.slope(ft[i, k, 0]))
        normal = (lz - s * lx) / math.hypot(1.0, s)
        assert abs(normal) < 1e-6 * p.total_mass("vcrw2") * p.g
        assert abs(s) > 1e-3 and abs(lz) > 1e-4


def test_sigma_zero_is_the_flat_slope_bit_for_bit():
    p = make_params("vcrw1")
    flat = engine.simulate("vcrw1", p, 5.0)
    zero = engine.simulate("vcrw1", p, 5.0, terrain=RoughSpec(0.0, 0.1, 3))
    for name in ("t", "q", "qd", "foot_force", "spring_length", "spring_force"):
        assert np.array_equal(getattr(flat.trajectory, name), getattr(zero.trajectory, name))
    assert [s.to_json() for s in flat.steps] == [s.to_json() for s in zero.steps]


def test_both_engines_agree_on_seeded_profiles():
    """vcrw validate's rough-ground rows, on three profiles: the same outcome and step
    periods within 2 % over the first ten steps."""
    from vcrw_mj.studies import terrain_validate as tv
    rs = tv.rows(models=("vcrw2",), seeds=(0, 1, 2), duration=10.0)
    for r in rs:
        assert tv.outcome(r.ref) == tv.outcome(r.mj)
        assert r.error is not None and r.error <= tv.PERIOD_TOL
