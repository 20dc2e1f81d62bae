"""VCRW3's cross-validation rows: MuJoCo against the exact model on T, S, V and SR.

    python -m vcrw_mj.studies.vcrw3_validate

MuJoCo walks vcrw3.SETTLE_S from the default start and averages the next 20 steps
(five 4-step cycles); the reference gives its 4-step limit cycle under each lift-off
reading (reference_solver.vcrw3.READINGS). A row passes when MuJoCo is within TOL of
the reference under docs/model.md's ``normal_force`` reading (the rear foot held until
its normal force reaches zero), the one MuJoCo's contact realises at VCRW3's settings
(docs/vcrw3.md); the ``consistent_release`` reading's errors are printed beside it.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass

from reference_solver import vcrw3 as r3
from reference_solver.params import Params, make_params
from reference_solver.records import GaitResult

from vcrw_mj.engine import vcrw3 as m3

#: Relative tolerance on T, S, V and SR.
TOL = 0.03
#: The presets compared: the default and the other COM reading's SR match.
PRESETS = ("paper_sr", "paper_sr_d5_half")
#: The reading the verdict uses.
VERDICT_READING = "normal_force"
QUANTITIES = (("T", "step_period"), ("S", "step_length"), ("V", "speed"), ("SR", "sr"))


@dataclass
class Row:
    preset: str
    p: Params
    mj: GaitResult
    ref: dict[str, GaitResult]        # reading -> the reference's cycle

    def errors(self, reading: str) -> dict[str, float] | None:
        ref = self.ref[reading]
        if ref.failure is not None or self.mj.failure is not None:
            return None
        return {k: getattr(self.mj, a) / getattr(ref, a) - 1.0 for k, a in QUANTITIES}

    @property
    def passed(self) -> bool:
        e = self.errors(VERDICT_READING)
        return e is not None and max(abs(v) for v in e.values()) <= TOL


def rows(presets=PRESETS, settle: float = m3.SETTLE_S) -> list[Row]:
    out = []
    for name in presets:
        p = make_params("vcrw3", preset=name)
        out.append(Row(name, p, m3.gait(p, settle=settle),
                       {rd: r3.gait(p, "cycle", reading=rd) for rd in r3.READINGS}))
    return out


def format_rows(rs: list[Row]) -> str:
    lines = [f"VCRW3: MuJoCo ({m3.CONTACT.version}, {m3.SETTLE_S:g} s then "
             f"{m3.AVERAGED_STEPS} steps, controller phase normal_force) against the "
             f"reference's 4-step cycle (no slip); verdict on the {VERDICT_READING} "
             f"reading, tolerance {TOL:.0%}"]
    for r in rs:
        lines.append(f"{r.preset} (theta5d = {r.p.theta5d:g} rad, d5 = {r.p.d5:g} m): "
                     f"{'pass' if r.passed else 'FAIL'}")
        lines.append(f"  {'':20}" + "".join(f"{k:>10}" for k, _ in QUANTITIES))
        lines.append(f"  {'mujoco':20}" + "".join(
            f"{getattr(r.mj, a):10.5f}" if getattr(r.mj, a) is not None else f"{'-':>10}"
            for _, a in QUANTITIES))
        for rd, g in r.ref.items():
            vals = "".join(f"{getattr(g, a):10.5f}" if getattr(g, a) is not None
                           else f"{'-':>10}" for _, a in QUANTITIES)
            lines.append(f"  {'ref ' + rd:20}{vals}")
            e = r.errors(rd)
            lines.append(f"  {'  mujoco error':20}" + ("".join(
                f"{e[k]:+10.2%}" for k, _ in QUANTITIES) if e else "  (no gait)"))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argparse.ArgumentParser(prog="python -m vcrw_mj.studies.vcrw3_validate",
                            description=__doc__.split("\n\n")[0]).parse_args(argv)
    wall = time.perf_counter()
    rs = rows()
    print(format_rows(rs))
    print(f"{sum(r.passed for r in rs)}/{len(rs)} rows pass "
          f"({time.perf_counter() - wall:.0f} s wall)")
    return 0 if all(r.passed for r in rs) else 1


if __name__ == "__main__":
    sys.exit(main())
