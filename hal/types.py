"""Value types that cross the HAL boundary: joint states, frames, command results."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

_FLOAT = np.dtype(float)


def frozen(values: object) -> np.ndarray:
    """`values` as a read-only float array: an array made so (float, owning its data,
    read-only) is itself, since nothing can change it under anyone; anything else is copied.
    The move loop hands each of its set-points to two of these. Raises ValueError or
    TypeError when `values` is not numbers."""
    if type(values) is np.ndarray and values.dtype is _FLOAT and values.base is None and not values.flags.writeable:
        return values
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class JointState:
    """Measured state of the active joints (radians) and of the held ones."""

    names: tuple[str, ...]
    positions: np.ndarray
    timestamp: float
    held: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "positions", frozen(self.positions))
        if self.positions.shape != (len(self.names),):
            raise ValueError(
                f"JointState: {len(self.names)} names but positions of shape {self.positions.shape}"
            )


@dataclass(frozen=True)
class Frame:
    """One camera image in BGR order with the time it was taken and its sequence number.

    `coloured`: boxes (pixel columns x0..x1, rows y0..y1, ends excluded) outside which every
    pixel is grey (R = G = B), where the camera knows it (a simulator knows where it rendered
    colour); None, as for any real camera: colour may be anywhere."""

    image: np.ndarray
    timestamp: float
    sequence: int
    coloured: tuple[tuple[int, int, int, int], ...] | None = None

    @property
    def width(self) -> int:
        return int(self.image.shape[1])

    @property
    def height(self) -> int:
        return int(self.image.shape[0])


@dataclass(frozen=True)
class CommandResult:
    """What the safety layer really sent, beside what was asked for.

    `clipped` is true when `sent` differs from `requested`; `reasons` says why, one entry
    per limit that acted, so that the learner can tell a limit from its own error.
    """

    requested: np.ndarray
    sent: np.ndarray
    clipped: bool
    reasons: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "requested", frozen(self.requested))
        object.__setattr__(self, "sent", frozen(self.sent))
