"""The experiment on serial-emu with a chain of each Dynamixel model, and one mixed chain.

A script, not a test:  .venv/bin/python benchmarks/dynamixel_models.py [--episodes N] [--seed N]
                                                                        [--only NAME ...]

Each chain is `[sim.dynamixel] models` set to six servos of one model (the nine models of
`firmware_iface.dynamixel.models`), then one mixed chain; nothing else in the config changes:
the arm reads each servo's model at ping. Each is one ordinary `pointing run --backend
serial-emu` (a process of its own, its evaluation included) in a temporary directory, one
after another. Without `--episodes` it is the full default run (the config's episodes).

Printed per chain: whether it finished, the episodes that ended in a capture, the evaluation's
reach and pointing success, the line's requests, retried late replies and device faults, the
wall time, and whether its metrics (wall time and the wall-clock retry counters aside) equal
the XM430-W350 chain's, and where they differ if not. They should: on serial-emu the
servos' goals drive the simulated arm and the physics says where it is, so the model changes
what the arm reads and writes at bring-up (the table it names registers by), never the motion.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from firmware_iface.dynamixel.models import MODEL_NAMES

MIXED = ("XM540-W270", "XM540-W270", "XL430-W250", "XC430-W150", "XL330-M288", "XH430-W350")


def chains(only: list[str] | None) -> dict[str, tuple[str, ...]]:
    every = {name: (name,) * 6 for name in MODEL_NAMES}
    every["mixed"] = MIXED
    return {k: v for k, v in every.items() if not only or k in only}


def run_chain(models: tuple[str, ...], episodes: int | None, seed: int) -> tuple[dict[str, Any], float, str]:
    """(metrics, wall seconds, the arm's identity) of one run on this chain. Raises
    RuntimeError with the run's last words when it fails."""
    with tempfile.TemporaryDirectory(prefix="dynamixel-models-") as tmp:
        config, run_dir = Path(tmp) / "chain.toml", Path(tmp) / "run"
        config.write_text(f"[sim.dynamixel]\nmodels = {json.dumps(list(models))}\n")
        argv = [sys.executable, "-m", "pointing.cli", "run", "--backend", "serial-emu", "--config", str(config),
                "--seed", str(seed), "--out", str(run_dir)]
        if episodes is not None:
            argv += ["--episodes", str(episodes)]
        t0 = time.perf_counter()
        done = subprocess.run(argv, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            raise RuntimeError(f"{models}: pointing run exited {done.returncode}: {done.stderr[-2000:]}")
        metrics = json.loads((run_dir / "metrics.json").read_text())
        events = (json.loads(line) for line in (run_dir / "events.jsonl").read_text().splitlines())
        identity = next(e["identity"]["arm"] for e in events if e["kind"] == "devices")
    return metrics, wall, identity


# The client's reply timeouts are wall time (sim_backend.emulated_serial): on a loaded machine a
# late reply is retried, which changes these counters and nothing else. Shown, not compared.
WALL_CLOCK_COUNTERS = ("timeouts", "retries", "skipped_replies", "merged_sync_reads")


def comparable(metrics: dict[str, Any]) -> dict[str, Any]:
    kept = {k: v for k, v in metrics.items() if k not in ("wall_time_s", "config_hash")}
    line = {k: v for k, v in kept["line_faults"]["dynamixel"].items() if k not in WALL_CLOCK_COUNTERS}
    return {**kept, "line_faults": {**kept["line_faults"], "dynamixel": line}}


def differences(a: Any, b: Any, path: str = "") -> list[str]:
    """The paths (a.b.c) at which two metrics documents differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b)) for d in differences(a.get(k), b.get(k), f"{path}.{k}".lstrip("."))]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{path}[{i}]")]
    return [] if a == b else [path]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, help="episodes per run (default: the config's, a full run)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", nargs="*", help="these chains only: model names, or 'mixed'")
    args = parser.parse_args()
    reference: dict[str, Any] | None = None
    print(f"serial-emu, seed {args.seed}, episodes {args.episodes or 'as configured'}")
    header = (f"{'chain':<12} {'finished':>8} {'captured':>9} {'reach':>6} {'point':>6} {'requests':>9} "
              f"{'retries':>7} {'faults':>6} {'wall s':>7}  same as XM430-W350")
    print(header)
    failed = 0
    for name, models in chains(args.only).items():
        metrics, wall, identity = run_chain(models, args.episodes, args.seed)
        if name == "XM430-W350":
            reference = comparable(metrics)
        diff = [] if reference is None else differences(reference, comparable(metrics))
        same = "-" if reference is None else ("yes" if not diff else "NO")
        pointing, evaluation = metrics["pointing"], metrics["evaluation"]
        line = metrics["line_faults"]["dynamixel"]
        captured = f"{sum(pointing['episode_success'])}/{pointing['episodes']}"
        print(f"{name:<12} {metrics['finished']!s:>8} {captured:>9} {evaluation['reach_success_rate']:>6.3f} "
              f"{evaluation['pointing_success_rate']:>6.3f} {line['requests']:>9} {line['retries']:>7} "
              f"{line['device_faults']:>6} {wall:>7.1f}  {same}")
        print(f"{'':<12} arm: {identity}")
        if diff:
            print(f"{'':<12} differs at: {', '.join(diff[:8])}{' ...' if len(diff) > 8 else ''}")
        failed += (not metrics["finished"]) or line["device_faults"] > 0 or same == "NO"
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
