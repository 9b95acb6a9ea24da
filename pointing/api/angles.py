"""The one unit of angles on the public API: degrees, as a type of its own.

Files and flags speak degrees (`_deg`), the HAL speaks radians. Where the two meet a bare
number is ambiguous, and a wrong guess drives the arm into its limits with nothing but
`clipped=True` to say so. So every angle the public API takes must be a `Degrees`, and a bare
`float` or `int` is refused with a `TypeError` that says how to write it.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, NamedTuple


class Degrees(float):
    """An angle in degrees. `Degrees(90)`; from radians, `Degrees.from_radians(math.pi / 2)`.

    It is a `float` (it prints, compares and computes as one), but arithmetic gives a plain
    `float` back, which the API refuses: say again that a computed value is in degrees.

    Raises:
        TypeError: the value is not a real number.
        ValueError: the value is NaN or infinite.
    """

    def __new__(cls, value: float) -> Degrees:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):  # numpy's scalars are Real
            raise TypeError(f"Degrees takes a number, got {type(value).__name__}")
        if not math.isfinite(value):
            raise ValueError(f"Degrees({value}): an angle must be finite")
        return super().__new__(cls, float(value))

    @classmethod
    def from_radians(cls, value: float) -> Degrees:
        """The angle `value` radians, in degrees.

        Args:
            value: an angle in radians.

        Raises:
            ValueError: `value` is NaN or infinite.
        """
        return cls(math.degrees(value))

    @property
    def radians(self) -> float:
        """The same angle in radians (what the HAL takes)."""
        return math.radians(self)

    def __repr__(self) -> str:
        return f"Degrees({float(self):g})"


class Joints(NamedTuple):
    """The two active joints: J1 the shoulder angle from the backplane (90 points the upper
    limb straight into the workspace), J2 the interior elbow angle (180 is straight)."""

    j1: Degrees
    j2: Degrees

    @classmethod
    def from_radians(cls, positions: Any) -> Joints:
        """From the HAL's (J1, J2) in radians.

        Args:
            positions: a sequence whose first two entries are J1 and J2, radians.
        """
        return cls(Degrees.from_radians(float(positions[0])), Degrees.from_radians(float(positions[1])))


def degrees(value: object, name: str) -> Degrees:
    """`value` if it is a `Degrees`; otherwise the error that says how to pass an angle.

    Args:
        value: what the caller passed.
        name: the parameter's name, for the message.

    Raises:
        TypeError: `value` is not a `Degrees` (a bare number among them: its unit is unknown).
    """
    if isinstance(value, Degrees):
        return value
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        raise TypeError(f"{name}={value!r}: a bare number has no unit; pass pointing.Degrees({value!r}) "
                        f"for degrees or pointing.Degrees.from_radians({value!r}) for radians")
    raise TypeError(f"{name}: expected pointing.Degrees, got {type(value).__name__}")
