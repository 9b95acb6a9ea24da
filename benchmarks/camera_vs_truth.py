"""The camera evaluation against the truth, on the same fresh targets of one finished run.

A script, not a test:  .venv/bin/python benchmarks/camera_vs_truth.py RUN_DIR [--targets N]
                       [--calibration FILE] [--lens-height-m H]

RUN_DIR is a finished sim run (`pointing run --out RUN_DIR`). Its learned map is evaluated
twice on the sim, both with the scripted demonstrator:

1. `truth`: the evaluation every sim run gets (the simulator places its own targets).
2. `camera`: the lab's method. The demonstrator puts the object at spots drawn from the
   evaluation's seed; the object's table position is read from its pixel, through the
   backend's camera model (no calibration) or through a calibration's workspace fit,
   corrected for parallax by the lens height given (the lab's path). On each of these very
   targets the truth is judged as well (`against_truth`), so the two judgements of the same
   pose are compared target by target.

It prints both evaluations and, for the camera's targets, pointing success and the angle error
by camera and by truth, and how far the camera put the object from where it truly was.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from calibration import calfile
from pointing.learner.sensorimotor import SensorimotorMap
from pointing.run import checkpoint as ckpt
from pointing.run.directory import RunDirectory
from pointing.run.evaluation import evaluate
from pointing.setup.config import config_hash, derive


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--targets", type=int, default=200, help="of each kind (default 200)")
    parser.add_argument("--calibration", type=Path, help="read the object through this file's workspace fit")
    parser.add_argument("--lens-height-m", type=float, default=1.0,
                        help="with --calibration: the lens above the table, m (default: the sim's 1.0); 0 = no "
                             "parallax correction")
    args = parser.parse_args()
    directory = RunDirectory(args.run_dir)
    config = directory.load_config()
    loaded = ckpt.read(directory.checkpoint, config_hash(config))
    sensorimotor = SensorimotorMap.from_arrays(loaded.map_arrays, str(directory.checkpoint))
    n, seed = args.targets, config.evaluation.seed
    truth = evaluate(config, sensorimotor, seed=seed, reach_targets=n, point_targets=n, method="truth")
    workspace = None
    if args.calibration is not None:
        cal = calfile.read(args.calibration)
        workspace = None if cal.workspace is None else cal.workspace.plane_to_image
        if args.lens_height_m:
            config = derive(config, {"evaluation": {"camera_height_m": args.lens_height_m}}, "--lens-height-m")
    camera = evaluate(config, sensorimotor, seed=seed, reach_targets=n, point_targets=n, method="camera",
                      workspace=workspace, against_truth=True)
    print(json.dumps({"truth": truth, "camera": camera}, indent=1))
    same = camera["against_truth"]
    print(f"\non the camera's {n} pointing targets: success {camera['pointing_success_rate']} by camera, "
          f"{same['pointing_success_rate']} by truth; angle error mean {camera['pointing_angle_error_deg']['mean']} "
          f"against {same['pointing_angle_error_deg']['mean']} deg; the object placed "
          f"{same['object_xy_error_m']['mean']} m (mean, p95 {same['object_xy_error_m']['p95']}) from where the "
          "camera read it", file=sys.stderr)


if __name__ == "__main__":
    main()
