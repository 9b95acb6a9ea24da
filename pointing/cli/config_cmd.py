"""`pointing config`: print the defaults or an example, or check a file and print it resolved;
`pointing layout`: write a Foxglove layout. Both hand out what the package holds."""

from __future__ import annotations

import argparse
import json
import sys

from hal.files import atomic_write_text
from pointing import assets
from pointing.setup.config import as_dict, config_hash, load
from pointing.setup.defaults import render_defaults


def main(args: argparse.Namespace) -> int:
    if args.defaults:
        print(render_defaults(), end="")
        return 0
    if args.example:
        print(assets.example_config(args.example), end="")
        return 0
    config = load(args.check)
    print(json.dumps({"file": str(args.check), "config_hash": config_hash(config),
                      "config": as_dict(config)}, indent=2))
    return 0


def layout(args: argparse.Namespace) -> int:
    """Writes the layout to `--out` (atomically) and says where on stderr; OSError (exit 2,
    naming the path) when it cannot be written."""
    atomic_write_text(args.out, assets.text(assets.LAYOUTS["studio-1.48" if args.studio else "foxglove"]))
    print(f"pointing: wrote {args.out}; in Foxglove: Layout -> Import, then open a run's session.mcap",
          file=sys.stderr)
    return 0
