"""The open question of VCRW3 (docs/model.md), answered by the reference solver.

Does theta5d = 0.3 give a level gait? For each reading of the upper body's centre of
mass (d5 = L5, d5 = L5 / 2): the walk from the default start at theta5d = 0.3, the
branch of 4-step limit cycles in theta5d by natural continuation (secant predictor,
Newton corrector), its lower end (the smallest theta5d with a stable cycle) by
bisection, and the theta5d whose specific resistance equals the paper's 0.1054 by
bisection on SR along the branch.

    python -m reference_solver.vcrw3_study [--json]

prints the numbers that docs/vcrw3.md and params.PRESETS['vcrw3'] quote.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass

import numpy as np

from . import vcrw3
from .params import PAPER_VCRW3_SR, Params, make_params

#: theta5d values tried, in order, for a seed cycle reached from the default start.
SEEDS = (0.6, 0.8, 1.0, 1.2)
#: Continuation step in theta5d [rad] and bisection tolerance [rad].
STEP, TOL = 0.025, 1e-4
#: The paper's target angle [rad].
PAPER_THETA5D = 0.3


@dataclass
class Point:
    theta5d: float
    z: np.ndarray
    floquet_max: float
    T: float          # mean step period [s]
    S: float          # mean step length [m]
    V: float          # mean speed [m/s]
    sr: float


def cycle_at(d5: float, theta5d: float, z0, reading: str) -> Point | None:
    """The stable 4-step cycle at (d5, theta5d) from guess z0 (None: warm-up walk),
    under a lift-off reading of vcrw3.READINGS."""
    p = make_params("vcrw3", d5=d5, theta5d=theta5d)
    c = vcrw3.find_cycle(p, z0=z0, reading=reading)
    if not c.stable:
        return None
    steps, _ = vcrw3.cycle_steps(p, c.z, reading=reading)
    T = sum(s.T for s in steps)
    S = sum(s.S for s in steps)
    return Point(theta5d, c.z, c.floquet_max, T / len(steps), S / len(steps), S / T,
                 vcrw3.specific_resistance(steps, p))


def seed(d5: float, reading: str) -> Point:
    for th in SEEDS:
        pt = cycle_at(d5, th, None, reading)
        if pt is not None:
            return pt
    raise RuntimeError(f"no VCRW3 gait from the default start at d5 = {d5} for theta5d in {SEEDS}")


def _guess(a: Point, b: Point | None, th: float):
    if b is None:
        return a.z
    return a.z + (a.z - b.z) * (th - a.theta5d) / (a.theta5d - b.theta5d)


def continue_branch(d5: float, start: Point, direction: float, reading: str, until=None,
                    limit: float = math.pi / 2 - 1e-3):
    """Points from ``start`` stepping by STEP in ``direction`` until no stable cycle is
    found (or ``until(point)`` holds). Returns (points, first failing theta5d or None)."""
    pts, prev = [start], None
    while True:
        th = round(pts[-1].theta5d + direction * STEP, 10)
        if not -limit < th < limit:
            return pts, None
        pt = cycle_at(d5, th, _guess(pts[-1], prev, th), reading)
        if pt is None:
            return pts, th
        prev = pts[-1]
        pts.append(pt)
        if until is not None and until(pt):
            return pts, None


def lower_end(d5: float, good: Point, bad: float, reading: str) -> tuple[Point, float]:
    """Bisection between a stable cycle and a theta5d without one."""
    while abs(good.theta5d - bad) > TOL:
        mid = 0.5 * (good.theta5d + bad)
        pt = cycle_at(d5, mid, good.z, reading)
        if pt is None:
            bad = mid
        else:
            good = pt
    return good, bad


def sr_match(d5: float, a: Point, b: Point, reading: str,
             target: float = PAPER_VCRW3_SR) -> Point:
    """Bisection on SR(theta5d) - target between branch points a and b (bracketing)."""
    lo, hi = (a, b) if a.sr < target else (b, a)
    while abs(hi.theta5d - lo.theta5d) > TOL:
        mid = 0.5 * (lo.theta5d + hi.theta5d)
        pt = cycle_at(d5, mid, lo.z, reading)
        if pt is None:
            raise RuntimeError(f"the branch broke at theta5d = {mid} while matching SR")
        if pt.sr < target:
            lo = pt
        else:
            hi = pt
    return lo if abs(lo.sr - target) < abs(hi.sr - target) else hi


def from_default_start(d5: float, theta5d: float, reading: str,
                       duration: float = 100.0) -> dict:
    """Walk from the default start: how it ends (Run summary)."""
    p = make_params("vcrw3", d5=d5, theta5d=theta5d)
    r, _, _ = vcrw3.run_walk(p, duration, sample_dt=1e-2, reading=reading)
    f = r.failure
    return {"walking": f is None, "steps": len(r.steps),
            "failure": None if f is None else f"{f.reason} at t = {f.t:.3f} s: {f.detail}"}


def study(d5: float, reading: str = "normal_force") -> dict:
    wall = time.perf_counter()
    s = seed(d5, reading)
    down, bad = continue_branch(d5, s, -1.0, reading)
    lo_pt, lo_bad = (lower_end(d5, down[-1], bad, reading) if bad is not None
                     else (down[-1], None))
    target = PAPER_VCRW3_SR
    branch = sorted(down, key=lambda q: q.theta5d)
    if s.sr < target:
        up, _ = continue_branch(d5, s, +1.0, reading, until=lambda q: q.sr >= target)
        branch = sorted(down + up[1:], key=lambda q: q.theta5d)
    pair = next(((a, b) for a, b in zip(branch, branch[1:])
                 if (a.sr - target) * (b.sr - target) <= 0), None)
    match = sr_match(d5, *pair, reading) if pair else None
    paper = (cycle_at(d5, PAPER_THETA5D, lo_pt.z, reading)
             if PAPER_THETA5D >= lo_pt.theta5d else None)
    pt = lambda q: None if q is None else {  # noqa: E731
        "theta5d": q.theta5d, "T": q.T, "S": q.S, "V": q.V, "sr": q.sr,
        "floquet_max": q.floquet_max}
    return {
        "d5": d5, "reading": reading,
        "paper_theta5d": {"theta5d": PAPER_THETA5D, "cycle": pt(paper),
                          "from_default_start": from_default_start(d5, PAPER_THETA5D,
                                                                   reading)},
        "smallest_walking": pt(lo_pt), "first_without_cycle": lo_bad,
        "paper_sr_target": target, "sr_match": pt(match),
        "branch": [pt(q) for q in branch],
        "wall_time_s": time.perf_counter() - wall,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m reference_solver.vcrw3_study",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--reading", choices=vcrw3.READINGS, default="normal_force",
                    help="lift-off reading (docs/vcrw3.md)")
    ap.add_argument("--d5", type=float, action="append",
                    help="COM distance(s) from the hinge [m] (default: L5 and L5/2)")
    a = ap.parse_args(argv)
    L5 = Params().L5
    out = [study(d5, a.reading) for d5 in (a.d5 or [L5, L5 / 2])]
    if a.json:
        print(json.dumps(out, indent=1))
        return 0
    for r in out:
        print(f"d5 = {r['d5']:g} m, lift-off reading {r['reading']}")
        ps = r["paper_theta5d"]
        print(f"  theta5d = 0.3: cycle {'none' if ps['cycle'] is None else ps['cycle']}; "
              f"default start: {ps['from_default_start']}")
        lo = r["smallest_walking"]
        print(f"  smallest theta5d with a stable cycle: {lo['theta5d']:.4f} rad "
              f"(none at {r['first_without_cycle']}) T = {lo['T']:.4f} s, V = {lo['V']:.4f} "
              f"m/s, SR = {lo['sr']:.4f}, |floquet| max = {lo['floquet_max']:.3f}")
        m = r["sr_match"]
        if m:
            print(f"  SR = {r['paper_sr_target']}: theta5d = {m['theta5d']:.4f} rad, SR = "
                  f"{m['sr']:.5f}, T = {m['T']:.4f} s, S = {m['S']:.4f} m, V = {m['V']:.4f} "
                  f"m/s, |floquet| max = {m['floquet_max']:.3f}")
        for q in r["branch"]:
            print(f"    theta5d {q['theta5d']:.4f}  T {q['T']:.4f}  V {q['V']:.4f}  "
                  f"SR {q['sr']:.4f}  |floquet| {q['floquet_max']:.3f}")
        print(f"  ({r['wall_time_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
