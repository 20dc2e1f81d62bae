"""The model family's validation rows (``vcrw validate``): rw8 and tw4 (docs/family.md).

The b x slope grid of ``validate`` is VCRW1's and VCRW2's; the family's new walkers
have rows of their own, on the same table and with the same verdicts:

* rw8 on its whole band at 1 % (its exact gait is a closed form, docs/rw8.md, that the
  reference matches to 1e-9);
* tw4 on its band below slope 0.1, where its gait is the nominal one, at 2 % (above it
  the fore foot lifts again and the exact no-slip lift-off sinks the released feet by
  millimetres). Not at 0.03: there the exact Coulomb model meets an indeterminate
  (Painleve) contact mode, so no rigid-contact gait exists to compare with (MuJoCo's
  soft contact walks on).
"""
from __future__ import annotations

from reference_solver.params import Params, make_params

#: model -> (slopes [rad], relative tolerance on T, S and V).
ROWS = {"rw8": ((0.06, 0.10, 0.14, 0.20), 0.01),
        "tw4": ((0.06, 0.08, 0.10), 0.02)}


def points(mu: float) -> list[tuple[str, Params, float]]:
    """(model, params, tolerance) of the family's rows, at friction coefficient mu."""
    out = []
    for model, (slopes, tol) in ROWS.items():
        base = make_params(model).with_values(mu=mu)
        out += [(model, base.with_values(slope=s), tol) for s in slopes]
    return out
