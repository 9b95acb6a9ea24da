"""Sweep seeds on one or more configs and read the aggregate: each measure's mean and spread.

    python examples/sweep_aggregate.py [--seeds 0-7] [--config FILE ...] [--out sweeps/example]
"""

import argparse
from pathlib import Path

import pointing

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--seeds", default="0-7")
parser.add_argument("--config", action="append", help="a config to sweep (default: the built-in defaults)")
parser.add_argument("--out", type=Path, default=Path("sweeps/example"))
parser.add_argument("--jobs", type=int)
args = parser.parse_args()

aggregate = pointing.sweep(args.seeds, args.config or ["defaults"], out=args.out, jobs=args.jobs)
for label, config in aggregate["aggregate"].items():
    print(f"{label}: {config['finished']} runs finished, {config['failed']} failed")
    for measure in ("pointing_success_rate", "reach_success_rate", "neurons_at_reaching_end"):
        s = config["measures"][measure]
        if s["n"]:
            low, high = s["ci95"]
            print(f"  {measure}: mean {s['mean']:.3g} [95 % CI {low:.3g}, {high:.3g}], range {s['min']:g}-{s['max']:g}")
