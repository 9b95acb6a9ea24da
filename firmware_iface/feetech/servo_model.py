"""One emulated STS3215: its memory, the vendor's write rules, the EEPROM lock, a motion model.

No I/O here: `chain.py` answers each instruction for a chain of these, `emulator.py` serves
them on a pseudo-terminal.

Positions: `position` is where the joint physically is, in ticks (an outside physics model
sets it); the encoder reads `encoder_offset` ticks more (a horn mounted off), and the firmware
subtracts its homing offset: Present Position = (position + encoder offset - homing offset)
mod 4096, goals in that same frame.

Writes, as we read the vendor's table: each byte lands in the field it belongs to; a field
left whole and inside its range takes the value; a read-only field, a value outside the range
or a field written in part keeps what it had (the status byte has no bit to say so, so the
reply is the ordinary one; each is kept in `refusals`). An EEPROM field takes the value at
once; it survives a power cycle only when Lock was 0 at the write. A goal outside the angle
limits is kept, and the servo moves no further than the limit.
"""

from __future__ import annotations

from collections.abc import Callable

from firmware_iface.serial_bus.records import BoundedLog, GoalRecord, Refusal

from .memory_table import OVERLOAD_BIT, POSITION_MODE, SET_MIDDLE, TORQUE_VALUES, UNLOCKED, Field, ModelSpec


