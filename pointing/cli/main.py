"""The `pointing` command line, and its one error boundary.

Every command ends in one of four ways: 0 done; 2 a user error (a bad file, flag, path,
permission or full disk: one line naming it, the field and what is allowed); 1 a device
fault (one line naming the device, after the arm was stopped); or, for anything we did not
foresee, one line saying where the full traceback was written (`--debug` prints it).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from hal.config_error import ConfigError, shorten
from hal.errors import HalError
from hal.registry import BACKENDS
from pointing import signals
from pointing.cli.flags import finite_float, int_of

if TYPE_CHECKING:
    import pydantic


class _HelpFormatter(argparse.HelpFormatter):
    """Shows a flag's default where it has one of its own (not None, not a switch's False)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default not in (None, False, argparse.SUPPRESS) and "default" not in text:
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad flag is one line (usage is one `--help` away) and every flag's
    default is shown in its help."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        # Everything is argparse's own (`add_subparsers` passes its keywords on here too).
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {shorten(message)} (see {self.prog} --help)\n")


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", choices=list(BACKENDS), help="overrides the config's backend")
    parser.add_argument("--config", type=Path, help="pointing.toml (default: built-in defaults)")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pointing", description="A lab arm that learns to point the way an infant does (Chao et al., 2014)."
    )
    parser.add_argument("--debug", action="store_true", help="print the full traceback of an unexpected error")
    parser.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"],
                        help="what goes to stderr besides errors: progress lines without a terminal; "
                             "debug adds the libraries' own log (canopen, python-can)")
    sub = parser.add_subparsers(dest="command", required=True)

    config = sub.add_parser("config", help="print or check the configuration")
    group = config.add_mutually_exclusive_group(required=True)
    group.add_argument("--defaults", action="store_true", help="print the complete default pointing.toml")
    group.add_argument("--check", type=Path, metavar="FILE", help="validate FILE and print it resolved")

    look = sub.add_parser("look", help="take one frame, run the vision, save it with a mask overlay")
    _add_common(look)
    look.add_argument("--pose", nargs=2, type=finite_float, metavar=("J1_DEG", "J2_DEG"),
                      help="move the arm here first")
    look.add_argument("--object", nargs=2, type=finite_float, metavar=("X_M", "Y_M"),
                      help="place the object here first (table metres; simulated backends)")
    look.add_argument("--out", type=Path, default=Path("look"), help="directory for the PNGs")
    look.add_argument("--json", action="store_true", help="print one JSON object")

    devices = sub.add_parser("devices", help="list serial ports, cameras and CAN interfaces, or probe one arm")
    devices.add_argument("--backend", choices=list(BACKENDS),
                         help="instead, open this backend's arm with torque and power off and print its "
                              "identity, joint angles and what it negotiated")
    devices.add_argument("--config", type=Path, help="pointing.toml (default: built-in defaults)")
    devices.add_argument("--json", action="store_true", help="print one JSON object")

    emulate = sub.add_parser("emulate", help="run a firmware emulator as a process of its own")
    kinds = emulate.add_subparsers(dest="firmware", required=True)
    dxl = kinds.add_parser("dynamixel", help="a chain of X-series servos on a pseudo-terminal")
    dxl.add_argument("--ids", default="1,2,3,4,5,6", help="servo ids, e.g. 1,2,3,4,5,6 or 1-6")
    dxl.add_argument("--models", help="their models as the e-manual names them, one per id or one for all, "
                                      "e.g. XM540-W270,XM540-W270,XL430-W250 (default: XM430-W350)")
    dxl.add_argument("--link", type=Path, help="also make PATH a symbolic link to the terminal")
    can_ = kinds.add_parser("cia402", help="CiA 402 drives on a python-can bus")
    can_.add_argument("--interface", required=True, help="python-can interface, e.g. socketcan")
    can_.add_argument("--channel", required=True, help="python-can channel, e.g. vcan0")
    can_.add_argument("--nodes", default="1-6", help="node ids, e.g. 1-6")
    from firmware_iface.serve import eds_file
    can_.add_argument("--eds", type=eds_file, help="serve this EDS/DCF file's dictionary (default: ours)")

    from pointing.cli import calibrate_flags
    _add_run_parsers(sub, _add_common)
    calibrate_flags.add_parser(sub, _add_common)
    _add_sweep_parser(sub)
    return parser


