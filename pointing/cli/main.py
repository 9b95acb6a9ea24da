"""The `pointing` command line: its parser and its dispatch; every command ends through the
one error boundary, `pointing.exits` (its exit codes are listed there)."""

from __future__ import annotations

import argparse
import difflib
import importlib
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from hal.config_error import ConfigError, shorten
from hal.registry import BACKENDS
from pointing import exits, logs
from pointing.setup.flags import finite_float, int_of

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
        self.exit(2, f"{self.prog}: error: {shorten(message + self._did_you_mean(message))} "
                     f"(see {self.prog} --help)\n")

    def _did_you_mean(self, message: str) -> str:
        """The closest flag or command to one argparse did not know (Python 3.11's argparse
        suggests nothing; the suggestion goes before the usage, which may be cut)."""
        if "did you mean" in message:
            return ""
        if message.startswith("unrecognized arguments:"):
            words, known = message.split(":", 1)[1].split(), _option_strings(self)
        else:
            choice = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
            if choice is None:
                return ""
            words, known = [choice.group(1)], re.findall(r"'?([\w.-]+)'?", choice.group(2))
        for word in words:
            close = difflib.get_close_matches(word.split("=", 1)[0], known, n=1)
            if close:
                return f"; did you mean {close[0]}?"
        return ""


def _option_strings(parser: argparse.ArgumentParser) -> list[str]:
    """Every flag of `parser` and of its subcommands, at any depth."""
    found: list[str] = []
    for action in parser._actions:
        found += action.option_strings
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                found += _option_strings(sub)
    return list(dict.fromkeys(found))


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", choices=list(BACKENDS), help="overrides the config's backend")
    parser.add_argument("--config", type=Path, help="pointing.toml (default: built-in defaults)")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pointing", description="A lab arm that learns to point the way an infant does (Chao et al., 2014)."
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("--debug", action="store_true",
                        help="print the full traceback of an unexpected error, and the libraries' own warnings")
    parser.add_argument("--log-level", default="info", choices=logs.LEVELS,
                        help="what goes to stderr besides errors: progress lines without a terminal; "
                             "debug adds the libraries' own log (canopen, python-can)")
    sub = parser.add_subparsers(dest="command", required=True)

    config = sub.add_parser("config", help="print or check the configuration")
    group = config.add_mutually_exclusive_group(required=True)
    group.add_argument("--defaults", action="store_true", help="print the complete default pointing.toml")
    group.add_argument("--check", type=Path, metavar="FILE", help="validate FILE and print it resolved")
    from pointing import assets

    group.add_argument("--example", choices=list(assets.EXAMPLE_CONFIGS),
                       help="print an example config shipped with the package: "
                            + "; ".join(f"{k}: {v[1]}" for k, v in assets.EXAMPLE_CONFIGS.items()))

    layout = sub.add_parser("layout", help="write the Foxglove layout for a recorded session (Layout -> Import)")
    layout.add_argument("--out", type=Path, required=True, metavar="FILE", help="where to write the layout (JSON)")
    layout.add_argument("--studio-1.48", dest="studio", action="store_true",
                        help="the layout for Foxglove Studio 1.x and its forks (Lichtblick), whose camera "
                             "panel is ImageViewPanel")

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
    sts = kinds.add_parser("feetech", help="a chain of Feetech STS3215 servos on a pseudo-terminal")
    sts.add_argument("--ids", default="1-6", help="servo ids, e.g. 1,2,3,4,5,6 or 1-6")
    sts.add_argument("--link", type=Path, help="also make PATH a symbolic link to the terminal")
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


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pointing-stack")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


def _add_sweep_parser(sub: argparse._SubParsersAction) -> None:
    """`sweep`; its values are checked by pointing.sweep when it runs, so `--help` imports nothing."""
    p = sub.add_parser("sweep", help="many seeds on one or more configs: ordinary runs, and their spread")
    p.add_argument("--seeds", metavar="SEEDS", help="e.g. 0-31 or 0,3,5-7")
    p.add_argument("--config", action="append", type=Path, metavar="FILE",
                   help="a config to sweep; repeat for several; 'defaults' is the built-in defaults "
                        "(default: the defaults only)")
    p.add_argument("--with", dest="overlay", type=Path, metavar="FILE",
                   help="a config laid over every --config, key by key: one reading swept on several arms "
                        "(e.g. docs/limits-hand-eye.toml)")
    p.add_argument("--jobs", type=int, help="runs at the same time, 1 to the number of cores (default: the number "
                                            "of cores); more is refused")
    p.add_argument("--engine", choices=["local", "dask"], default="local",
                   help="local processes, or Dask distributed (the 'cluster' extra)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="with --engine dask: the scheduler of a running cluster, e.g. tcp://host:8786 "
                        "(default: a LocalCluster of --jobs workers)")
    p.add_argument("--out", type=Path, metavar="DIR", help="the sweep's folder: DIR/<config>/seed-N and sweep.json")
    p.add_argument("--report", type=Path, metavar="DIR", help="alone: print and redraw DIR/sweep.json")
    p.add_argument("--markdown", nargs="?", const="all", choices=("all", "targets"),
                   help="with --report: print the table as Markdown (for a README) instead, whole or "
                        "only the runs and the targets (--markdown targets)")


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
    logs.configure(args.log_level)
    if not args.debug:
        logs.quiet_third_party()
    return exits.boundary(lambda: _dispatch(args), debug=args.debug)


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "config":
        from pointing.cli import config_cmd

        return config_cmd.main(args)
    if args.command == "layout":
        from pointing.cli import config_cmd

        return config_cmd.layout(args)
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

    chains = {"dynamixel": (serve.DYNAMIXEL_IDS, serve.serve_dynamixel),
              "feetech": (serve.FEETECH_IDS, serve.serve_feetech)}
    flag = "--ids" if args.firmware in chains else "--nodes"
    try:
        ids = (serve.parse_ids(args.ids, chains[args.firmware][0]) if args.firmware in chains
               else serve.parse_ids(args.nodes, serve.CANOPEN_NODES))
    except ValueError as exc:
        raise ConfigError(flag, "", str(exc)) from None
    if args.firmware == "dynamixel":
        try:
            models = serve.parse_models(args.models, len(ids))
        except ValueError as exc:
            raise ConfigError("--models", "", str(exc)) from None
        return serve.serve_dynamixel(ids, args.link, models)
    if args.firmware in chains:
        return chains[args.firmware][1](ids, args.link)
    return serve.serve_cia402(ids, args.interface, args.channel, eds=args.eds)


if __name__ == "__main__":
    sys.exit(main())
