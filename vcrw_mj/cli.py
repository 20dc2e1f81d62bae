"""vcrw: walk, analyse and compare the viscoelastically-combined rimless wheels.

The command line of shared/CLI.md.
Exit codes: 0 success, 2 bad input (one line on stderr, no traceback), 3 the walker
did not produce a gait. Each subcommand's work lives in its own module; this file
only parses arguments and turns errors into exit codes.
"""
from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys

from reference_solver.params import (DEFAULT_SLOPE_RANGE, MODELS, ParameterError,
                                      make_params, parse_assignment)

ENGINES = ("reference", "mujoco")
#: VCRW3's two lift-off readings (reference_solver.vcrw3.READINGS; docs/vcrw3.md).
LIFTOFF_READINGS = ("normal_force", "consistent_release")
EXIT_OK, EXIT_BAD_INPUT, EXIT_NO_GAIT = 0, 2, 3
#: What a shell reports for a process ended by SIGPIPE (128 + 13).
EXIT_BROKEN_PIPE = 141


class InputError(Exception):
    """Bad input that is not a parameter: a file, a path, an option combination."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, as CLI.md asks
        raise InputError(f"{self.prog}: {message}")


def engine_module(name: str):
    """The module implementing an engine: ``gait`` and ``simulate`` functions."""
    mod = {"reference": "reference_solver.engine", "mujoco": "vcrw_mj.engine"}[name]
    try:
        return importlib.import_module(mod)
    except ModuleNotFoundError as e:
        if e.name == mod:
            raise InputError(f"engine {name!r} is not available in this version") from None
        raise


def check_no_repeats(assignments: list[str]) -> None:
    """``--set m=1 --set m=2`` is refused: which one was meant is not ours to guess."""
    seen: dict[str, str] = {}
    for text in assignments:
        name = text.partition("=")[0].strip()
        if name in seen:
            raise InputError(f"--set {name} is given twice ({seen[name]} and {text})")
        seen[name] = text


def params_from_args(args):
    from .contact import is_setting
    check_no_repeats(args.set or [])
    values = dict(parse_assignment(s) for s in (args.set or []) if not is_setting(s))
    if "slope" in values and args.slope is not None:
        raise InputError("the slope is given twice (--slope and --set slope=...)")
    slope = values.pop("slope", args.slope)
    return make_params(args.model, preset=args.preset, slope=slope, **values)


def contact_from_args(args) -> dict:
    """MuJoCo contact settings given with --set (vcrw_mj.contact), as engine keywords."""
    from .contact import from_assignments
    c = from_assignments(args.set or [])
    if c is None:
        return {}
    if args.engine != "mujoco":
        raise InputError(f"contact settings ({c.version.partition('+')[2]}) apply only to "
                         "--engine mujoco")
    return {"contact": c}


def engine_options(args) -> dict:
    """Keywords for the engine call: MuJoCo contact settings, VCRW3's lift-off reading."""
    opts = contact_from_args(args)
    if args.liftoff is not None:
        if args.engine != "reference" or args.model != "vcrw3":
            raise InputError("--liftoff applies only to vcrw3 with --engine reference "
                             "(docs/vcrw3.md)")
        opts["liftoff"] = args.liftoff
    return opts


def _add_model_args(p: argparse.ArgumentParser, engine_default: str | None = "reference"):
    p.add_argument("model", choices=MODELS, metavar="MODEL", help="vcrw1, vcrw2 or vcrw3")
    p.add_argument("--engine", choices=ENGINES, default=engine_default,
                   help="reference (exact rigid impact) or mujoco (soft contact)")
    p.add_argument("--slope", type=float, default=None, help="floor angle phi [rad]")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="set a parameter of MODEL.md (repeatable)")
    p.add_argument("--preset", default=None, help="named parameter set (e.g. paper)")


def _add_liftoff_arg(p: argparse.ArgumentParser):
    p.add_argument("--liftoff", choices=LIFTOFF_READINGS, default=None,
                   help="VCRW3 reference only: when a rear foot leaves in double support "
                        "(normal_force: MODEL.md, the default; consistent_release: as "
                        "soon as leaving is consistent, what compliant contact does)")


