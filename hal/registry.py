"""Backends opened by name, the way python-can keeps its interfaces in one table.

`BACKENDS` holds one `BackendDescriptor` per backend: its name, the config section it reads,
its options model and its opener. Everything else that needs a backend's identity (the
config's `backend` key, the CLI's `--backend` choices, the sections `config --defaults`
prints, the contract suite's parameters) is derived from this table, so a backend's name is
written here and nowhere else. The module behind a descriptor is imported only when its
options or its opener are asked for, so the HAL never depends on a backend and a command
that opens none imports none.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import ModuleType
from typing import TYPE_CHECKING, Any

from hal.config_error import ConfigError

if TYPE_CHECKING:  # the table is read by `--help`; the interfaces come with a backend
    import pydantic

    from hal.arm import ArmInterface
    from hal.camera import Camera
    from hal.demonstrator import Demonstrator, PersonSpec
    from hal.geometry import PointingCriterion
    from hal.spec import ArmSpec, CameraSpec, SafetySpec
    from hal.truth import GroundTruth, Hands, Resumable


@dataclass(frozen=True)
class RobotSpec:
    """Everything a backend needs to know about the robot, in SI units."""

    arm: ArmSpec
    safety: SafetySpec
    camera: CameraSpec
    pointing: PointingCriterion
    rest_pose: tuple[float, float]
    seed: int = 0
    # The person at the keyboard and how they watch; None: the backend's own demonstrator
    # (scripted where the world is simulated). A simulated world with a person is a rehearsal.
    person: PersonSpec | None = None


@dataclass
class Robot:
    """An opened backend: the arm behind its safety layer, the camera, the demonstrator."""

    arm: ArmInterface
    camera: Camera
    demonstrator: Demonstrator
    name: str = ""  # the backend's registry name, set by BackendDescriptor.open
    truth: GroundTruth | None = None
    resumable: Resumable | None = None
    hands: Hands | None = None  # a simulated person's (homing under --auto); a lab's person is asked
    # What else the backend opened (a world, an emulator, a bus), closed after the devices, in order.
    on_close: list[Callable[[], None]] = field(default_factory=list)

    def identity(self) -> dict[str, str]:
        """The devices this robot is made of, as a calibration file records them."""
        return {"backend": self.name, **self.arm.identity(), **self.camera.identity()}

    def close(self) -> None:
        """Close the devices, then what the backend opened beside them. A device that fails to
        close does not keep the rest open; a failing hook raises once every hook has run."""
        for device in (self.arm, self.camera):
            try:
                device.close()
            except Exception:  # noqa: BLE001 - close everything even if one fails
                pass
        failed: BaseException | None = None
        for hook in self.on_close:
            try:
                hook()
            except Exception as exc:  # noqa: BLE001 - the others still close; the first failure is raised
                failed = failed or exc
        if failed is not None:
            raise failed

    def __enter__(self) -> Robot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class BackendDescriptor:
    """One backend: what it is called, which config section it reads, and where its code is.

    `module` provides `Options` (the strict schema of its section) and
    `open_robot(spec, options) -> Robot`.
    """

    name: str
    section: str
    module: str
    summary: str
    simulated: bool  # a simulated world places its own object and knows the truth
    device_env: str | None = None  # names the real device for the contract tests; None: none needed
    device_option: str | None = None  # the option of its section that `device_env`'s value fills
    # Where homing's zero offsets live inside the section (attribute path); None: it has none.
    zero_offsets: tuple[str, ...] | None = None

    def _load(self) -> ModuleType:
        return importlib.import_module(self.module)

    @property
    def options_model(self) -> type[pydantic.BaseModel]:
        model: type[pydantic.BaseModel] = self._load().Options
        return model

    def validate_options(self, section: Mapping[str, Any], source: str) -> pydantic.BaseModel:
        """Check this backend's own config section at the edge, before anything is opened.
        Raises ConfigError naming `source`, the key and what is allowed."""
        from hal.config_schema import validate

        return validate(self.options_model, section, source, prefix=self.section)

    def open(self, spec: RobotSpec, options: pydantic.BaseModel) -> Robot:
        """The backend's robot, its devices unconfigured. Raises DeviceFault (a device cannot be
        opened: a port, a bus, a camera) and ConfigError (options the devices refuse)."""
        robot: Robot = self._load().open_robot(spec, options)
        robot.name = self.name  # a backend's name is written here only, not in its module
        return robot


BACKENDS: dict[str, BackendDescriptor] = {
    d.name: d
    for d in (
        BackendDescriptor("sim", "sim", "sim_backend.backend", "the PyBullet world", simulated=True),
        BackendDescriptor("can-emu", "sim", "sim_backend.emulated_can",
                          "the CiA 402 code against emulated drives on python-can's virtual bus", simulated=True,
                          zero_offsets=("cia402", "zero_offset_counts")),
        BackendDescriptor("serial-emu", "sim", "sim_backend.emulated_serial",
                          "the Dynamixel code against an emulated servo chain on a pseudo-terminal", simulated=True,
                          zero_offsets=("dynamixel", "zero_offset_ticks")),
        BackendDescriptor("feetech-emu", "sim", "sim_backend.emulated_feetech",
                          "the Feetech STS code against an emulated STS3215 chain on a pseudo-terminal",
                          simulated=True, zero_offsets=("feetech", "zero_offset_ticks")),
        BackendDescriptor("can", "can", "hal.lab.can_robot", "the lab's arm on CiA 402 drives over CANopen",
                          simulated=False, device_env="POINTING_TEST_CAN_CHANNEL", device_option="channel",
                          zero_offsets=("zero_offset_counts",)),
        BackendDescriptor("serial", "serial", "hal.lab.serial_robot", "the lab's arm on Dynamixel servos",
                          simulated=False, device_env="POINTING_TEST_SERIAL_PORT", device_option="port",
                          zero_offsets=("zero_offset_ticks",)),
        BackendDescriptor("feetech", "feetech", "hal.lab.feetech_robot",
                          "the lab's arm on Feetech STS servos (STS3215: SO-100 / SO-101)", simulated=False,
                          device_env="POINTING_TEST_FEETECH_PORT", device_option="port",
                          zero_offsets=("zero_offset_ticks",)),
    )
}

BACKEND_SECTIONS: tuple[str, ...] = tuple(dict.fromkeys(d.section for d in BACKENDS.values()))


def backend(name: str) -> BackendDescriptor:
    """The descriptor of a backend by name; an unknown name is a user error."""
    try:
        return BACKENDS[name]
    except KeyError:
        allowed = ", ".join(BACKENDS)
        raise ConfigError("--backend", name, f"no such backend in this build (allowed: {allowed})") from None


def open_robot(name: str, spec: RobotSpec, options: pydantic.BaseModel) -> Robot:
    """Open the backend called `name` (nothing configured or activated yet).

    Args:
        name: a key of `BACKENDS`.
        spec: the robot in SI units (`pointing.setup.config.robot_spec` makes it from a config).
        options: the backend's own section, validated by its `options_model`.

    Returns:
        the `Robot`: its arm (behind the safety layer), camera and demonstrator; close it, or
        use it as a context manager.

    Raises:
        ConfigError: no backend of that name.
        HalError: a device could not be opened.
    """
    return backend(name).open(spec, options)
