"""Continuation of the limit cycle in any Params field, and the gait's edges along it.

    results, edges = follow("vcrw2", make_params("vcrw2"), "slope", [0.06, 0.08, 0.1])

Each value starts Newton (``cycle.find_cycle``) from the fixed point converged at the
previous value (same period); if that fails it retries from the default start, and a
value still without a cycle next to one with a cycle is retried from that neighbour
(so the result does not depend on the direction of the sweep). One
GaitResult per value comes back (method "cycle"; ``failure`` set where no cycle was
found, with the reason of the failed walk or of Newton). Between two neighbours

* one with a cycle and one without -> an Edge of kind ``exists_until``;
* both with cycles, max |Floquet multiplier| on both sides of 1 -> kind ``stability``;

each located by bisection (Newton always starting from the nearest converged state on
the existing side) to ``tol`` (default: the neighbours' spacing / 2**8).
Edge.side says on which side of Edge.value the gait exists ("exists_until") or is
stable ("stability"): "below" (for smaller values) or "above".
Values are used in the order given; sweeps pass them sorted.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .cycle import Cycle, find_cycle
from .engine import gait_from_cycle
from .hybrid import Options
from .params import Params
from .records import Failure, GaitResult

#: Bisection halvings between two neighbours when no tolerance is given.
BISECTIONS = 8


@dataclass
class Edge:
    name: str      # the Params field followed
    value: float   # where the edge lies (the last value on the existing/stable side)
    kind: str      # "exists_until" | "stability"
    side: str      # "below" | "above": where the gait exists / is stable
    detail: str    # what happens beyond, with numbers

    def to_json(self) -> dict:
        return {"name": self.name, "value": self.value, "kind": self.kind,
                "side": self.side, "detail": self.detail}


def _solve(model, p, seed: Cycle | None, fallback: bool = True, opts=None) -> Cycle:
    """Newton from ``seed``; if that fails (and ``fallback``), from the default start."""
    try:
        if seed is not None and seed.converged:
            c = find_cycle(model, p, z0=seed.z, period=seed.period, opts=opts)
            if c.converged or not fallback:
                return c
        return find_cycle(model, p, opts=opts)
    except (FloatingPointError, np.linalg.LinAlgError, ZeroDivisionError) as e:
        return Cycle(model, False, 1, failure=Failure("numerical", 0.0, 0, (),
                                                      f"{type(e).__name__}: {e}"))


def _stable(c: Cycle) -> bool:
    return c.stable


def follow(model: str, base: Params, name: str, values: list[float], tol: float | None = None,
           seed: Cycle | None = None,
           opts: Options | None = None) -> tuple[list[GaitResult], list[Edge]]:
    """Limit cycles of ``model`` at base with ``name`` set to each of ``values``, and
    the edges (existence, stability) between them. See the module docstring.
    seed: a converged cycle near the first value (else the first value starts from
    the default start); tol: bisection tolerance in units of ``name``; opts: the
    solver's options (e.g. its friction law; None: the map's defaults)."""
    _, results, edges = follow_cycles(model, base, name, values, tol, seed, opts)
    return results, edges


def follow_cycles(model: str, base: Params, name: str, values: list[float],
                  tol: float | None = None, seed: Cycle | None = None,
                  opts: Options | None = None
                  ) -> tuple[list[Cycle], list[GaitResult], list[Edge]]:
    """``follow``, with the Cycle of each value as well (its state on the section)."""
    results: list[GaitResult] = []
    cycles: list[Cycle] = []
    prev = seed
    for v in values:
        t0 = time.perf_counter()
        p = base.with_values(**{name: v})
        c = _solve(model, p, prev, opts=opts)
        results.append(gait_from_cycle(model, p, c, time.perf_counter() - t0, opts))
        cycles.append(c)
        if c.converged:
            prev = c
    # a value that failed next to a converged one gets a second try from that side
    for i in range(len(values) - 2, -1, -1):
        if not cycles[i].converged and cycles[i + 1].converged:
            t0 = time.perf_counter()
            p = base.with_values(**{name: values[i]})
            c = _solve(model, p, cycles[i + 1], fallback=False, opts=opts)
            if c.converged:
                cycles[i] = c
                results[i] = gait_from_cycle(model, p, c, time.perf_counter() - t0, opts)
    edges = []
    for i in range(len(values) - 1):
        a, b = cycles[i], cycles[i + 1]
        va, vb = values[i], values[i + 1]
        step_tol = tol if tol is not None else abs(vb - va) / 2 ** BISECTIONS
        if a.converged != b.converged:
            good, bad = (a, b) if a.converged else (b, a)
            vg, vbad = (va, vb) if a.converged else (vb, va)
            edges.append(_bisect(model, base, name, good, vg, vbad, step_tol,
                                 lambda c: c.converged, "exists_until", bad, opts))
        elif a.converged and _stable(a) != _stable(b):
            good, vg, vbad, bad = (a, va, vb, b) if _stable(a) else (b, vb, va, a)
            edges.append(_bisect(model, base, name, good, vg, vbad, step_tol,
                                 lambda c: c.converged and _stable(c), "stability", bad,
                                 opts))
    return cycles, results, edges


def _bisect(model, base, name, good: Cycle, vg, vb, tol, ok, kind, bad_c: Cycle,
            opts=None) -> Edge:
    while abs(vb - vg) > tol:
        vm = 0.5 * (vg + vb)
        c = _solve(model, base.with_values(**{name: vm}), good, opts=opts)
        if ok(c):
            good, vg = c, vm
        else:
            bad_c, vb = c, vm
    side = "below" if vg < vb else "above"
    if kind == "exists_until":
        why = "no limit cycle"
        if bad_c is not None and bad_c.failure is not None:
            why += f" ({bad_c.failure.reason}: {bad_c.failure.detail})"
        detail = (f"{name} = {vg:.6g}: cycle with max |multiplier| "
                  f"{_multiplier_text(good)}; {name} = {vb:.6g}: {why}")
    else:
        detail = (f"max |Floquet multiplier| {_multiplier_text(good)} at {name} = {vg:.6g}, "
                  f"{_multiplier_text(bad_c)} at {name} = {vb:.6g}")
    return Edge(name, float(vg), kind, side, detail)


def _multiplier_text(c: Cycle | None) -> str:
    """max |multiplier| of a cycle, or why there is none: a converged cycle whose
    perturbed neighbours leave the Poincare section has no Jacobian to give one."""
    if c is None or c.floquet_max is None:
        return "unknown (no Jacobian)"
    return f"{c.floquet_max:.6g}"
