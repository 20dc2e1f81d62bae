"""Continuation across a band where the gait slips (VCRW1, b = 0.3, mu = 2): both edges
of the band are located, each with a readable reason, even where a cycle at the edge
has no Jacobian for its multipliers."""
from reference_solver.continuation import follow
from reference_solver.params import make_params


def test_edges_around_a_slip_band():
    base = make_params("vcrw1", b=0.3)
    results, edges = follow("vcrw1", base, "slope", [0.128, 0.14, 0.152, 0.164])
    assert [r.status for r in results] == ["walking", "failed", "failed", "walking"]
    exists = [e for e in edges if e.kind == "exists_until"]
    assert len(exists) == 2
    lo, hi = sorted(exists, key=lambda e: e.value)
    assert 0.128 < lo.value < 0.14 and lo.side == "below"
    assert 0.152 < hi.value < 0.164 and hi.side == "above"
    assert all("slip" in e.detail for e in exists)
