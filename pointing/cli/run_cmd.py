"""`pointing run`, `pointing evaluate` and `pointing plots`: the experiment as a user runs it
(the run itself is `pointing.run.launch`, which a sweep's runs take too)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rich.console import Console

from hal.config_schema import ConfigError
from pointing.learner.sensorimotor import SensorimotorMap
from pointing.run import checkpoint as ckpt
from pointing.run.directory import RunDirectory
from pointing.run.evaluation import evaluate
from pointing.run.launch import RunRequest, draw, launch, prepare, workspace_fit
from pointing.setup.calibrated import load_use
from pointing.setup.config import accepted_hashes, derive

console = Console(stderr=True)


def request_of(args: argparse.Namespace) -> RunRequest:
    """`pointing run`'s flags as the request `pointing.run.launch` takes."""
    return RunRequest(config=args.config, out=args.out, resume=args.resume, backend=args.backend, seed=args.seed,
                      episodes=args.episodes, demonstrator=args.demonstrator, calibration=args.calibration,
                      accept_calibration=args.accept_calibration, live_port=args.live_port if args.live else None)


def run(args: argparse.Namespace) -> int:
    return launch(prepare(request_of(args)))


def evaluate_run(run_dir: Path, *, seed: int | None = None, reach_targets: int | None = None,
                 point_targets: int | None = None, method: str | None = None) -> dict[str, Any]:
    """A run's learned state on fresh targets (`pointing evaluate`, `pointing.evaluate`).

    Raises ConfigError for a directory without a readable checkpoint of this config."""
    directory = RunDirectory(run_dir)
    config = directory.load_config()
    loaded = ckpt.read(directory.checkpoint, accepted_hashes(config))
    try:
        sensorimotor = SensorimotorMap.from_arrays(loaded.map_arrays, str(directory.checkpoint))
    except ValueError as exc:
        raise ConfigError(str(directory.checkpoint), "", f"checkpoint refused: {exc}") from None
    if not loaded.meta.get("state", {}).get("finished"):
        console.print(f"{directory.path}: the run has not finished; evaluating its last checkpoint")
    if method is not None:
        config = derive(config, {"evaluation": {"method": method}}, "--method")
    own = directory.calibration()
    return evaluate(
        config, sensorimotor,
        seed=config.evaluation.seed if seed is None else seed,
        reach_targets=reach_targets, point_targets=point_targets,
        workspace=workspace_fit(None if own is None else load_use(own, True)),
    )


def evaluate_cmd(args: argparse.Namespace) -> int:
    result = evaluate_run(args.run_dir, seed=args.seed, reach_targets=args.reach_targets,
                          point_targets=args.point_targets, method=args.method)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:>26}: {value}")
    return 0


def finished_metrics(directory: RunDirectory) -> dict[str, Any]:
    """A finished run's metrics.json; ConfigError (naming the file) when there is none."""
    metrics = directory.finished_metrics()
    if metrics is None:
        raise ConfigError(str(directory.file(RunDirectory.METRICS)), "", "missing or not JSON; has the run finished?")
    return metrics


def plots_cmd(args: argparse.Namespace) -> int:
    directory = RunDirectory(args.run_dir)
    metrics = finished_metrics(directory)
    for path in draw(metrics, directory.figures):
        print(path)
    return 0
