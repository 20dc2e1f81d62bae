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


def test_ground_built_as_the_walk_goes_is_the_whole_ground_bit_for_bit():
    """MFPT trials build their rough ground as they walk (terrain.GroundAhead): the
    same knots as the profile built for all their steps at once, so the same walks
    to the last bit, whether a trial fails early or walks past several extensions."""
    from reference_solver.dynamics import build_system
    from reference_solver.geometry import default_start
    from reference_solver.hybrid import STEP_TIMEOUT, walk
    from reference_solver.terrain import GroundAhead, ground, lift_onto
    from reference_solver.trials import TRIAL_OPTIONS, trials
    p = make_params("vcrw2")
    max_steps = 80
    specs = [RoughSpec(0.006, 0.1, seed) for seed in (2, 3, 6)]
    runs = trials("vcrw2", [p] * len(specs), specs, max_steps)
    assert max(len(r.steps) for r in runs) >= 50      # past several extensions
    for spec, run in zip(specs, runs):
        whole = ground(spec, p.L, steps=max_steps)
        q, qd = default_start("vcrw2", p)
        q = lift_onto(whole, q, feet(q, p))
        r = walk(build_system("vcrw2", p), p, q, qd, contacts=[(0, float(feet(q, p)[0, 0]))],
                 lead=0, t_end=(max_steps + 2) * STEP_TIMEOUT, stop_after=max_steps + 1,
                 opts=TRIAL_OPTIONS, terrain=whole)
        assert [s.to_json() for s in run.steps] == [s.to_json() for s in r.steps[:max_steps]]
        assert (run.failure is None) == (len(r.steps) >= max_steps)
        if run.failure is not None:
            assert run.failure.to_json() == r.failure.to_json()
    # the profile grows from the start, knot for knot the whole one's, up to all of it
    spec = specs[0]
    whole = ground(spec, p.L, steps=max_steps)
    ahead = GroundAhead(spec, p.L, max_steps)
    first = ahead.profile
    assert first.x[0] == whole.x[0] and first.x[-1] < whole.x[-1] / 4
    grown = ahead.reach(first.x[-1] - ahead.margin + 0.5)
    assert grown.x[-1] > first.x[-1] and ahead.reach(grown.x[-1] - ahead.margin - 0.01) is grown
    # knots farther than the bump reach from a profile's end are the whole one's
    inner = first.x < first.x[-1] - 8 * spec.corr
    assert np.array_equal(first.z[inner], whole.z[:len(first.x)][inner])
    assert np.array_equal(first.dz[inner], whole.dz[:len(first.x)][inner])
    full = ahead.reach(1e9)
    assert np.array_equal(full.x, whole.x) and np.array_equal(full.z, whole.z)


def test_both_engines_agree_on_seeded_profiles():
    """vcrw validate's rough-ground rows, on three profiles: the same outcome and step
    periods within 2 % over the first ten steps."""
    from vcrw_mj.studies import terrain_validate as tv
    rs = tv.rows(models=("vcrw2",), seeds=(0, 1, 2), duration=10.0)
    for r in rs:
        assert tv.outcome(r.ref) == tv.outcome(r.mj)
        assert r.error is not None and r.error <= tv.PERIOD_TOL
