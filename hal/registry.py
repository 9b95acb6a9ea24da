"""Backends opened by name, the way python-can maps interface names to modules.

Each entry is a module path, imported only when asked for, so the HAL never depends on a
backend. A backend module provides `Options` (a strict schema for its own config section)
and `open_robot(spec, options) -> Robot`.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import pydantic

from hal.camera import Camera
from hal.config_error import ConfigError, validate
from hal.demonstrator import Demonstrator
from hal.geometry import PointingCriterion
from hal.safety import SafeArm
from hal.spec import ArmSpec, CameraSpec, SafetySpec
from hal.truth import GroundTruth, Resumable

BACKENDS: dict[str, str] = {
    "sim": "sim_backend.backend",
    "serial": "hal.serial_backend",
    "serial-emu": "sim_backend.emulated_serial",
    "can": "hal.can_backend",
    "can-emu": "sim_backend.emulated_can",
}


@dataclass(frozen=True)
class RobotSpec:
    """Everything a backend needs to know about the robot, in SI units."""

    arm: ArmSpec
    safety: SafetySpec
    camera: CameraSpec
    pointing: PointingCriterion
    rest_pose: tuple[float, float]
    seed: int = 0


@dataclass
class Robot:
    """An opened backend: the arm behind its safety layer, the camera, the demonstrator."""

    name: str
    arm: SafeArm
    camera: Camera
    demonstrator: Demonstrator
    truth: GroundTruth | None = None
    resumable: Resumable | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    def identity(self) -> dict[str, str]:
        """The devices this robot is made of, as a calibration file records them."""
        return {"backend": self.name, **self.arm.identity(), **self.camera.identity()}

    def close(self) -> None:
        for device in (self.arm, self.camera):
            try:
                device.close()
            except Exception:  # noqa: BLE001 - close everything even if one fails
                pass
        closer = self.extras.get("close")
        if callable(closer):
            closer()

    def __enter__(self) -> Robot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _module(name: str) -> ModuleType:
    if name not in BACKENDS:
        raise ConfigError("--backend", name, f"no such backend in this build (available: {', '.join(BACKENDS)})")
    return importlib.import_module(BACKENDS[name])


def options_model(name: str) -> type[pydantic.BaseModel]:
    return _module(name).Options


def validate_options(name: str, section: Mapping[str, Any], source: str) -> pydantic.BaseModel:
    """Check a backend's own config section at the edge, before anything is opened."""
    return validate(options_model(name), section, source, prefix=_module(name).SECTION)


def section_name(name: str) -> str:
    return _module(name).SECTION


def open_robot(name: str, spec: RobotSpec, options: pydantic.BaseModel) -> Robot:
    return _module(name).open_robot(spec, options)