def _add_sweep_parser(sub: argparse._SubParsersAction) -> None:
    """`sweep`; its values are checked by pointing.sweep when it runs, so `--help` imports nothing."""
    p = sub.add_parser("sweep", help="many seeds on one or more configs: ordinary runs, and their spread")
    p.add_argument("--seeds", metavar="SEEDS", help="e.g. 0-31 or 0,3,5-7")
    p.add_argument("--config", action="append", type=Path, metavar="FILE",
                   help="a config to sweep; repeat for several; 'defaults' is the built-in defaults "
                        "(default: the defaults only)")
    p.add_argument("--jobs", type=int, help="runs at the same time, 1 to the number of cores (default: the number "
                                            "of cores); more is refused")
    p.add_argument("--engine", choices=["local", "dask"], default="local",
                   help="local processes, or Dask distributed (the 'cluster' extra)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="with --engine dask: the scheduler of a running cluster, e.g. tcp://host:8786 "
                        "(default: a LocalCluster of --jobs workers)")
    p.add_argument("--out", type=Path, metavar="DIR", help="the sweep's folder: DIR/<config>/seed-N and sweep.json")
    p.add_argument("--report", type=Path, metavar="DIR", help="alone: print and redraw DIR/sweep.json")


def _add_run_parsers(sub: argparse._SubParsersAction, add_common: Callable[[argparse.ArgumentParser], None]) -> None:
    """`run`, `evaluate` and `plots`; the flags' bounds are the config schema's, looked up when parsed."""
    p = sub.add_parser("run", help="run the whole developmental experiment")
    add_common(p)
    p.add_argument("--seed", type=int_of(_schema("Config"), "seed"),
                   help="seeds the world, the learner and the demonstrator (default: the config's, 0)")
    p.add_argument("--episodes", type=int_of(_schema("LearnerConfig"), "episodes"),
                   help="pointing episodes, one out-of-reach object each (default: the config's, 30)")
    p.add_argument("--out", type=Path, help="run directory (default: runs/<backend>-seed<N>-<time>)")
    p.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR from its last checkpoint")
    p.add_argument("--calibration", type=Path, metavar="FILE", help="calibration.toml from `pointing calibrate`")
    p.add_argument("--accept-calibration", action="store_true",
                   help="use the calibration even though it was made with other devices")
    p.add_argument("--live", action="store_true",
                   help="stream the session to Foxglove on ws://127.0.0.1:PORT while it runs")
    p.add_argument("--live-port", type=_port, default=8765, metavar="N", help="the live stream's port")
    p.add_argument("--demonstrator", choices=["person", "scripted"],
                   help="who places the object and reacts to pointing (default: scripted on simulated "
                        "backends, the person at the keyboard on the lab's); a person on a simulated "
                        "backend rehearses the lab's session")

    p = sub.add_parser("replay", help="re-run the learner from a run's recording alone and check it learns the same")
    p.add_argument("run_dir", type=Path, metavar="DIR")
    p.add_argument("--config", type=Path, metavar="FILE",
                   help="replay with these settings laid over the run's own (say where they first matter)")
    p.add_argument("--json", action="store_true", help="end with one JSON object: identical, or the first divergence")

    p = sub.add_parser("evaluate", help="test a run's learned state on fresh targets")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    p.add_argument("--seed", type=int_of(_schema("EvaluationConfig"), "seed"),
                   help="the evaluation's own seed (default: the run config's evaluation.seed, 1000)")
    p.add_argument("--reach-targets", type=int_of(_schema("EvaluationConfig"), "reach_targets"),
                   help="fresh reachable targets (default: the run config's, 200 by truth, 10 by camera)")
    p.add_argument("--point-targets", type=int_of(_schema("EvaluationConfig"), "point_targets"),
                   help="fresh out-of-reach targets (default: the run config's, 200 by truth, 10 by camera)")
    p.add_argument("--method", choices=["truth", "camera"],
                   help="truth: the simulator places and knows the targets; camera: the demonstrator places "
                        "each at a spot the terminal names and the camera measures (default: the run "
                        "config's evaluation.method)")
    p.add_argument("--json", action="store_true", help="print the evaluation as one JSON object")

    p = sub.add_parser("plots", help="redraw the figures of a run")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR")


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (allowed: 0-65535; 0 = any free)") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a port number (allowed: 0-65535; 0 = any free)")
    return port