class EmulatedServo:
    """Memory, rules and motion of one servo. Times come from `clock` (seconds)."""

    def __init__(
        self,
        device_id: int,
        spec: ModelSpec,
        clock: Callable[[], float],
        goal_log: BoundedLog[GoalRecord],
        refusals: BoundedLog[Refusal],
        *,
        encoder_offset_ticks: int = 0,
    ) -> None:
        self.spec, self.clock, self.goal_log, self.refusals = spec, clock, goal_log, refusals
        self.encoder_offset = int(encoder_offset_ticks)
        self.stuck = False
        self.position = float(spec.centre_tick)
        self.registered: tuple[int, bytes] | None = None  # a reg write waiting for its action
        table = spec.table
        self._id_address = table["id"].address
        self.saved_eeprom = table.defaults()[: table.eeprom_end]  # what a power cycle keeps
        self.saved_eeprom[self._id_address] = device_id
        self.memory = bytearray()
        self.power_cycle()

    def power_cycle(self) -> None:
        """Off and on again: SRAM from its defaults, the EEPROM as saved, no status bits."""
        table = self.spec.table
        fresh = table.defaults()
        fresh[: table.eeprom_end] = self.saved_eeprom
        self.memory = fresh
        self.registered = None
        self._set("torque_limit", self.get("max_torque"))  # "power on assigned from max torque"
        present = self.present_ticks()
        self._set("present_position", present)
        self._set("goal_position", present)
        self._last_time = self.clock()

    # --- fields ----------------------------------------------------------------------------

    def get(self, name: str) -> int:
        reg = self.spec.table.fields[name]
        return reg.decode(self.memory[reg.address : reg.address + reg.size])

    def _set(self, name: str, value: float) -> None:
        # What the servo computes saturates at what its field holds: the model must not raise.
        reg = self.spec.table[name]
        limit = (1 << (reg.sign_bit if reg.sign_bit is not None else 8 * reg.size)) - 1
        low = -limit if reg.sign_bit is not None else 0
        self.memory[reg.address : reg.end] = reg.encode(round(min(max(value, low), limit)))

    @property
    def id(self) -> int:
        return self.memory[self._id_address]  # one byte, asked for every servo of every packet

    @property
    def hardware_error(self) -> int:
        return self.get("status")

    @property
    def status_error_byte(self) -> int:
        return self.hardware_error

    def present_ticks(self) -> int:
        ticks = self.spec.ticks_per_rev
        return round(self.position + self.encoder_offset - self.get("homing_offset")) % ticks

    def goal_joint_ticks(self) -> float:
        """The goal position in the frame of `set_joint_ticks`, limited to the angle limits in
        position mode, and taken on the turn nearest the joint (present positions wrap)."""
        goal = self.get("goal_position")
        if self.get("mode") == POSITION_MODE:
            goal = min(max(goal, self.get("min_angle_limit")), self.get("max_angle_limit"))
        ticks = self.spec.ticks_per_rev
        joint = goal - self.encoder_offset + self.get("homing_offset")
        return joint + ticks * round((self.position - joint) / ticks)

    def _refuse(self, field: str, value: int | None, why: str) -> None:
        shown = "" if value is None else f" = {value}"
        self.refusals.append(Refusal(self.id, field, value, 0, f"servo id {self.id}: {field}{shown} not taken; {why}"))

    # --- instructions ------------------------------------------------------------------------

    def read(self, address: int, length: int) -> bytes:
        """`length` bytes from `address`; past the end of the table they read 0."""
        self.advance()
        data = bytes(self.memory[address : address + length])
        return data + bytes(length - len(data))

    def write(self, address: int, data: bytes) -> None:
        """Apply a write as we read the vendor's rules (module doc); never raises."""
        self.advance()
        table = self.spec.table
        end = address + len(data)
        touched: dict[str, Field] = {}
        for at in range(address, min(end, len(self.memory))):
            f = table.at(at)
            if f is not None:
                touched[f.name] = f
        for f in touched.values():
            if f.address < address or f.end > end:
                self._refuse(f.name, None, f"it is {f.size} bytes at address {f.address}: written in part")
                continue
            chunk = data[f.address - address : f.end - address]
            value = f.decode(chunk)
            if f.access == "R":
                self._refuse(f.name, value, "read-only")
            elif f.name == "torque_enable" and value not in TORQUE_VALUES:
                self._refuse(f.name, value, "allowed 0, 1, 2 or 128")
            elif not f.allows(value) or f.encode(value) != chunk:
                self._refuse(f.name, value, f"allowed {f.allowed()}")
            else:
                self._apply(f, value, chunk)

    def _apply(self, f: Field, value: int, chunk: bytes) -> None:
        if f.name == "torque_enable" and value == SET_MIDDLE:
            self._set_middle()
            return
        if f.name == "torque_enable" and value == 1 and self.hardware_error & self.get("unloading_condition"):
            self._refuse(f.name, value, "a status bit that unloads the motor is set")
            return
        self.memory[f.address : f.end] = chunk
        if f.area == "EEPROM" and self.get("lock") == UNLOCKED:
            self.saved_eeprom[f.address : f.end] = chunk
        if f.name == "goal_position":
            applied = value
            if self.get("mode") == POSITION_MODE:
                applied = min(max(value, self.get("min_angle_limit")), self.get("max_angle_limit"))
            self.goal_log.append(GoalRecord(self.id, value, applied, self.clock()))
        if f.name == "homing_offset":
            self._set("present_position", self.present_ticks())

    def _set_middle(self) -> None:
        """Torque Enable = 128: the homing offset that makes the present position read 2048."""
        ticks = self.spec.ticks_per_rev
        raw = round(self.position + self.encoder_offset) % ticks
        offset = (raw - self.spec.centre_tick + ticks // 2) % ticks - ticks // 2
        offset_field = self.spec.table["homing_offset"]
        self.write(offset_field.address, offset_field.encode(max(offset, offset_field.low or 0)))

    def register_write(self, address: int, data: bytes) -> None:
        """Reg Write: held until Action (the async write flag says one waits)."""
        self.registered = (address, bytes(data))
        self._set("async_write_flag", 1)

    def action(self) -> None:
        if self.registered is None:
            return
        address, data = self.registered
        self.registered = None
        self._set("async_write_flag", 0)
        self.write(address, data)

    # --- faults ------------------------------------------------------------------------------

    def raise_hardware_error(self, bit: int = OVERLOAD_BIT) -> None:
        """Set a status bit; one the unloading condition names drops torque, as on the servo."""
        self.advance()
        self._set("status", self.hardware_error | (1 << bit))
        if self.get("unloading_condition") & (1 << bit):
            self._set("torque_enable", 0)

    def clear_hardware_error(self) -> None:
        self._set("status", 0)

    def set_joint_ticks(self, ticks: float) -> None:
        """For an outside physics model (the sim) that decides where the joint physically is."""
        self.position = float(ticks)
        self._set("present_position", self.present_ticks())
        self._last_time = self.clock()

    # --- motion ------------------------------------------------------------------------------

    def advance(self) -> None:
        """Move toward the goal at the goal speed (the servo's top speed when it is 0)."""
        now = self.clock()
        dt, self._last_time = max(0.0, now - self._last_time), now
        goal = self.goal_joint_ticks()
        moving = self.get("torque_enable") == 1 and not self.hardware_error & self.get("unloading_condition")
        speed = self.get("goal_speed") or self.spec.top_speed_ticks_per_s
        velocity = 0.0
        if moving and not self.stuck and dt > 0:
            step = max(-speed * dt, min(speed * dt, goal - self.position))
            self.position += step
            velocity = step / dt
        self._set("present_position", self.present_ticks())
        self._set("present_speed", velocity)
        self._set("moving", int(moving and abs(goal - self.position) > 1))
