"""`pointing.open_robot`: any registered backend, by name, as a context manager.

A thin layer over what the commands use: `pointing.setup.config.load` and `derive` for the
config, `hal.registry.open_robot` for the backend, the safety layer for every move and the
run's own vision for `detect`. Angles are `pointing.Degrees`, lengths metres, image
positions pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pointing.api.angles import Degrees, Joints, degrees

if TYPE_CHECKING:
    from hal.registry import Robot as HalRobot
    from hal.types import Frame
    from pointing.setup.config import Config


@dataclass(frozen=True)
class Move:
    """What a move did.

    Attributes:
        reached: where the arm stands after the move (measured).
        asked: what was asked for.
        clipped: whether the safety layer changed the goal (a limit or the rate).
        reasons: why, one entry per limit that acted.
    """

    reached: Joints
    asked: Joints
    clipped: bool
    reasons: tuple[str, ...]


@dataclass(frozen=True)
class Detection:
    """Where the vision sees the fingertip and the object in one frame, in pixels (x, y from
    the image's top left), None where it sees none.

    Attributes:
        hand_px: the fingertip's centre.
        object_px: the object's centre.
        hand_regions: regions of the fingertip's colour (more than one: the hue range also
            catches something else).
        object_regions: regions of the object's colour.
    """

    hand_px: tuple[float, float] | None
    object_px: tuple[float, float] | None
    hand_regions: int
    object_regions: int


def load_config(config: str | Path | Config | None = None, **overrides: Any) -> Config:
    """A validated config: the defaults, a file, or a config already loaded, with changes.

    Args:
        config: None for the built-in defaults, a path to a `pointing.toml`, or a `Config`.
        **overrides: tables or keys laid over it in the file's form, e.g. `seed=3`,
            `learner={"episodes": 4}`, `backend="serial-emu"`; a table given in part keeps
            the keys it leaves out.

    Returns:
        the resolved `pointing.setup.config.Config`.

    Raises:
        hal.config_error.ConfigError: the file or an override is invalid (one line naming the
            file, the key and what is allowed).
    """
    from pointing.setup.config import Config, derive, load

    base = config if isinstance(config, Config) else load(None if config is None else Path(config))
    return derive(base, overrides, "overrides") if overrides else base


def open_robot(backend: str = "sim", config: str | Path | Config | None = None, **overrides: Any) -> Robot:
    """Open a backend by name, configured, its arm active and ready to move.

    Use it as a context manager, so the arm is stopped and the devices closed whatever
    happens: `with pointing.open_robot("sim") as robot: ...`.

    Args:
        backend: a registered backend's name: `sim`, `serial-emu`, `can-emu` (no hardware),
            `serial`, `can` (the lab's arm); see `hal.registry.BACKENDS`.
        config: None (defaults), a path to a `pointing.toml`, or a `Config`.
        **overrides: config changes, as for `load_config`.

    Returns:
        an open `Robot`.

    Raises:
        hal.config_error.ConfigError: an unknown backend, or an invalid config.
        hal.errors.HalError: a device could not be opened or configured (e.g. no port).
    """
    from pointing.run.runner import open_backend, start_devices

    resolved = load_config(config, **overrides, backend=backend)
    hal_robot = open_backend(resolved)
    try:
        start_devices(hal_robot)
    except BaseException:
        hal_robot.close()
        raise
    return Robot(hal_robot, resolved)


class Robot:
    """An open backend: the arm behind its safety layer, the camera and the vision.

    Made by `open_robot`. Every move goes through the safety layer (limits, rate limit,
    e-stop), so a goal outside the limits is clipped and says so in `Move.clipped`.

    Attributes:
        config: the resolved config it was opened with.
        hal: the HAL's robot underneath (`arm`, `camera`, `demonstrator`, `truth` on a
            simulated backend), in the HAL's SI units (radians).
    """

    def __init__(self, hal_robot: HalRobot, config: Config) -> None:
        self.hal = hal_robot
        self.config = config
        self._segmenter: Any = None

    @property
    def backend(self) -> str:
        """The backend's registry name."""
        return self.hal.name

    def joints(self) -> Joints:
        """J1 and J2 as the encoders read them now, in degrees.

        Raises:
            hal.errors.HalError: the arm could not be read.
        """
        return Joints.from_radians(self.hal.arm.read().positions)

    def move_to(self, j1: Degrees, j2: Degrees, *, timeout_s: float | None = None) -> Move:
        """Move J1 and J2 to these angles at the rate limit and wait until the arm arrives.

        Args:
            j1: the shoulder angle, `Degrees`.
            j2: the interior elbow angle, `Degrees` (180 is straight).
            timeout_s: give up after this many seconds of the arm's clock (default: the
                config's `[safety] move_timeout_s`).

        Returns:
            the `Move`: where the arm stands, and whether the safety layer clipped the goal.

        Raises:
            TypeError: an angle is not a `Degrees` (a bare number has no unit).
            hal.errors.HalError: the move failed (timeout, e-stop, a held joint moved).
        """
        asked = Joints(degrees(j1, "j1"), degrees(j2, "j2"))
        result = self.hal.arm.move_to(np.array([asked.j1.radians, asked.j2.radians]), timeout=timeout_s)
        return Move(Joints.from_radians(result.state.positions), asked, result.target.clipped,
                    tuple(result.target.reasons))

    def frame(self) -> Frame:
        """The camera's newest frame (`image`: BGR, height x width x 3, uint8).

        Raises:
            hal.errors.StaleFrameError: no frame newer than `[camera] max_frame_age_s`.
        """
        return self.hal.camera.read_latest()

    def detect(self, frame: Frame | None = None) -> Detection:
        """Find the fingertip and the object with the run's own vision.

        Args:
            frame: a frame from `frame()`; None takes a new one.

        Returns:
            the `Detection`, in pixels.

        Raises:
            hal.errors.HalError: no frame could be read.
        """
        from pointing.perception.vision import Segmenter
        from pointing.setup.build_vision import vision_params

        if self._segmenter is None:
            self._segmenter = Segmenter(vision_params(self.config))
        found = self._segmenter.detect((frame or self.frame()).image)
        return Detection(_centre(found.hand), _centre(found.object), found.hand_regions, found.object_regions)

    def place_object(self, x_m: float, y_m: float) -> None:
        """Put the object on the table, in metres from the shoulder (x along the backplane,
        y out into the workspace). Simulated backends only; on a real arm a person places it.

        Args:
            x_m: along the backplane, m (negative: toward the eye's side).
            y_m: out from the backplane, m.

        Raises:
            hal.config_error.ConfigError: the backend cannot place objects.
        """
        from hal.config_error import ConfigError

        if self.hal.truth is None:
            raise ConfigError("place_object", f"({x_m}, {y_m})",
                              f"the {self.backend} backend cannot place objects; put it there by hand")
        self.hal.truth.place_object(np.array([x_m, y_m], dtype=float))

    def close(self) -> None:
        """Stop and close the devices (what leaving the `with` block does)."""
        self.hal.close()

    def __enter__(self) -> Robot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _centre(blob: Any) -> tuple[float, float] | None:
    return None if blob is None else (float(blob.centre[0]), float(blob.centre[1]))