# The schema is imported when a flag is parsed, not when the parser is built: `--help` stays quick.
def _schema(name: str) -> Callable[[], type[pydantic.BaseModel]]:
    def model() -> type[pydantic.BaseModel]:
        found: type[pydantic.BaseModel] = getattr(importlib.import_module("pointing.setup.config"), name)
        return found

    return model


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    # Our own lines at the level asked for; the libraries' (canopen logs every SDO at INFO)
    # only from warnings up, unless everything is asked for with debug.
    level = args.log_level.upper()
    logging.basicConfig(level="DEBUG" if level == "DEBUG" else "WARNING",
                        format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S", stream=sys.stderr)
    logging.getLogger("pointing").setLevel(level)
    try:
        with signals.raised():
            return _dispatch(args)
    except ConfigError as exc:
        return _say(2, f"error: {exc}")
    except HalError as exc:
        return _say(1, f"device error: {exc}")
    except KeyboardInterrupt as stop:
        return _say(signals.exit_code(stop), f"stopped by {signals.named(stop)}")
    except BrokenPipeError:  # the reader went away (`| head`): nothing left to say to it
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:
        # A path we were given cannot be used (permission, full disk, a file where a folder
        # belongs): the user's to fix, so name the path and the reason.
        where = exc.filename or "a file"
        return _say(2, f"error: {where}: {exc.strerror or exc}")
    except Exception as exc:  # noqa: BLE001 - the boundary: one line, the rest in a file
        if args.debug:
            traceback.print_exc()
            return _say(1, f"internal error: {type(exc).__name__}: {exc}")
        report = _write_traceback()
        return _say(1, f"internal error: {type(exc).__name__}: {exc}; the full traceback is in {report} "
                       "(or run with --debug)")


def _say(code: int, line: str) -> int:
    print(f"pointing: {shorten(line)}", file=sys.stderr)
    return code


def _write_traceback() -> str:
    fd, path = tempfile.mkstemp(prefix=f"pointing-{time.strftime('%Y%m%d-%H%M%S')}-", suffix=".txt")
    with os.fdopen(fd, "w") as out:
        traceback.print_exc(file=out)
    return path


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "config":
        from pointing.cli import config_cmd

        return config_cmd.main(args)
    if args.command == "look":
        from pointing.cli import look_cmd

        return look_cmd.main(args)
    if args.command == "devices":
        from pointing.cli import devices_cmd

        return devices_cmd.main(args)
    if args.command == "emulate":
        return _emulate(args)
    if args.command == "sweep":
        from pointing.sweep import command

        return command.main(args)
    if args.command == "calibrate":
        from pointing.cli import calibrate_cmd

        return calibrate_cmd.main(args)
    if args.command == "replay":
        from pointing.cli import replay_cmd

        return replay_cmd.main(args)
    from pointing.cli import run_cmd

    handlers = {"run": run_cmd.run, "evaluate": run_cmd.evaluate_cmd, "plots": run_cmd.plots_cmd}
    return handlers[args.command](args)


def _emulate(args: argparse.Namespace) -> int:
    from firmware_iface import serve

    flag = "--ids" if args.firmware == "dynamixel" else "--nodes"
    try:
        ids = (serve.parse_ids(args.ids) if args.firmware == "dynamixel"
               else serve.parse_ids(args.nodes, serve.CANOPEN_NODES))
    except ValueError as exc:
        raise ConfigError(flag, "", str(exc)) from None
    if args.firmware == "dynamixel":
        try:
            models = serve.parse_models(args.models, len(ids))
        except ValueError as exc:
            raise ConfigError("--models", "", str(exc)) from None
        return serve.serve_dynamixel(ids, args.link, models)
    return serve.serve_cia402(ids, args.interface, args.channel, eds=args.eds)


if __name__ == "__main__":
    sys.exit(main())
