"""Where the config and a calibration meet: the wizard's proposals, and a run's use of a file.

The config's arm limits are the hardware's (what the arm is opened with while calibrating);
a calibration narrows them and replaces the measured values (hue ranges, workspace box, rest,
eye, cover threshold). A run records the file's hash and refuses a file made with other
devices unless told to accept it.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from operator import attrgetter
from pathlib import Path
from typing import Any

import numpy as np

from calibration import calfile
from calibration.context import Defaults
from calibration.schema import Calibration, JointLimitsCal
from calibration.workspace import apply as plane_to_image
from hal.config_schema import ConfigError
from hal.registry import BACKENDS, backend
from pointing.setup.build_vision import colour_range
from pointing.setup.config import Config, derive


def defaults(config: Config) -> Defaults:
    v, lim = config.vision, config.arm.limits_deg
    return Defaults(
        hand=colour_range(v.hand),
        object=colour_range(v.object),
        min_area_px=v.min_area_px,
        kernel_px=v.kernel_px,
        limits_deg=(lim.j1, lim.j2),
        rest_pose_deg=config.rest.pose_deg,
        rest_radius_px=config.rest.radius_px,
        eye_offset_m=config.pointing.eye_offset_m,
        cover_threshold_px=config.vision.cover_threshold_px,
    )


def apply(config: Config, cal: Calibration, source: str) -> Config:
    """The config with the calibration's measurements in place of its own values.

    Raises ConfigError naming `source`: limits outside the config's hardware limits, a camera
    of another frame size, zero offsets for a backend without any, or values the config refuses.
    """
    changes = _measured(config, cal, source)
    return with_zero(derive(config, changes, f"{source} applied to the config"), cal, source)


def _measured(config: Config, cal: Calibration, source: str) -> dict[str, dict[str, Any]]:
    """The calibration's measurements as changes to the config (`derive`)."""
    changes: defaultdict[str, dict[str, Any]] = defaultdict(dict)
    if cal.limits is not None:
        changes["arm"]["limits_deg"] = _limits_inside_hardware(config, cal.limits, source)
    size = (config.camera.width_px, config.camera.height_px)
    if cal.camera is not None and (cal.camera.width_px, cal.camera.height_px) != size:
        raise ConfigError(source, "camera", f"made for {cal.camera.width_px} x {cal.camera.height_px} frames, the "
                          f"config asks for {config.camera.width_px} x {config.camera.height_px}")
    for ball in ("hand", "object"):
        colour = getattr(cal, ball)
        if colour is not None:
            changes["vision"][ball] = {"hue_deg": list(colour.hue_deg), "saturation_min": colour.saturation_min,
                                       "value_min": colour.value_min}
    if cal.workspace is not None:
        changes["learner"]["input_box_px"] = list(cal.workspace.box_px)
    if cal.rest is not None:
        changes["rest"] = {"pose_deg": list(cal.rest.pose_deg), "radius_px": cal.rest.radius_px}
    if cal.eye is not None:
        changes["pointing"]["eye_offset_m"] = cal.eye.offset_m
        if cal.workspace is not None:
            eye = plane_to_image(np.asarray(cal.workspace.plane_to_image), np.array([[-cal.eye.offset_m, 0.0]]))[0]
            changes["learner"]["eye_px"] = [round(float(v), 3) for v in eye]
    if cal.cover is not None:
        changes["vision"]["cover_threshold_px"] = cal.cover.threshold_px
    return dict(changes)


def _limits_inside_hardware(config: Config, limits: JointLimitsCal, source: str) -> dict[str, list[float]]:
    hardware = (config.arm.limits_deg.j1, config.arm.limits_deg.j2)
    for name, (lo, hi), (hlo, hhi), inside in limits.against(hardware):
        if not inside:
            raise ConfigError(source, f"limits.{name}_deg", f"[{lo:g}, {hi:g}] lies outside the "
                              f"hardware's arm.limits_deg.{name} [{hlo:g}, {hhi:g}] of the config")
    return {"j1": list(limits.j1_deg), "j2": list(limits.j2_deg)}


# Where each backend keeps the zero offsets of its joints (J1, J2 first), as the config names it.
# Which backends keep zero offsets in their config, and where: each descriptor says so.
ZERO_OFFSETS: dict[str, tuple[str, ...]] = {
    name: d.zero_offsets for name, d in BACKENDS.items() if d.zero_offsets is not None
}
MOVING = ("j1", "j2")


def with_zero(config: Config, cal: Calibration | None, source: str) -> Config:
    """The config with the zero offsets homing left for the file (`[zero]`, in_device false) in
    place of its own, for the moving joints; offsets the device holds need nothing here.

    Raises ConfigError naming `source`: offsets for a backend that has none, or offsets its
    section refuses.
    """
    from_file = {} if cal is None or cal.zero is None else {
        j: z.offset for j, z in cal.zero.joints.items() if not z.in_device}
    if not from_file:
        return config
    path = ZERO_OFFSETS.get(config.backend)
    if path is None:
        raise ConfigError(source, "zero", f"holds zero offsets for the file, and the {config.backend} backend has "
                          f"none to set (backends with zero offsets: {', '.join(ZERO_OFFSETS)})")
    offsets = list(attrgetter(".".join(path))(config.backend_options))
    for j, offset in from_file.items():
        offsets[MOVING.index(j)] = offset
    change: dict[str, Any] = {path[-1]: offsets}
    for key in reversed((backend(config.backend).section, *path[:-1])):  # nested as the section is
        change = {key: change}
    return derive(config, change, f"{source} [zero] applied to the config")


@dataclass(frozen=True)
class CalibrationUse:
    """The calibration a run uses: its file, its hash, and whether other devices are accepted."""

    source: Path
    calibration: Calibration
    accept_other_devices: bool = False

    @property
    def sha256(self) -> str:
        return self.calibration.sha256

    def check_devices(self, connected: dict[str, str]) -> None:
        made = self.calibration.devices
        differ = [k for k in sorted(set(made) | set(connected)) if made.get(k) != connected.get(k)]
        if differ and not self.accept_other_devices:
            k = differ[0]
            raise ConfigError(str(self.source), f"devices.{k}",
                              f"made with {made.get(k, '(none)')!r}, connected is {connected.get(k, '(none)')!r}"
                              f"{f' (and {len(differ) - 1} more)' if len(differ) > 1 else ''}; calibrate this "
                              "setup, or pass --accept-calibration to use it anyway")


def load_use(path: Path, accept: bool) -> CalibrationUse:
    return CalibrationUse(Path(path), calfile.read(path), accept)


def described(use: CalibrationUse | None) -> dict[str, Any]:
    return {} if use is None else {"file": str(use.source), "sha256": use.sha256, "created": use.calibration.created}
