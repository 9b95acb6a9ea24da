"""One emulated X-series servo: its control table memory, the e-manual's write rules, a motion model.

No I/O here: `chain.py` answers each instruction for a chain of these, `emulator.py` serves
them on a pseudo-terminal.

Positions: `position` is where the joint physically is, in ticks (an outside physics model
sets it). The encoder reads `encoder_offset` ticks more (a horn mounted some teeth off, an
emulator option), and the firmware adds its Homing Offset register: Present Position =
position + encoder offset + Homing Offset, and goals are in that same frame.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType

from .control_table import OPERATING_MODES, Register
from .errors import ACCESS, DATA_LENGTH, DATA_LIMIT, DATA_RANGE, OK, RESULT_FAIL
from .models import ModelSpec, velocity_units_to_ticks_per_s
from .records import BoundedLog, GoalRecord, Refusal

HW_OVERLOAD_BIT = 5
POSITION_MODE = OPERATING_MODES["position"]
# Factory Reset's parameter -> the EEPROM items it leaves as they are.
FACTORY_RESET_KEEPS: Mapping[int, tuple[str, ...]] = MappingProxyType({
    0xFF: (), 0x01: ("id",), 0x02: ("id", "baud_rate"),
})


class EmulatedServo:
    """Memory, rules and motion of one servo. Times come from `clock` (seconds).

    A write is checked as the e-manual has it: it must cover whole items of the table (else a
    data length error), none read-only and no EEPROM item while torque is on (access error),
    each value inside its range (data range error) and a goal inside its limit register (data
    limit error: the servo refuses, it does not clamp; `clamp_goals` makes it clamp a goal
    position to its min/max position limits instead). Every refusal is kept in `refusals`.
    """

    def __init__(
        self,
        device_id: int,
        spec: ModelSpec,
        clock: Callable[[], float],
        goal_log: BoundedLog[GoalRecord],
        refusals: BoundedLog[Refusal],
        *,
        clamp_goals: bool = False,
        encoder_offset_ticks: int = 0,
    ) -> None:
        self.spec, self.clock, self.goal_log, self.refusals = spec, clock, goal_log, refusals
        self.clamp_goals = clamp_goals
        self.encoder_offset = int(encoder_offset_ticks)
        self.stuck = False
        self.position = float(spec.centre_tick)
        self.registered: tuple[int, bytes] | None = None  # a reg write waiting for its action
        self.memory = bytearray()
        eeprom = self._factory_eeprom()
        eeprom[spec.table["id"].address] = device_id
        self._power_on(eeprom)

    def _factory_eeprom(self) -> bytearray:
        table = self.spec.table
        fresh = table.defaults()
        number = table["model_number"]
        fresh[number.address : number.end] = number.encode(self.spec.model_number)
        return fresh[: table.eeprom_end]

    def _power_on(self, eeprom: bytes | bytearray) -> None:
        # RAM starts from its defaults; the EEPROM is what the servo kept.
        table = self.spec.table
        fresh = table.defaults()
        fresh[: table.eeprom_end] = eeprom
        self.memory = fresh
        self.registered = None
        self._set("present_position", self.position + self.shift)
        self._set("goal_position", self.position + self.shift)
        self._last_time = self.clock()

    # --- registers ---------------------------------------------------------------------------

    def get(self, name: str) -> int:
        reg = self.spec.table[name]
        return reg.decode(bytes(self.memory[reg.address : reg.end]))

    def _set(self, name: str, value: float) -> None:
        # What the servo computes (a position, a velocity) saturates at what its register
        # holds: whatever got into the memory, the model must not raise.
        reg = self.spec.table[name]
        self.memory[reg.address : reg.end] = reg.encode(reg.saturate(value))

    @property
    def id(self) -> int:
        return self.get("id")

    @property
    def shift(self) -> int:
        """Present Position minus the joint's physical position, in ticks."""
        return self.encoder_offset + self.get("homing_offset")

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

    def _refuse(self, register: str, value: int | None, error: int, allowed: str) -> int:
        shown = "" if value is None else f" = {value}"
        self.refusals.append(Refusal(self.id, register, value, error,
                                     f"servo id {self.id}: {register}{shown} refused; {allowed}"))
        return error

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        if length < 1:
            return DATA_LENGTH, b""
        if address + length > len(self.memory):
            return ACCESS, b""
        self.advance()
        return OK, bytes(self.memory[address : address + length])

    def write(self, address: int, data: bytes) -> int:
        """Apply a write as the firmware would; returns the status error number (0: done)."""
        touched, error = self._writable(address, len(data))
        if error:
            return error
        self.advance()
        staged = bytearray(self.memory)
        for reg in touched:  # bytes between items (reserved addresses) stay as they are
            staged[reg.address : reg.end] = data[reg.address - address : reg.end - address]
        error = self._check(staged, touched)
        if error == OK:
            self.memory = staged
        return error

    def _writable(self, address: int, length: int) -> tuple[list[Register], int]:
        end = address + length
        if length < 1 or end > len(self.memory):
            return [], self._refuse(f"address {address}", None, ACCESS,
                                    f"a write must lie within addresses 0..{len(self.memory) - 1}")
        touched = self._overlapping(address, length)
        if not touched:
            return [], self._refuse(f"address {address}", None, ACCESS, "no item of the table is there")
        for reg in touched:
            if reg.address < address or reg.end > end:
                return [], self._refuse(reg.name, None, DATA_LENGTH,
                                        f"it is {reg.size} bytes at address {reg.address}: write it whole")
        for reg in touched:
            if reg.access == "R":
                return [], self._refuse(reg.name, None, ACCESS, "it is read-only")
        if self.get("torque_enable") and any(reg.area == "EEPROM" for reg in touched):
            name = next(reg.name for reg in touched if reg.area == "EEPROM")
            return [], self._refuse(name, None, ACCESS, "EEPROM items are writable only with torque off")
        return touched, OK

    def _check(self, staged: bytearray, touched: list[Register]) -> int:
        table = self.spec.table

        def value(name: str) -> int:
            reg = table[name]
            return reg.decode(bytes(staged[reg.address : reg.end]))

        for reg in touched:
            if reg.rule is None:
                continue
            limit = value(reg.rule.within) if reg.rule.within else None
            error = reg.rule.violation(value(reg.name), limit)
            if error:
                if reg.name == "goal_position":
                    self.goal_log.append(GoalRecord(self.id, value(reg.name), None, self.clock()))
                return self._refuse(reg.name, value(reg.name), error, f"allowed {reg.rule.allowed(limit)}")
        names = {r.name for r in touched}
        if "torque_enable" in names and value("torque_enable") and self.hardware_error:
            return self._refuse("torque_enable", 1, RESULT_FAIL,
                                "torque stays off while a hardware error is latched; reboot to clear it")
        if "goal_position" in names:
            return self._goal(staged, value("goal_position"), value("operating_mode"))
        return OK

    def _goal(self, staged: bytearray, received: int, mode: int) -> int:
        goal = self.spec.table["goal_position"]
        applied = received
        if mode == POSITION_MODE:
            low, high = self.get("min_position_limit"), self.get("max_position_limit")
            if not low <= received <= high:
                if not self.clamp_goals:
                    self.goal_log.append(GoalRecord(self.id, received, None, self.clock()))
                    return self._refuse("goal_position", received, DATA_LIMIT,
                                        f"position mode allows {low}..{high} (Min/Max Position Limit)")
                applied = min(max(received, low), high)
                staged[goal.address : goal.end] = goal.encode(applied)
        self.goal_log.append(GoalRecord(self.id, received, applied, self.clock()))
        return OK

    # --- instructions beyond read and write ----------------------------------------------------

    def register_write(self, address: int, data: bytes) -> int:
        """Reg Write: held until Action, when it is checked and applied like a write."""
        self.registered = (address, bytes(data))
        self._set("registered_instruction", 1)
        return OK

    def action(self) -> int | None:
        """Apply the registered write; None when nothing was registered."""
        if self.registered is None:
            return None
        address, data = self.registered
        self.registered = None
        self._set("registered_instruction", 0)
        return self.write(address, data)

    def factory_reset(self, option: int) -> int:
        keep = FACTORY_RESET_KEEPS.get(option)
        if keep is None:
            options = ", ".join(f"0x{o:02X}" for o in FACTORY_RESET_KEEPS)
            return self._refuse("factory reset", option, DATA_RANGE, f"its parameter is one of {options}")
        self.advance()
        eeprom = self._factory_eeprom()
        for name in keep:
            reg = self.spec.table[name]
            eeprom[reg.address : reg.end] = self.memory[reg.address : reg.end]
        self._power_on(eeprom)
        return OK

    def clear_multi_turn(self) -> int:
        """Clear: Present Position back into one turn (0..4095) by dropping whole turns from
        the encoder's count; refused while the servo moves."""
        self.advance()
        if self.get("moving"):
            return self._refuse("clear", None, RESULT_FAIL, "multi-turn clear only while the servo stands still")
        turns = self.get("present_position") // self.spec.ticks_per_rev
        self.encoder_offset -= turns * self.spec.ticks_per_rev
        self._set("present_position", self.position + self.shift)
        return OK

    # --- faults and lifecycle ----------------------------------------------------------------

    def raise_hardware_error(self, bit: int = HW_OVERLOAD_BIT) -> None:
        """Latch a hardware error; like the real servo, torque drops at once."""
        self.advance()
        self._set("hardware_error_status", self.hardware_error | (1 << bit))
        self._set("torque_enable", 0)

    def reboot(self) -> None:
        self.advance()
        self._power_on(self.memory[: self.spec.table.eeprom_end])

    def set_joint_ticks(self, ticks: float) -> None:
        """For an outside physics model (the sim) that decides where the joint physically is,
        in ticks before the encoder and homing offsets."""
        self.position = float(ticks)
        self._set("present_position", self.position + self.shift)
        self._last_time = self.clock()

    def goal_joint_ticks(self) -> int:
        """The goal position in the frame of `set_joint_ticks`: where the joint is sent."""
        return self.get("goal_position") - self.shift

    # --- motion ------------------------------------------------------------------------------

    def advance(self) -> None:
        """Move toward the goal at the profile velocity (the velocity limit when it is 0)."""
        now = self.clock()
        dt, self._last_time = max(0.0, now - self._last_time), now
        goal = float(self.goal_joint_ticks())
        moving = self.get("torque_enable") == 1 and not self.hardware_error
        velocity_units = self.get("profile_velocity") or self.get("velocity_limit")
        speed = velocity_units_to_ticks_per_s(velocity_units, self.spec)
        velocity = 0.0
        if moving and not self.stuck and dt > 0:
            step = max(-speed * dt, min(speed * dt, goal - self.position))
            self.position += step
            velocity = step / dt
        self._set("present_position", self.position + self.shift)
        self._set("present_velocity", velocity / velocity_units_to_ticks_per_s(1, self.spec))
        still_far = abs(goal - self.position) > self.get("moving_threshold")
        self._set("moving", int(moving and still_far))
