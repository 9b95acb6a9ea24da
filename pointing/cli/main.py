"""The `pointing` command line. Bad input exits with status 2 and one line naming the
file, the key and what is allowed; a device fault exits with 1 after the arm is stopped."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from hal.config_schema import ConfigError
from hal.errors import HalError
from hal.registry import BACKENDS



def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", choices=list(BACKENDS), help="overrides the config's backend")
    parser.add_argument("--config", type=Path, help="pointing.toml (default: built-in defaults)")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pointing", description="A lab arm that learns to point the way an infant does (Chao et al., 2014)."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    config = sub.add_parser("config", help="print or check the configuration")
    group = config.add_mutually_exclusive_group(required=True)
    group.add_argument("--defaults", action="store_true", help="print the complete default pointing.toml")
    group.add_argument("--check", type=Path, metavar="FILE", help="validate FILE and print it resolved")

    look = sub.add_parser("look", help="take one frame, run the vision, save it with a mask overlay")
    _add_common(look)
    look.add_argument("--pose", nargs=2, type=float, metavar=("J1_DEG", "J2_DEG"))
    look.add_argument("--object", nargs=2, type=float, metavar=("X_M", "Y_M"))
    look.add_argument("--out", type=Path, default=Path("look"), help="directory for the PNGs")
    look.add_argument("--json", action="store_true", help="print one JSON object")

    emulate = sub.add_parser("emulate", help="run a firmware emulator as a process of its own")
    kinds = emulate.add_subparsers(dest="firmware", required=True)
    dxl = kinds.add_parser("dynamixel", help="a chain of XM430 servos on a pseudo-terminal")
    dxl.add_argument("--ids", default="1,2,3,4,5,6", help="servo ids, e.g. 1,2,3,4,5,6 or 1-6")
    dxl.add_argument("--link", type=Path, help="also make PATH a symbolic link to the terminal")
    can_ = kinds.add_parser("cia402", help="CiA 402 drives on a python-can bus")
    can_.add_argument("--interface", required=True, help="python-can interface, e.g. socketcan")
    can_.add_argument("--channel", required=True, help="python-can channel, e.g. vcan0")
    can_.add_argument("--nodes", default="1-6", help="node ids, e.g. 1-6")

    from pointing.cli import calibrate_cmd
    from pointing.cli.run_cmd import add_parsers

    add_parsers(sub, _add_common)
    calibrate_cmd.add_parser(sub, _add_common)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "config":
            from pointing.cli import config_cmd

            return config_cmd.main(args)
        if args.command == "look":
            from pointing.cli import look_cmd

            return look_cmd.main(args)
        if args.command == "emulate":
            return _emulate(args)
        if args.command == "calibrate":
            from pointing.cli import calibrate_cmd

            return calibrate_cmd.main(args)
        from pointing.cli import run_cmd

        handlers = {"run": run_cmd.run, "evaluate": run_cmd.evaluate_cmd, "plots": run_cmd.plots_cmd}
        return handlers[args.command](args)
    except ConfigError as exc:
        print(f"pointing: error: {exc}", file=sys.stderr)
        return 2
    except HalError as exc:
        print(f"pointing: device error: {exc}", file=sys.stderr)
        return 1


def _emulate(args: argparse.Namespace) -> int:
    from firmware_iface import serve

    flag = "--ids" if args.firmware == "dynamixel" else "--nodes"
    try:
        ids = serve.parse_ids(args.ids if args.firmware == "dynamixel" else args.nodes)
    except ValueError as exc:
        raise ConfigError(flag, "", str(exc)) from None
    if args.firmware == "dynamixel":
        return serve.serve_dynamixel(ids, args.link)
    return serve.serve_cia402(ids, args.interface, args.channel)


if __name__ == "__main__":
    sys.exit(main())
