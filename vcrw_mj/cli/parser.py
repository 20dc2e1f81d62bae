"""The arguments of every ``vcrw`` subcommand (docs/cli.md)."""
from __future__ import annotations

import argparse

from reference_solver.errors import InputError
from reference_solver.params import (DEFAULT_SLOPE_RANGE, FAMILY, FRICTION_LAWS, MODELS,
                                     PASSIVE_MODELS)

from vcrw_mj.outputs.rates import LOG_RATE_HZ, PLOT_RATE_HZ
from vcrw_mj.registry import ENGINES
from vcrw_mj.version import __version__

#: VCRW3's two lift-off readings (reference_solver.vcrw3.READINGS; docs/vcrw3.md).
LIFTOFF_READINGS = ("normal_force", "consistent_release")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        raise InputError(f"{self.prog}: {message}")

    def parse_args(self, args=None, namespace=None):
        """argparse's, but an unknown option is charged to the subcommand that was given
        it ("vcrw simulate: unrecognized arguments: ..."), not to "vcrw"."""
        ns, extra = self.parse_known_args(args, namespace)
        if extra:
            command = getattr(ns, "command", None)
            where = f"{self.prog} {command}" if command else self.prog
            raise InputError(f"{where}: unrecognized arguments: {' '.join(extra)}")
        return ns


def _add_model_args(p: argparse.ArgumentParser, engine_default: str | None = "reference",
                    takes: tuple[str, ...] = MODELS):
    # any model parses, so that one a command does not take is refused with its reason
    p.add_argument("model", choices=MODELS, metavar="MODEL", help=", ".join(takes))
    p.add_argument("--engine", choices=ENGINES, default=engine_default,
                   help="reference (exact rigid impact) or mujoco (soft contact)")
    _add_param_args(p)


def _add_param_args(p: argparse.ArgumentParser):
    p.add_argument("--slope", type=float, default=None, help="floor angle phi [rad]")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="set a parameter of docs/model.md, or a MuJoCo contact setting "
                        "(repeatable)")
    p.add_argument("--preset", default=None, help="named parameter set (e.g. paper)")


def _add_friction_arg(p: argparse.ArgumentParser):
    p.add_argument("--friction", choices=FRICTION_LAWS, default=None,
                   help="reference only: the feet's friction law (no_slip: held until "
                        "they lift, the paper's reading and the default; coulomb: they "
                        "slide where they would need more than mu)")


def _add_liftoff_arg(p: argparse.ArgumentParser):
    p.add_argument("--liftoff", choices=LIFTOFF_READINGS, default=None,
                   help="VCRW3 reference only: when a rear foot leaves in double support "
                        "(normal_force: the default; consistent_release: as soon as "
                        "leaving is consistent, docs/vcrw3.md)")


def _add_study_args(p: argparse.ArgumentParser):
    p.add_argument("--jobs", type=int, default=None, help="worker processes/threads")
    p.add_argument("--executor", choices=("local", "dask"), default="local")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address (default: $VCRW_DASK_SCHEDULER, else "
                        "a LocalCluster on this machine)")


def _add_terrain_arg(p: argparse.ArgumentParser):
    p.add_argument("--terrain", metavar="SPEC", default=None,
                   help="uneven ground: rough:sigma=S,corr=C,seed=N (Gaussian-correlated "
                        "heights, S and C in m) or file:PROFILE.csv (columns x,z in the "
                        "slope frame, m); sigma=0 is the flat slope (gait: with --method "
                        "simulate)")


