"""One emulated X-series servo: its control table memory, write rules and a motion model.

No I/O here: `emulator.py` puts a chain of these behind a pseudo-terminal.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from .control_table import ModelSpec, Register, velocity_units_to_ticks_per_s

OK, RESULT_FAIL, DATA_RANGE, DATA_LENGTH, DATA_LIMIT, ACCESS = 0, 1, 4, 5, 6, 7
HW_OVERLOAD_BIT = 5


@dataclass(frozen=True)
class GoalRecord:
    """A goal position as it arrived on the wire, and what the servo made of it."""

    id: int
    received: int
    applied: int | None  # None: refused
    time: float


class EmulatedServo:
    """Memory, rules and motion of one servo. Times come from `clock` (seconds)."""

    def __init__(
        self,
        device_id: int,
        spec: ModelSpec,
        clock: Callable[[], float],
        goal_log: list[GoalRecord],
        *,
        refuse_out_of_limit: bool = False,
    ) -> None:
        self.spec, self.clock, self.goal_log = spec, clock, goal_log
        self.refuse_out_of_limit = refuse_out_of_limit
        self.stuck = False
        self._initial_id = device_id
        self.memory = bytearray()  # the control table's bytes; empty until the first power-on
        self._power_on()

    def _power_on(self) -> None:
        # RAM returns to its defaults; EEPROM survives a reboot.
        table = self.spec.table
        fresh = table.defaults()
        if self.memory:
            fresh[: table.eeprom_end] = self.memory[: table.eeprom_end]
        else:
            fresh[table["id"].address] = self._initial_id
            fresh[table["model_number"].address : table["model_number"].end] = table["model_number"].encode(
                self.spec.model_number
            )
        self.memory = fresh
        if not hasattr(self, "position"):
            self.position = float(self.spec.centre_tick)
        self._set("present_position", round(self.position))
        self._set("goal_position", round(self.position))
        self._last_time = self.clock()

    # --- registers ---------------------------------------------------------------------------

    def get(self, name: str) -> int:
        reg = self.spec.table[name]
        return reg.decode(bytes(self.memory[reg.address : reg.end]))

    def _set(self, name: str, value: float) -> None:
        # What the servo computes (a position, a velocity) saturates at what its register
        # holds: extreme limits or velocities must not make the model raise.
        reg = self.spec.table[name]
        self.memory[reg.address : reg.end] = reg.encode(reg.saturate(value))

    @property
    def id(self) -> int:
        return self.get("id")

    @property
    def hardware_error(self) -> int:
        return self.get("hardware_error_status")

    @property
    def status_error_byte(self) -> int:
        # The alert bit rides on every status packet while a hardware error is latched.
        return 0x80 if self.hardware_error else 0

    def _overlapping(self, address: int, length: int) -> list[Register]:
        end = address + length
        return [r for r in self.spec.table.registers.values() if r.address < end and address < r.end]

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        if length < 1 or address + length > len(self.memory):
            return ACCESS, b""
        self.advance()
        return OK, bytes(self.memory[address : address + length])

    def write(self, address: int, data: bytes) -> int:
        """Apply a write as the firmware would; returns the status error number (0: done)."""
        table = self.spec.table
        if not data or address + len(data) > len(self.memory):
            return ACCESS
        touched = self._overlapping(address, len(data))
        if any(r.access == "R" for r in touched):
            return ACCESS
        if address < table.eeprom_end and self.get("torque_enable"):
            return ACCESS  # EEPROM is locked while torque is on
        self.advance()
        staged = bytearray(self.memory)
        staged[address : address + len(data)] = data
        error = self._check(staged, touched)
        if error:
            return error
        self.memory = staged
        return OK

    def _check(self, staged: bytearray, touched: list[Register]) -> int:
        table = self.spec.table
        names = {r.name for r in touched}

        def value(name: str) -> int:
            reg = table[name]
            return reg.decode(bytes(staged[reg.address : reg.end]))

        if "id" in names and value("id") > 252:
            return DATA_RANGE
        if "torque_enable" in names and value("torque_enable") and self.hardware_error:
            return RESULT_FAIL  # torque stays off until a reboot clears the hardware error
        if "goal_position" in names:
            received = value("goal_position")
            low, high = self.get("min_position_limit"), self.get("max_position_limit")
            goal = table["goal_position"]
            # The limit registers are unsigned and the goal signed: limits beyond the goal's
            # range (0xFFFFFFFF) clamp to the furthest goal the register can hold.
            applied = goal.saturate(min(max(received, low), high))
            refused = applied != received and self.refuse_out_of_limit
            self.goal_log.append(GoalRecord(self.id, received, None if refused else applied, self.clock()))
            if refused:
                return DATA_LIMIT
            staged[goal.address : goal.end] = goal.encode(applied)
        return OK

    # --- faults and lifecycle ----------------------------------------------------------------

    def raise_hardware_error(self, bit: int = HW_OVERLOAD_BIT) -> None:
        """Latch a hardware error; like the real servo, torque drops at once."""
        self.advance()
        self._set("hardware_error_status", self.hardware_error | (1 << bit))
        self._set("torque_enable", 0)

    def reboot(self) -> None:
        self.advance()
        self._power_on()

    def set_present_position(self, ticks: float) -> None:
        """For an outside physics model (the sim) that decides where the joint really is."""
        self.position = float(ticks)
        self._set("present_position", round(ticks))
        self._last_time = self.clock()

    # --- motion ------------------------------------------------------------------------------

    def advance(self) -> None:
        """Move toward the goal at the profile velocity (the velocity limit when it is 0)."""
        now = self.clock()
        dt, self._last_time = max(0.0, now - self._last_time), now
        goal = float(self.get("goal_position"))
        moving = self.get("torque_enable") == 1 and not self.hardware_error
        velocity_units = self.get("profile_velocity") or self.get("velocity_limit")
        speed = velocity_units_to_ticks_per_s(velocity_units, self.spec)
        velocity = 0.0
        if moving and not self.stuck and dt > 0:
            step = max(-speed * dt, min(speed * dt, goal - self.position))
            self.position += step
            velocity = step / dt
        self._set("present_position", self.position)
        self._set("present_velocity", velocity / velocity_units_to_ticks_per_s(1, self.spec))
        still_far = abs(goal - self.position) > self.get("moving_threshold")
        self._set("moving", int(moving and still_far))