def build_parser() -> argparse.ArgumentParser:
    top = _Parser(prog="vcrw", description=__doc__.splitlines()[0])
    sub = top.add_subparsers(dest="command", required=True, parser_class=_Parser)

    g = sub.add_parser("gait", help="the steady gait and its descriptors")
    _add_model_args(g)
    _add_liftoff_arg(g)
    g.add_argument("--method", choices=("cycle", "simulate"), default=None,
                   help="cycle: Newton on the Poincare map (reference default); "
                        "simulate: 100 s from the default start, mean of 20 steps")
    g.add_argument("--json", action="store_true", help="print one JSON object")

    s = sub.add_parser("simulate", help="walk from the default start")
    _add_model_args(s)
    _add_liftoff_arg(s)
    s.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    s.add_argument("--log", metavar="FILE.mcap", help="write every sample to MCAP")
    s.add_argument("--video", metavar="FILE.mp4", help="render a video")
    s.add_argument("--json", action="store_true")

    sw = sub.add_parser("sweep", help="descriptors against slope for several b",
                        conflict_handler="resolve")
    _add_model_args(sw)
    sw.add_argument("--slope", default=None, metavar="LIST",  # a LIST here, not one PHI
                    help="slopes [rad]: a,b,c or START:STOP:N "
                         f"(default {DEFAULT_SLOPE_RANGE})")
    sw.add_argument("--b", default=None, metavar="LIST", help="b values: a,b,c or START:STOP:N")
    sw.add_argument("--grid", action="append", metavar="NAME=LIST",
                    help="sweep any parameter (repeatable)")
    sw.add_argument("--jobs", type=int, default=None, help="worker processes/threads")
    sw.add_argument("--executor", choices=("local", "dask"), default="local")
    sw.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="Dask scheduler address (default: $VCRW_DASK_SCHEDULER, else "
                         "a LocalCluster on this machine)")
    sw.add_argument("--out", required=True, metavar="FILE", help="CSV output (Parquet beside)")

    r = sub.add_parser("render", help="a video from an MCAP log")
    r.add_argument("log", metavar="FILE.mcap")
    r.add_argument("-o", "--output", required=True, metavar="FILE.mp4")

    f = sub.add_parser("figures", help="the paper's figures from fresh runs")
    f.add_argument("--out", required=True, metavar="DIR")

    sub.add_parser("validate", help="MuJoCo against the reference, with tolerances")

    d = sub.add_parser("demo", help="the main job on the defaults: runs, logs, videos, figures")
    d.add_argument("--out", default="out/demo", metavar="DIR")
    return top


def cmd_gait(args) -> int:
    p = params_from_args(args)
    method = args.method or ("cycle" if args.engine == "reference" else "simulate")
    if method == "cycle" and args.engine != "reference":
        raise InputError("--method cycle needs --engine reference (MuJoCo has no Poincare map)")
    result = engine_module(args.engine).gait(args.model, p, method, **engine_options(args))
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        from .report import gait_table
        print(gait_table(result))
    return EXIT_OK if result.failure is None else EXIT_NO_GAIT


def cmd_simulate(args) -> int:
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise InputError(f"--duration must be a positive finite number of seconds, "
                         f"got {args.duration:g}")
    p = params_from_args(args)
    from .outputs import check_writable
    for path in (args.log, args.video):
        if path:
            check_writable(path)
    if args.video and not args.video.lower().endswith(".mp4"):   # video.render_run's rule
        raise InputError(f"cannot write {args.video}: the video must be an .mp4 file")
    run = engine_module(args.engine).simulate(args.model, p, args.duration,
                                              **engine_options(args))
    sampled = run.trajectory is not None    # None: it broke down before its first sample
    if not sampled and (args.log or args.video):
        print("vcrw: warning: the run ended before its first sample; no log or video "
              "written", file=sys.stderr)
    if args.log and sampled:
        from .mcap_log import write_run
        write_run(run, args.log)
    if args.video and sampled:
        from .video import render_run
        render_run(run, args.video)
    if args.json:
        print(json.dumps(run.to_json()))
    else:
        from .report import run_table
        print(run_table(run))
    return EXIT_OK if run.failure is None else EXIT_NO_GAIT


def _delegate(module: str):
    def run(args) -> int:
        try:
            mod = importlib.import_module(f"vcrw_mj.{module}")
        except ModuleNotFoundError as e:
            if e.name == f"vcrw_mj.{module}":
                raise InputError(f"vcrw {args.command} is not available in this version") from None
            raise
        return mod.main(args)
    return run


COMMANDS = {"gait": cmd_gait, "simulate": cmd_simulate, "sweep": _delegate("sweep"),
            "render": _delegate("render_cmd"), "figures": _delegate("figures"),
            "validate": _delegate("validate"), "demo": _delegate("demo")}


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except (ParameterError, InputError) as e:
        print(f"vcrw: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError as e:   # e.g. --duration 1e9: the samples cannot be held
        print(f"vcrw: error: not enough memory for this request ({e}); ask for less "
              "(a shorter --duration, a smaller grid)", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("vcrw: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:   # e.g. `vcrw gait ... | head`: the reader has all it wants
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    # Run the package's copy of this module, not this __main__ one: subcommand modules
    # raise vcrw_mj.cli.InputError, which a second copy of the class would not catch.
    from vcrw_mj.cli import main as package_main
    sys.exit(package_main())