def build_parser() -> argparse.ArgumentParser:
    top = _Parser(prog="vcrw", description="walk, analyse and compare the "
                                           "viscoelastically-combined rimless wheels")
    top.add_argument("--version", action="version", version=f"vcrw {__version__}")
    sub = top.add_subparsers(dest="command", required=True, parser_class=_Parser)

    g = sub.add_parser("gait", help="the steady gait and its descriptors")
    _add_model_args(g)
    _add_liftoff_arg(g)
    _add_friction_arg(g)
    _add_terrain_arg(g)
    g.add_argument("--method", choices=("cycle", "simulate"), default=None,
                   help="cycle: Newton on the Poincare map (reference default); "
                        "simulate: 100 s from the default start, mean of 20 steps")
    g.add_argument("--json", action="store_true", help="print one JSON object")

    s = sub.add_parser("simulate", help="walk from the default start")
    _add_model_args(s)
    _add_liftoff_arg(s)
    _add_friction_arg(s)
    _add_terrain_arg(s)
    s.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    s.add_argument("--log", metavar="FILE.mcap",
                   help="write an MCAP log while the walk runs (docs/logs.md)")
    s.add_argument("--log-rate", metavar="HZ", default=None,
                   help="rate of the log's dense samples [Hz], or 'full' for every "
                        f"sample (default {LOG_RATE_HZ:g}; Foxglove's views keep their "
                        f"{PLOT_RATE_HZ:g} Hz)")
    s.add_argument("--video", metavar="FILE.mp4", help="render a video while the walk runs")
    s.add_argument("--json", action="store_true")

    sw = sub.add_parser("sweep", help="descriptors against slope for several b",
                        conflict_handler="resolve")
    _add_model_args(sw)
    _add_friction_arg(sw)
    sw.add_argument("--slope", default=None, metavar="LIST",  # a LIST here, not one PHI
                    help="slopes [rad]: a,b,c or START:STOP:N "
                         f"(default {DEFAULT_SLOPE_RANGE})")
    sw.add_argument("--b", default=None, metavar="LIST", help="b values: a,b,c or START:STOP:N")
    sw.add_argument("--grid", action="append", metavar="NAME=LIST",
                    help="sweep any parameter (repeatable)")
    _add_study_args(sw)
    sw.add_argument("--out", required=True, metavar="FILE", help="CSV output (Parquet beside)")

    mf = sub.add_parser("mfpt", help="mean first-passage time (steps before a failure) "
                                     "on rough ground, against sigma")
    _add_model_args(mf, takes=PASSIVE_MODELS)
    mf.add_argument("--sigma", required=True, metavar="LIST",
                    help="terrain height std [m]: a,b,c or START:STOP:N")
    mf.add_argument("--corr", type=float, default=None, metavar="C",
                    help="terrain correlation length [m] (default 0.1)")
    mf.add_argument("--trials", type=int, default=None,
                    help="Monte Carlo walks per sigma (default 200)")
    mf.add_argument("--max-steps", type=int, default=None, dest="max_steps",
                    help="a walk still going after this many steps is censored "
                         "(default 200)")
    mf.add_argument("--method", choices=("monte_carlo", "markov", "both"),
                    default="monte_carlo",
                    help="Monte Carlo (both engines), the Markov chain of the exact "
                         "return map (reference), or both")
    mf.add_argument("--seed", type=int, default=0, help="seed of the first trial's ground")
    _add_study_args(mf)
    mf.add_argument("--out", required=True, metavar="FILE.csv",
                    help="one row per sigma and method (trials beside it)")

    bs = sub.add_parser("basin", help="basins of attraction: which starts converge to "
                                      "the gait")
    _add_model_args(bs, takes=PASSIVE_MODELS)
    bs.add_argument("--plane", choices=("start", "springs"), default="start",
                    help="start: theta1 [rad] x omega0 [rad/s] of the default start; "
                         "springs: frame 2 turned by dtheta [rad] x spinning domega "
                         "[rad/s] faster")
    bs.add_argument("--x", default=None, metavar="LIST",
                    help="first axis (theta1 or dtheta): a,b,c or START:STOP:N")
    bs.add_argument("--y", default=None, metavar="LIST",
                    help="second axis (omega0 or domega): a,b,c or START:STOP:N")
    bs.add_argument("--steps", type=int, default=None,
                    help="steps walked from each start (default 30)")
    _add_study_args(bs)
    bs.add_argument("--out", required=True, metavar="FILE.csv",
                    help="one row per start (a map beside it)")

    r = sub.add_parser("render", help="a video from an MCAP log")
    r.add_argument("log", metavar="FILE.mcap")
    r.add_argument("-o", "--output", required=True, metavar="FILE.mp4")
    r.add_argument("--start", type=float, default=None, metavar="SECONDS",
                   help="first simulated time to show (default: the log's start)")
    r.add_argument("--end", type=float, default=None, metavar="SECONDS",
                   help="last simulated time to show (default: the log's end)")

    v = sub.add_parser("view", help="MuJoCo's interactive viewer on a walker or a log",
                       description="MuJoCo's viewer at real time: a walker from its "
                                   "default start (VCRW3 under the paper's controller), or "
                                   "a log of either engine replayed. Space pauses, "
                                   "backspace starts over. Needs a display (or Xvfb).")
    v.add_argument("target", metavar="MODEL|FILE.mcap",
                   help=f"a model ({', '.join(MODELS)}) or a log to replay")
    v.add_argument("--engine", choices=("mujoco",), default="mujoco",
                   help="the viewer runs MuJoCo (to watch the reference, view its log)")
    _add_param_args(v)
    v.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                   help="close the viewer after this much simulated (or replayed) time; "
                        "default: stay open until the window is closed")

    f = sub.add_parser("figures", help="the paper's figures from fresh runs")
    f.add_argument("--out", required=True, metavar="DIR")

    sub.add_parser("validate", help="MuJoCo against the reference, with tolerances")

    fam = sub.add_parser("family", help="rw8, vcrw1, vcrw2 and tw4 compared against the "
                                        "slope, and dropped (docs/family.md)")
    fam.add_argument("--out", required=True, metavar="DIR")
    fam.add_argument("--slope", default=None, metavar="LIST",
                     help="slopes [rad]: a,b,c or START:STOP:N (default 0.002:0.25:32)")
    fam.add_argument("--height", default=None, metavar="LIST",
                     help="drop heights [m] (default 0.05,0.1,0.2,0.3,0.5)")
    fam.add_argument("--preset", default=None, help="named parameter set of every model")

    dr = sub.add_parser("drop", help="dropped from rest onto level ground: the impact's "
                                     "loads (docs/family.md)")
    dr.add_argument("model", choices=FAMILY, metavar="MODEL", help=", ".join(FAMILY))
    dr.add_argument("--height", required=True, metavar="H",
                    help="lowest foot above the floor at release [m]; with --out a LIST")
    dr.add_argument("--spin", type=float, default=0.0,
                    help="forward (clockwise) rotation rate at release [rad/s]")
    dr.add_argument("--engine", choices=ENGINES, default=None,
                    help="reference (exact impact, the default) or mujoco (soft contact)")
    dr.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="set a parameter, or a MuJoCo contact setting (repeatable)")
    dr.add_argument("--preset", default=None, help="named parameter set")
    dr.add_argument("--json", action="store_true", help="print one JSON object")
    dr.add_argument("--out", default=None, metavar="FILE.csv",
                    help="a table (one row per height and engine: both engines unless "
                         "--engine is given) and a figure beside it")

    d = sub.add_parser("demo", help="the main job on the defaults: runs, logs, videos, figures")
    d.add_argument("--out", default="out/demo", metavar="DIR")
    return top
