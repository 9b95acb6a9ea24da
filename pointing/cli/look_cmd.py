"""`pointing look`: one frame through the vision, saved with a mask overlay.

On the sim it also prints where the balls truly are, so anyone can see how far off the
vision is before trusting it with an experiment.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable

import cv2
import numpy as np

from hal.config_schema import ConfigError
from hal.demonstrator import Placement
from hal.files import atomic_write_png
from pointing.perception.vision import Blob, Detections, Segmenter
from pointing.run.runner import open_backend, start_devices
from pointing.setup.build_vision import vision_params
from pointing.setup.config import load

HAND_BGR = (0, 140, 255)
OBJECT_BGR = (180, 60, 255)


def overlay(image: np.ndarray, detections: Detections) -> np.ndarray:
    """The frame dimmed, each colour's mask painted over it, each blob marked with a square."""
    out = (image * 0.5).astype(np.uint8)
    masks = detections.masks
    for mask, colour, blob in (
        (masks.hand if masks else None, HAND_BGR, detections.hand),
        (masks.object if masks else None, OBJECT_BGR, detections.object),
    ):
        if mask is not None:
            out[mask > 0] = colour
        if blob is not None:
            x, y, w, h = blob.bbox
            cv2.rectangle(out, (x - 2, y - 2), (x + w + 1, y + h + 1), (255, 255, 255), 1)
            cv2.drawMarker(out, (round(blob.centre[0]), round(blob.centre[1])), (255, 255, 255),
                           cv2.MARKER_CROSS, 8, 1)
    return out


def _point(value: np.ndarray | None) -> list[float] | None:
    return None if value is None else [round(float(v), 3) for v in value]


def _seen(blob: Blob | None, true_px: Callable[[], np.ndarray | None] | None) -> dict[str, list[float] | None]:
    """Where a ball was detected and, when the backend knows (`true_px`), where it truly is."""
    return {
        "detected_px": _point(None if blob is None else np.array(blob.centre)),
        "true_px": _point(None if true_px is None else true_px()),
    }


def main(args: argparse.Namespace) -> int:
    config = load(args.config, {"backend": args.backend})
    robot = open_backend(config)
    try:
        start_devices(robot)
        if args.object is not None:
            if robot.truth is None:
                raise ConfigError("--object", f"{args.object}",
                                  f"the {config.backend} backend cannot place objects; put it there by hand")
            robot.truth.place_object(np.array(args.object, dtype=float))
        elif robot.truth is not None:
            robot.demonstrator.place(Placement.IN_REACH)
        if args.pose is not None:
            result = robot.arm.move_to(np.radians(args.pose))
            if result.target.clipped:
                print("pose clipped: " + "; ".join(result.target.reasons), file=sys.stderr if args.json else sys.stdout)
        frame = robot.camera.read_latest()
        detections = Segmenter(vision_params(config)).detect(frame.image, with_masks=True)
        truth = robot.truth
        seen = {
            "hand": _seen(detections.hand, truth.fingertip_px if truth else None),
            "object": _seen(detections.object, truth.object_px if truth else None),
        }
        args.out.mkdir(parents=True, exist_ok=True)
        frame_path, overlay_path = args.out / "frame.png", args.out / "overlay.png"
        atomic_write_png(frame_path, frame.image)
        atomic_write_png(overlay_path, overlay(frame.image, detections))
        joints_deg = [round(float(v), 3) for v in np.degrees(robot.arm.read().positions)]
    finally:
        robot.close()
    if args.json:
        report = {**seen, "joints_deg": joints_deg, "frame": str(frame_path), "overlay": str(overlay_path)}
        print(json.dumps(report))
        return 0
    for name in ("hand", "object"):
        entry = seen[name]
        line = f"{name:>6}: detected {entry['detected_px']}"
        if entry["true_px"] is not None:
            line += f"  true {entry['true_px']}"
            if entry["detected_px"] is not None:
                line += f"  off by {math.dist(entry['detected_px'], entry['true_px']):.2f} px"
        print(line)
    print(f"joints: J1 {joints_deg[0]} deg, J2 {joints_deg[1]} deg")
    print(f" frame: {frame_path}\noverlay: {overlay_path}")
    return 0
