"""The units a drive takes its positions, velocities and accelerations in, from its own
objects (CiA 402's factor group and SI-unit objects), as factors from encoder counts.

``DriveUnits`` says how many of the drive's units one motor encoder count (per second, per
second squared) is; the client multiplies by it before writing and divides after reading, and
the emulated drive divides by it to move in counts. Which object decided each unit, or that
none did (then the config's ``counts_per_rev`` and ``gear_ratio`` describe the motor and the
drive is taken to count in encoder increments), is said in ``notes``:

* position: the position factor 0x6093 (numerator/divisor: increments per position unit), or
  encoder resolution 0x608F x gear ratio 0x6091 / feed constant 0x6092, or the SI unit 0x60A8;
* velocity: the SI unit 0x60A9, else the dimension index 0x608C with notation index 0x608B
  (0xA4: revolutions per minute), else the velocity factor 0x6096 over position units per second;
* acceleration: 0x60AA, else 0x608E with 0x608D, else 0x6097 over position units per second squared.

Revolutions are the motor's (a drive counts its own shaft); ``counts_per_rev`` is the motor's
encoder increments per revolution: 0x608F where the drive has it, the config's otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from .errors import Cia402ConfigError

# CiA 402's unit codes (SI-unit objects 0x60A8-0x60AA, and the older dimension indices).
SECOND, MINUTE = 0x03, 0x47
REVOLUTION, INCREMENT, STEPS_OLD, RPM_OLD = 0xB4, 0xB5, 0xAC, 0xA4
_TIME = {SECOND: 1.0, MINUTE: 60.0, 0x00: None}

Reader = Callable[[int, int], int | None]  # (index, subindex) -> the drive's value, None if absent


def _exponent(prefix: int) -> float:
    """The SI prefix byte (a signed power of ten)."""
    return 10.0 ** (prefix - 256 if prefix > 127 else prefix)


def _ratio(read: Reader, index: int) -> float | None:
    numerator, divisor = read(index, 1), read(index, 2)
    if numerator is None or divisor is None or numerator <= 0 or divisor <= 0:
        return None
    return numerator / divisor


@dataclass(frozen=True)
class DriveUnits:
    """Drive units per encoder count (``position``), per count/s (``velocity``), per count/s^2
    (``acceleration``); ``counts_per_rev`` the motor encoder increments the factors assume."""

    position: float = 1.0
    velocity: float = 1.0
    acceleration: float = 1.0
    counts_per_rev: float = 4096.0
    notes: dict[str, str] = field(default_factory=dict, compare=False)

    @property
    def native(self) -> bool:
        """All three in encoder counts (per second, per second squared): nothing to convert."""
        return self.position == self.velocity == self.acceleration == 1.0


def _time_units(code: int, what: str, index: int) -> float:
    seconds = _TIME.get(code)
    if seconds is None:
        raise Cia402ConfigError(None, f"0x{index:04X} {what}: unit code 0x{code:02X} is no time unit")
    return seconds


def _si(read: Reader, index: int, what: str, counts_per_rev: float, position: float,
        per_time: int) -> tuple[float, str] | None:
    """Drive units per count(/s^n) from an SI-unit object; ``per_time`` time units expected."""
    raw = read(index, 0)
    if raw is None or raw == 0:
        return None
    prefix, unit, den1, den2 = raw >> 24 & 0xFF, raw >> 16 & 0xFF, raw >> 8 & 0xFF, raw & 0xFF
    scale = 1.0 / _exponent(prefix)
    seconds = 1.0
    for code in (den1, den2)[:per_time]:
        seconds *= _time_units(code, what, index)
    if unit == INCREMENT:
        per_count = position * seconds
    elif unit == REVOLUTION:
        per_count = seconds / counts_per_rev
    else:
        raise Cia402ConfigError(None, f"0x{index:04X} {what}: unit code 0x{unit:02X} (0x{raw:08X}) is not "
                                      "one a rotary joint's drive can be commanded in (increments or revolutions)")
    name = {INCREMENT: "increments", REVOLUTION: "revolutions"}[unit]
    per = "".join(f"/{'min' if c == MINUTE else 's'}" for c in (den1, den2)[:per_time])
    power = prefix - 256 if prefix > 127 else prefix
    return per_count * scale, f"{name}{per} x 10^{power} (0x{index:04X} = 0x{raw:08X})"


def read_units(read: Reader, counts_per_rev_config: int) -> DriveUnits:
    """The drive's units from what ``read`` finds (a drive's live values, or a file's defaults).

    Raises:
        Cia402ConfigError: a unit object names a unit the arm cannot be commanded in.
    """
    notes: dict[str, str] = {}
    encoder = _ratio(read, 0x608F)
    if encoder is not None and encoder <= 1.0:
        notes["units.encoder"] = (f"0x608F says {encoder:g} increment per motor revolution, a placeholder: "
                                  "the config's counts_per_rev used")
        encoder = None
    counts_per_rev = float(counts_per_rev_config) if encoder is None else encoder
    if encoder is not None and abs(encoder - counts_per_rev_config) > 1e-9:
        notes["units.encoder"] = (f"0x608F says {encoder:g} increments per motor revolution, the config "
                                  f"{counts_per_rev_config}: the config's scaling describes the joint, "
                                  "the drive's resolution its rpm")

    position, how = 1.0, "encoder increments (no position factor 0x6093 or 0x608F/0x6091/0x6092: " \
                         "the config's counts_per_rev and gear_ratio)"
    factor = _ratio(read, 0x6093)
    gear, feed = _ratio(read, 0x6091), _ratio(read, 0x6092)
    if factor is not None:
        position, how = 1.0 / factor, f"1/{factor:g} increment (position factor 0x6093)"
    elif encoder is not None and feed is not None:
        increments_per_unit = encoder * (gear or 1.0) / feed
        position, how = 1.0 / increments_per_unit, (f"{increments_per_unit:g} increments each (0x608F x "
                                                    "0x6091 / feed constant 0x6092)")
    si = _si(read, 0x60A8, "SI unit position", counts_per_rev, 1.0, 0)
    if si is not None:
        position, how = si
    notes["units.position"] = how

    velocity, accel = position, position
    v_how = "position units per second (no 0x60A9, 0x608C or 0x6096)"
    a_how = "position units per second squared (no 0x60AA, 0x608E or 0x6097)"
    if (f := _ratio(read, 0x6096)) is not None:
        velocity, v_how = position / f, f"position units per second / {f:g} (velocity factor 0x6096)"
    if (f := _ratio(read, 0x6097)) is not None:
        accel, a_how = position / f, f"position units per second squared / {f:g} (acceleration factor 0x6097)"
    for index, notation, kind in ((0x608C, 0x608B, "velocity"), (0x608E, 0x608D, "acceleration")):
        code = read(index, 0)
        if code == RPM_OLD:
            power = read(notation, 0) or 0
            power = power - 256 if power > 127 else power  # a byte, or already signed
            per_count = 60.0 / counts_per_rev / _exponent(power & 0xFF)
            text = (f"revolutions per minute{' per second' if kind == 'acceleration' else ''} x 10^{power} "
                    f"(dimension index 0x{index:04X} = 0x{code:02X})")
            if kind == "velocity":
                velocity, v_how = per_count, text
            else:
                accel, a_how = per_count, text
    if (si := _si(read, 0x60A9, "SI unit velocity", counts_per_rev, position, 1)) is not None:
        velocity, v_how = si
    if (si := _si(read, 0x60AA, "SI unit acceleration", counts_per_rev, position, 2)) is not None:
        accel, a_how = si
    notes["units.velocity"] = v_how
    notes["units.acceleration"] = a_how
    return DriveUnits(position, velocity, accel, counts_per_rev, notes)
