"""Exact rigid-impact hybrid solver of the VCRW equations (Asano et al., IROS 2022).

Independent of MuJoCo: it is what the MuJoCo engine is checked against.

Entry points (all SI units; ``p`` a ``params.Params``):

* ``engine.gait(model, p, method="cycle"|"simulate") -> records.GaitResult``
* ``engine.simulate(model, p, duration) -> records.Run`` (``Run.trajectory`` filled)
* ``cycle.find_cycle(model, p, z0=None, period=None) -> cycle.Cycle``: the limit cycle
  itself: ``Cycle.z`` (reduced state), ``Cycle.q``/``Cycle.qd`` (full state just after
  a touchdown, foot 1A at x = 0), ``Cycle.multipliers``, ``Cycle.steps``
* ``continuation.follow(model, base, name, values) -> (list[GaitResult], list[Edge])``
* ``hybrid.walk(system, p, q, qd, contacts=..., lead=..., t_end=...)``: the hybrid
  walker itself, from any state; ``hybrid.Options`` holds the numerical settings.

Layers: ``dynamics`` (M, h, J, lambda, impact, projection; numba), ``integrator``
(one phase: DOP853, dense output, located events; numba), ``hybrid`` (what events
mean), ``cycle`` (Poincare map, Newton, Floquet), ``continuation``, ``engine``.
"""
