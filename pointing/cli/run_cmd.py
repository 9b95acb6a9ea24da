"""`pointing run`, `pointing evaluate` and `pointing plots`: the experiment as a user runs it
(the run itself is `pointing.run.launch`, which a sweep's runs take too)."""

from __future__ import annotations

import argparse
import json

from rich.console import Console

from hal.config_schema import ConfigError
from pointing.learner.sensorimotor import SensorimotorMap
from pointing.run import checkpoint as ckpt
from pointing.run.directory import RunDirectory
from pointing.run.evaluation import evaluate
from pointing.run.launch import RunRequest, draw, launch, prepare, workspace_fit
from pointing.setup.calibrated import load_use
from pointing.setup.config import config_hash, derive

console = Console(stderr=True)


def request_of(args: argparse.Namespace) -> RunRequest:
    """`pointing run`'s flags as the request `pointing.run.launch` takes."""
    return RunRequest(config=args.config, out=args.out, resume=args.resume, backend=args.backend, seed=args.seed,
                      episodes=args.episodes, demonstrator=args.demonstrator, calibration=args.calibration,
                      accept_calibration=args.accept_calibration, live_port=args.live_port if args.live else None)


def run(args: argparse.Namespace) -> int:
    return launch(prepare(request_of(args)))


def evaluate_cmd(args: argparse.Namespace) -> int:
    directory = RunDirectory(args.run_dir)
    config = directory.load_config()
    loaded = ckpt.read(directory.checkpoint, config_hash(config))
    try:
        sensorimotor = SensorimotorMap.from_arrays(loaded.map_arrays, str(directory.checkpoint))
    except ValueError as exc:
        raise ConfigError(str(directory.checkpoint), "", f"checkpoint refused: {exc}") from None
    if not loaded.meta.get("state", {}).get("finished"):
        console.print(f"{directory.path}: the run has not finished; evaluating its last checkpoint")
    if args.method is not None:
        config = derive(config, {"evaluation": {"method": args.method}}, "--method")
    own = directory.calibration()
    result = evaluate(
        config, sensorimotor,
        seed=config.evaluation.seed if args.seed is None else args.seed,
        reach_targets=args.reach_targets, point_targets=args.point_targets,
        workspace=workspace_fit(None if own is None else load_use(own, True)),
    )
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:>26}: {value}")
    return 0


def plots_cmd(args: argparse.Namespace) -> int:
    directory = RunDirectory(args.run_dir)
    metrics = directory.finished_metrics()
    if metrics is None:
        raise ConfigError(str(directory.file(RunDirectory.METRICS)), "", "missing or not JSON; has the run finished?")
    for path in draw(metrics, directory.figures):
        print(path)
    return 0
