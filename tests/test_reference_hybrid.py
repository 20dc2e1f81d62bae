"""The hybrid walker: energy in continuous phases, impacts, drift, failures, flags."""
import numpy as np
import pytest

from reference_solver import engine
from reference_solver.cycle import find_cycle, section_state
from reference_solver.dynamics import apply_impact, build_system, mechanical_energy
from reference_solver.geometry import default_start, feet
from reference_solver.hybrid import Options, walk
from reference_solver.params import make_params
from reference_solver.records import FAILURE_REASONS, STEP_FLAGS

TIGHT = Options(rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_energy_is_conserved_without_dampers_in_single_and_double_support(model):
    p = make_params(model, c=0.0)
    sys = build_system(model, p)
    q, qd = default_start(model, p)
    # single support on 1A until before the first touchdown (about 0.15 s with c = 0)
    r = walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0, t_end=0.12, opts=TIGHT, record=True)
    assert r.failure is None and not r.touchdowns
    e = [mechanical_energy(sys, a, b) for a, b in zip(r.samples["q"], r.samples["qd"])]
    assert np.ptp(e) / abs(e[0]) < 1e-9
    # double support on 1A and 2A from a touchdown state, shorter than the DLS
    c = find_cycle(model, make_params(model))
    q, qd = section_state(model, p, c.z)
    r = walk(sys, p, q, qd, contacts=[(0, 0.0), (1, float(c.z[-5 if model == "vcrw2" else 2]))],
             lead=1, t_end=0.005, opts=TIGHT, record=True)
    assert r.failure is None and len(r.samples["t"]) > 2
    e = [mechanical_energy(sys, a, b) for a, b in zip(r.samples["q"], r.samples["qd"])]
    assert np.ptp(e) / abs(e[0]) < 1e-9


@pytest.fixture(scope="module")
def long_runs():
    return {m: engine.simulate(m, make_params(m), 100.0) for m in ("vcrw1", "vcrw2")}


def test_touchdown_impact_in_a_run_matches_the_closed_form(long_runs):
    run = long_runs["vcrw2"]
    tr = run.trajectory
    p = make_params("vcrw2")
    sys = build_system("vcrw2", p)
    td = [e for e in tr.events if e.kind == "touchdown"][3]
    rows = np.flatnonzero(tr.t == td.t)
    pre, post = rows[0], rows[-1]
    q, qm, qp = tr.q[pre], tr.qd[pre], tr.qd[post]
    f = feet(q, p)
    stance = [k for k in range(8) if tr.foot_force[pre, k, 1] != 0]
    k_new = ["1A", "2A", "3A", "4A", "1B", "2B", "3B", "4B"].index(td.spoke)
    contacts = [(stance[0], f[stance[0], 0]), (k_new, f[k_new, 0])]
    qd_plus, imp = apply_impact(sys, q, qm, contacts)
    assert np.max(np.abs(qd_plus - qp)) < 1e-12
    M = 1 / sys.minv
    loss = 0.5 * (np.sum(M * qm ** 2) - np.sum(M * qp ** 2))
    assert loss > 0 and abs(loss - 0.5 * np.sum(M * (qm - qp) ** 2)) < 1e-12
    # the standing frame (the one holding the rear foot) is untouched
    limb = stance[0] % 4
    frame = [limb, (limb + 2) % 4]
    idx = [3 * b + j for b in frame for j in range(3)]
    assert np.max(np.abs(qm[idx] - qp[idx])) < 1e-12
    assert np.max(np.abs(imp[:2])) < 1e-9


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
def test_constraints_hold_to_1e_9_over_100_s(long_runs, model):
    run = long_runs[model]
    assert run.failure is None and run.duration == 100.0 and len(run.steps) > 150
    tr = run.trajectory
    p = make_params(model)
    q, qd = tr.q, tr.qd
    pins = np.concatenate([q[:, 0:2] - q[:, 6:8], q[:, 3:5] - q[:, 9:11]], axis=1)
    assert np.max(np.abs(pins)) < 1e-9
    if model == "vcrw1":
        locks = np.stack([q[:, 2] - q[:, 8], q[:, 5] - q[:, 11]], axis=1) - np.pi / 2
        assert np.max(np.abs(locks)) < 1e-9
    f = feet(q, p)
    down = tr.foot_force[:, :, 1] != 0
    assert down.any(axis=1).all()                     # no flight at slope 0.1
    assert np.max(np.abs(f[..., 1][down])) < 1e-9
    # feet in contact do not move: foot velocity along x and z
    th, w = q[:, 2::3], qd[:, 2::3]
    for k in range(8):
        b, s = k % 4, (1 if k < 4 else -1)
        vx = qd[:, 3 * b] - s * p.L * np.cos(th[:, b]) * w[:, b]
        vz = qd[:, 3 * b + 1] + s * p.L * np.sin(th[:, b]) * w[:, b]
        assert np.max(np.abs(vx[down[:, k]]), initial=0) < 1e-9
        assert np.max(np.abs(vz[down[:, k]]), initial=0) < 1e-9
    # spring outputs are filled and in tension
    assert tr.spring_force.shape == (len(tr.t), 8) and np.all(tr.spring_force.min() > 0)


def test_vcrw2_neighbour_angles_stay_near_a_quarter_pi(long_runs):
    q = long_runs["vcrw2"].trajectory.q
    th = q[:, 2::3]
    rel = np.stack([th[:, 0] - th[:, 1], th[:, 1] - th[:, 2], th[:, 2] - th[:, 3],
                    th[:, 3] - (th[:, 0] - np.pi)], axis=1)
    assert np.max(np.abs(rel - np.pi / 4)) < 0.1          # rad, about 6 degrees


