"""`pointing config`: print the defaults, or check a file and print it resolved."""

from __future__ import annotations

import argparse
import json

from pointing.setup.config import as_dict, config_hash, load
from pointing.setup.defaults import render_defaults


def main(args: argparse.Namespace) -> int:
    if args.defaults:
        print(render_defaults(), end="")
        return 0
    config = load(args.check)
    print(json.dumps({"file": str(args.check), "config_hash": config_hash(config),
                      "config": as_dict(config)}, indent=2))
    return 0