@pytest.mark.parametrize("model", ["vcrw1", "vcrw2"])
@pytest.mark.parametrize("slope", [0.0, 0.01])
def test_too_shallow_slope_fails_cleanly(model, slope):
    p = make_params(model, slope=slope)
    for r in (engine.gait(model, p, "cycle"), engine.simulate(model, p, 10.0)):
        assert r.failure is not None
        assert r.failure.reason in ("stopped", "rolled_back")
        assert r.failure.detail and r.failure.contact


def test_steep_slope_flights_are_flagged_not_fatal():
    p = make_params("vcrw2", slope=0.3)
    run = engine.simulate("vcrw2", p, 3.0)
    assert run.failure is None
    assert any("flight" in s.flags for s in run.steps)
    assert all(set(s.flags) <= set(STEP_FLAGS) for s in run.steps)
    g = engine.gait("vcrw2", p, "cycle")       # the touchdown section needs a held rear foot
    assert g.failure is not None and g.failure.reason in FAILURE_REASONS


@pytest.mark.parametrize("spin, tilt, flag", [(2.5, -0.2, "fore_lift"),
                                              (3.0, -0.05, "fore_bounce")])
def test_fore_foot_leaving_again_is_followed_and_flagged(spin, tilt, flag):
    """Touchdown states with frame 2 (the landing frame) spun up and tilted back:
    its foot leaves again (in double support, or right after its impact), lands
    again, and the walker goes on to a normal gait."""
    p = make_params("vcrw2")
    sys = build_system("vcrw2", p)
    z = find_cycle("vcrw2", p).z.copy()
    z[[5, 7]] = 0.5                    # frame 1 (rear) rad/s
    z[[6, 8]] = spin                   # frame 2 (fore) rad/s
    z[[1, 3]] += tilt                  # rad
    q, qd = section_state("vcrw2", p, z)
    r = walk(sys, p, q, qd, contacts=[(0, 0.0), (1, float(z[4]))], lead=1, t_end=3.0,
             open_step=True)
    assert r.failure is None and len(r.steps) >= 4
    assert r.steps[0].flags == [flag] and all(s.flags == [] for s in r.steps[2:])
    kinds = [(e.kind, e.spoke, e.detail) for e in r.events[:3]]
    assert ("touchdown", "2A", "re-landing") in kinds
    assert r.max_dip < 1e-3            # m: released feet rise after a short dip


def test_low_friction_ends_in_a_slip_failure_with_numbers():
    p = make_params("vcrw2", mu=0.2)
    run = engine.simulate("vcrw2", p, 5.0)
    f = run.failure
    assert f is not None and f.reason == "slip" and "mu = 0.2" in f.detail
    assert f.contact and f.t < 5.0


def test_soft_springs_end_in_a_wrong_tip_failure():
    """With k = 20 N/m the frames drift apart and the next foot lands while the rear
    one is still down: a clean wrong_tip failure, not an exception."""
    run = engine.simulate("vcrw2", make_params("vcrw2", k=20.0), 5.0)
    f = run.failure
    assert f is not None and f.reason == "wrong_tip" and len(f.contact) == 2
    assert "3A" in f.detail


@pytest.mark.parametrize("slope, opts, reason", [
    (0.1, Options(zeno_impacts=3, zeno_window=5.0), "zeno"),       # 3 impacts in 5 s
    (0.1, Options(step_timeout=0.3), "timeout"),                   # T is about 0.5 s
    (0.3, Options(flight_max=1e-3), "flight"),                     # hops last longer
])
def test_guards_end_the_walk_with_their_reason(slope, opts, reason):
    run = engine.simulate("vcrw2", make_params("vcrw2", slope=slope), 5.0, opts=opts)
    assert run.failure is not None and run.failure.reason == reason
    assert run.failure.detail and run.duration < 5.0


# g = 1, omega0 = 10: the walker leaves the floor at once and foot 2A, swinging down,
# lands at 0.0664 s. At the cycle's tolerances one integration step went from 0.047 s
# to 0.1 s with 2A above the floor at both ends (13.6 mm, 1.9 mm): the landing was
# missed whenever the horizon let that step be taken, and the walk failed later as a
# wrong_tip where `simulate` (smaller steps) saw a flight.
SPIN_START = dict(g=1.0, omega0=10.0)


def test_a_touchdown_inside_one_step_is_found_whatever_the_horizon():
    from reference_solver.cycle import CYCLE_ATOL, CYCLE_RTOL
    p = make_params("vcrw2", **SPIN_START)
    sys = build_system("vcrw2", p)
    q, qd = default_start("vcrw2", p)
    for opts in (Options(rtol=CYCLE_RTOL, atol=CYCLE_ATOL), Options()):
        runs = [walk(sys, p, q, qd, contacts=[(0, 0.0)], lead=0, t_end=t_end, opts=opts)
                for t_end in (0.095, 0.1, 0.13)]
        for r in runs:
            assert [(e.kind, e.spoke) for e in r.events if e.kind == "touchdown"] == \
                [("touchdown", "2A")]
            assert r.touchdowns[0].t == pytest.approx(runs[0].touchdowns[0].t, abs=1e-8)
            assert np.allclose(r.touchdowns[0].qd, runs[0].touchdowns[0].qd, atol=1e-7)


def test_the_cycle_and_simulate_agree_on_a_spinning_start_failure():
    from reference_solver.cycle import find_cycle
    p = make_params("vcrw2", **SPIN_START)
    c = find_cycle("vcrw2", p)
    run = engine.simulate("vcrw2", p, 1.0, keep_trajectory=False)
    assert c.failure.reason == run.failure.reason == "flight"
    assert c.failure.t == pytest.approx(run.failure.t, abs=1e-6)
