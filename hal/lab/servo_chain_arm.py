"""The arm on a chain of serial bus servos (Dynamixel, Feetech), behind the HAL's Arm template.

`ServoChainArm` is what both buses share; `hal.lab.dynamixel_arm` and `hal.lab.feetech_arm`
say what differs (the client, the model, the homing offset's register and sign, the config
section). Six servos on one serial line: the first two ids move J1 and J2, the other four are
held. One control cycle is one read of every present position plus one sync write of the two
active goals. The read is a Fast Sync Read (one status packet for the chain) where the
client and the servos' firmware have it and a Sync Read where they do not, chosen once at
configuration and reported by `negotiated()`. The calibrated limits are also written into
each servo's own position limit registers at configuration (torque off), so the servo keeps
inside them even if the host misbehaves: a second safety layer under `hal.safety.SafeArm`.

A goal outside the calibrated limits is refused (`hal.errors.UnsafeCommandError`), never
clamped: the safety layer above is what clips. Only the float round trip is absorbed: the
servo's limit registers are the calibrated limits rounded inward to whole ticks, so a goal
the safety layer clipped to a limit may round to one tick past the register; it is sent as
the register's tick. Anything farther out is refused.

Every error of the line or of a servo that survives the client's retries becomes a
`hal.errors.DeviceFault` naming the port, the servo id and what happened, after the arm has
been stopped (goal := last known present position; a servo with a hardware alert has already
dropped its torque). Retried errors are counted in `stats`. Calls that must not wait out a
dead line (a stop, torque off on the way down, naming a silent servo) ask the client for no
retries on that one call; the client's own setting is never changed.

Homing (`home`, hal.homing's contract): with torque off and the arm held at the reference
pose, each moving joint's homing offset register (EEPROM) is written so that Present Position
reads the tick the configured zero offset and direction give the reference angle.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Protocol

import numpy as np
import serial

from firmware_iface.serial_bus.errors import (
    BusError,
    ChecksumError,
    HardwareAlert,
    ResponseTimeout,
    TransientError,
)
from firmware_iface.serial_bus.transaction import ClientStats
from hal.arm import Arm
from hal.clock import Clock
from hal.config_schema import ConfigError
from hal.errors import DeviceFault, HeldJointError, LifecycleError, UnsafeCommandError
from hal.homing import JointHoming
from hal.lifecycle import LifecycleState
from hal.spec import ArmSpec

FAST_READ = "fast sync read (0x8A)"


class Pinged(Protocol):
    """What a ping found, whichever protocol's client pinged."""

    @property
    def model_number(self) -> int: ...
    @property
    def firmware_version(self) -> int: ...


@dataclass(frozen=True)
class JointCalibration:
    """How one joint's angle (rad, table convention for J1/J2) maps to its servo's ticks."""

    id: int
    zero_offset_ticks: int  # the tick the joint angle 0 sits at
    direction: int  # +1: ticks grow with the angle, -1: they fall
    ticks_per_rev: int = 4096

    def __post_init__(self) -> None:
        if self.direction not in (1, -1):
            raise ValueError(f"direction of servo id {self.id} must be +1 or -1, got {self.direction}")

    @property
    def ticks_per_rad(self) -> float:
        return self.ticks_per_rev / (2.0 * math.pi)

    def to_ticks(self, radians: float) -> float:
        return self.zero_offset_ticks + self.direction * radians * self.ticks_per_rad

    def to_radians(self, ticks: float) -> float:
        return self.direction * (ticks - self.zero_offset_ticks) / self.ticks_per_rad


@dataclass
class FaultCounters:
    """What the arm itself saw, beside the client's line counters (`ServoChainArm.stats`)."""

    device_faults: int = 0
    sync_read_fallbacks: int = 0  # sync reads that ran out of retries, recovered by single reads
    stops: int = 0
    last_fault: str | None = None


class ServoChainArm(Arm):
    """J1, J2 and four held joints on six serial bus servos in position mode.

    `ids` lists the active joints' servos first (in `spec.joint_names` order), then the held
    joints' servos (in `spec.held` order); `zero_offset_ticks` and `directions` follow the
    same order. `url` is any pyserial URL.
    """

    def __init__(
        self,
        spec: ArmSpec,
        url: str,
        *,
        ids: Sequence[int] = (1, 2, 3, 4, 5, 6),
        zero_offset_ticks: Sequence[int] | None = None,
        directions: Sequence[int] | None = None,
        baudrate: int = 57600,
        timeout_s: float = 0.1,
        retries: int = 2,
        following_error_deg: float = 5.0,
        stall_timeout_s: float = 0.5,
        held_margin_deg: float = 2.0,
        model: Any = None,
        clock: Clock | None = None,
        name: str | None = None,
        open_port: Callable[..., Any] = serial.serial_for_url,
        identity_port: str | None = None,
    ) -> None:
        super().__init__(spec, clock, name or f"{self.family}-arm {url}")
        self.url = url
        self.identity_port = identity_port or url  # an emulator's pty changes every run
        model = model if model is not None else self.default_model
        self.model: Any = model  # the model the chain is built for (its table until a ping says otherwise)
        self.models: dict[int, Any] = {}  # by servo id: the model its ping at configuration named
        self.held_names = tuple(spec.held)
        self.all_names = tuple(spec.joint_names) + self.held_names
        n = len(self.all_names)
        ids = tuple(int(i) for i in ids)
        offsets = tuple(zero_offset_ticks) if zero_offset_ticks is not None else (model.centre_tick,) * n
        dirs = tuple(directions) if directions is not None else (1,) * n
        for what, values in (("ids", ids), ("zero_offset_ticks", offsets), ("directions", dirs)):
            if len(values) != n:
                raise ConfigError(
                    self.section, what, f"needs {n} entries ({', '.join(self.all_names)}), got {len(values)}"
                )
        if len(set(ids)) != n:
            raise ConfigError(self.section, "ids", f"servo ids must be distinct, got {list(ids)}")
        self.calibration = tuple(
            JointCalibration(i, int(o), int(d), model.ticks_per_rev) for i, o, d in zip(ids, offsets, dirs)
        )
        self.ids = ids
        self.active_ids = ids[: len(spec.joint_names)]
        self.held_ids = ids[len(spec.joint_names) :]
        self._baudrate = baudrate
        self._timeout_s = timeout_s
        self._retries = retries
        self._open_port = open_port
        self.following_error = math.radians(following_error_deg)
        self.stall_timeout_s = stall_timeout_s
        self.held_margin = math.radians(held_margin_deg)
        self.client: Any = None  # the protocol's client while configured
        self.limit_ticks: dict[int, tuple[int, int]] = {}
        self.counters = FaultCounters()
        self._last_stats = ClientStats()
        self._pinged: dict[int, Pinged] = {}
        self._present: dict[int, int] = {}
        self._goal: dict[int, int] = {}
        self._stall: dict[int, tuple[float, int]] = {}
        self._fault: DeviceFault | None = None
        self._fast_read = False
        self._read_choice: str | None = None  # what configure chose to read with, and why
        self._limits_applied: dict[int, str] = {}  # per servo: further limits written, or why not

    # --- what a bus says -------------------------------------------------------------------------

    family: ClassVar[str]  # the bus, as names and metrics spell it ("dynamixel", "feetech")
    section: ClassVar[str]  # the config section a lab writes its chain in
    default_model: ClassVar[Any]
    homing_offset_where: ClassVar[str]  # the register homing writes, for the wizard's record

    def _make_client(self, url: str, **kwargs: Any) -> Any:
        """The protocol's client on `url` (raises what opening the port raises)."""
        raise NotImplementedError

    def _homing_offset(self, present: int, old_offset: int, target: int) -> tuple[int, int]:
        """(the encoder's own reading, the offset that makes Present Position read `target`)
        from the present position and the offset it was read with."""
        raise NotImplementedError

    def _offset_refused(self, device_id: int, offset: int) -> str | None:
        """What servo `device_id` allows, when it would refuse `offset`; None when it takes it."""
        raise NotImplementedError

    def _write_homing_offset(self, client: Any, device_id: int, offset: int) -> None:
        client.write_register(device_id, "homing_offset", offset)

    def _hardware_error_names(self, bits: int) -> tuple[str, ...]:
        raise NotImplementedError

    def _model_for(self, device_id: int, model_number: int) -> Any:
        """The model spec for the number servo `device_id` answered its ping with. By default
        only the chain's own model; a bus whose arm knows several picks the servo's here.
        Raises DeviceFault naming the servo, its model number and what is known."""
        if model_number != self.model.model_number:
            raise DeviceFault(
                self.device_name,
                f"servo id {device_id} is model {model_number}, expected "
                f"{self.model.name} (model {self.model.model_number})",
            )
        return self.model

    def _write_servo_limits(self, device_id: int) -> str | None:
        """Further limits a bus writes at configuration (after the position limits), in the
        servo's own units; what was written or left off, for `negotiated()`. None: none."""
        return None

    def _describe_refusal(self, exc: BaseException, action: str) -> tuple[int | str | None, str] | None:
        """(the servo, what it refused) for a protocol's refusal error; None for any other."""
        return None

    # --- what tests and logs look at ----------------------------------------------------------

    @property
    def stats(self) -> ClientStats:
        """The client's counters: requests, retries, timeouts, checksum errors, failures; after
        close, those of the last connection."""
        return self.client.stats if self.client is not None else self._last_stats

    @property
    def fault(self) -> DeviceFault | None:
        """The fault that stopped the arm, until the next activation clears it."""
        return self._fault

    def line_counters(self) -> dict[str, dict[str, int]]:
        """The line's counters by line, as the run's metrics record them: the client's
        (`stats`) and the arm's own (`counters`), numbers only."""
        stats, own = self.stats, self.counters
        return {self.family: {
            "requests": stats.requests, "retries": stats.retries, "timeouts": stats.timeouts,
            "skipped_replies": stats.skipped_replies, "checksum_errors": stats.checksum_errors,
            "packet_errors": stats.packet_errors, "status_errors": stats.status_errors,
            "failures": stats.failures, "merged_sync_reads": stats.merged_sync_reads,
            "sync_read_fallbacks": own.sync_read_fallbacks, "device_faults": own.device_faults,
        }}

    # --- lifecycle hooks --------------------------------------------------------------------

    def identity(self) -> dict[str, str]:
        """Port (as given), baud rate, servo ids, and each servo's model number and firmware
        version, pinged at configuration (or now, on a port opened for it, before that)."""
        if any(i not in self._pinged for i in self.ids):
            if self.client is not None:
                self._ping_all(self.client)
            else:
                client = self._open_client()
                try:
                    self._ping_all(client)
                finally:
                    client.close()
        pinged = [self._pinged[i] for i in self.ids]
        names = [self._model_name(p.model_number) for p in pinged]
        return {
            "arm": f"{self.family} " + (names[0] if len(set(names)) == 1 else ",".join(names)),
            "arm.port": self.identity_port,
            "arm.baudrate": str(self._baudrate),
            "arm.ids": ",".join(str(i) for i in self.ids),
            "arm.models": ",".join(str(p.model_number) for p in pinged),
            "arm.firmware": ",".join(str(p.firmware_version) for p in pinged),
        }

    def negotiated(self) -> dict[str, str]:
        """How the present positions are read, as configure chose from what the firmware has:
        {"read": "fast sync read (0x8A)"}, or {"read": "sync read (fast sync read refused:
        ...)"}; empty before the first configuration. Kept out of `identity()`: the same
        servos are the same devices whichever read they are polled with. Where further limits
        were set, "limits id N" says what each servo was given, in its own units, or why not."""
        if self._read_choice is None:
            return {}
        return {"read": self._read_choice, **{f"limits id {i}": v for i, v in self._limits_applied.items()}}

    def _model_name(self, model_number: int) -> str:
        try:
            return str(self._model_for(-1, model_number).name)
        except DeviceFault:
            return f"model {model_number}"

    def _negotiate_read(self, client: Any) -> None:
        """Probe Fast Sync Read once; fall back to Sync Read when the firmware refuses it (or
        the protocol has none)."""
        if not client.has_fast_sync_read:
            self._fast_read = False
            self._read_choice = "sync read (the protocol has no fast sync read)"
            return
        try:
            client.sync_read_register("present_position", self.ids, fast=True)
        except (BusError, serial.SerialException, OSError) as exc:
            self._fast_read = False
            self._read_choice = f"sync read (fast sync read refused: {exc})"
        else:
            self._fast_read = True
            self._read_choice = FAST_READ

    @property
    def _read_action(self) -> str:
        return "sync read of present position" + self._read_via

    @property
    def _read_via(self) -> str:
        return " (fast, 0x8A)" if self._fast_read else ""

    def _open_client(self) -> Any:
        try:
            return self._make_client(
                self.url,
                baudrate=self._baudrate,
                timeout_s=self._timeout_s,
                retries=self._retries,
                spec=self.model,
                open_port=self._open_port,
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceFault(self.device_name, f"cannot open serial port {self.url}: {exc}") from None

    def _ping_all(self, client: Any) -> None:
        for cal in self.calibration:
            try:
                self._pinged[cal.id] = client.ping(cal.id)
            except (BusError, serial.SerialException, OSError) as exc:
                raise DeviceFault(self.device_name, f"servo id {cal.id} on {self.url}: ping failed: {exc}") from exc

    def _on_configure(self) -> None:
        self.client = self._open_client()
        self._limits_applied.clear()  # what this configuration writes, not an earlier one
        try:
            for cal in self.calibration:
                with self._faults(cal.id, "ping"):
                    found = self.client.ping(cal.id)
                self._pinged[cal.id] = found
                self._use_model(cal.id, found.model_number)
                self._check_hardware_error(cal.id)
            # Each servo's own ticks a turn, from its model's table.
            self.calibration = tuple(replace(cal, ticks_per_rev=self.models[cal.id].ticks_per_rev)
                                     for cal in self.calibration)
            for cal, (low, high) in zip(self.calibration, self._limits_rad()):
                min_ticks, max_ticks = self._limit_ticks(cal, low, high)
                with self._faults(cal.id, "configuration (torque off, position mode, limits)"):
                    self.client.set_torque(cal.id, False)
                    self.client.set_position_mode(cal.id)
                    self.client.write_position_limits(cal.id, min_ticks, max_ticks)
                self.limit_ticks[cal.id] = (min_ticks, max_ticks)
                written = self._write_servo_limits(cal.id)
                if written:
                    self._limits_applied[cal.id] = written
            self._negotiate_read(self.client)
            self._read_positions()
        except Exception:
            self._close_client()
            raise

    def _use_model(self, device_id: int, model_number: int) -> None:
        spec = self._model_for(device_id, model_number)
        self.models[device_id] = spec
        use = getattr(self._require_client(), "use_model", None)
        if use is not None:  # a client that keeps a table per servo
            use(device_id, spec)

    def _on_activate(self) -> None:
        for device_id in self.ids:
            self._check_hardware_error(device_id)
        positions, held = self._read_positions()
        for name, hold in self.spec.held.items():
            if abs(held[name] - hold) > self.held_margin:
                raise HeldJointError(
                    self.device_name,
                    f"held joint {name} (servo id {self.ids[self.all_names.index(name)]}) at "
                    f"{math.degrees(held[name]):.2f} deg, hold position {math.degrees(hold):.2f} deg: "
                    "put it there with torque off before activating",
                )
        self._fault = None
        self._stall.clear()
        # Goals: the active joints where they are (or at the hold the safety layer passed, the
        # same position clipped to its limits), so nothing jumps; the held ones at their hold.
        goals = self._active_goal_ticks(self._activation_target(positions))
        for cal, name in zip(self.calibration[len(self.active_ids) :], self.held_names):
            goals[cal.id] = self._goal_ticks(cal, name, self.spec.held[name])
        self._sync_write_goals(goals)
        self.enable_on_activate()

    def _on_deactivate(self) -> None:
        self._stop()
        self._torque(False, strict=False)
        self._enabled = False

    def _on_close(self) -> None:
        if self.client is not None:
            if self._enabled:
                self._stop()
            self._torque(False, strict=False)
            self._enabled = False
        self._close_client()

    # --- homing ----------------------------------------------------------------------------------

    def home(self, reference_rad: Mapping[str, float]) -> list[JointHoming]:
        """Write each moving joint's Homing Offset so that, held at `reference_rad` (by joint
        name), Present Position reads the tick its zero offset and direction give that angle.
        Configured, torque off (the register is EEPROM); read back and reported per joint."""
        self.require(LifecycleState.INACTIVE, action="home")
        client = self._require_client()
        missing = [name for name in self.spec.joint_names if name not in reference_rad]
        if missing:
            raise ValueError(f"{self.device_name}: homing needs a reference angle for every moving joint "
                             f"({', '.join(self.spec.joint_names)}); missing {', '.join(missing)}")
        records = []
        for cal, name in zip(self.calibration, self.spec.joint_names):
            target = round(cal.to_ticks(float(reference_rad[name])))
            with self._faults(cal.id, "homing (read present position and homing offset)", stop=False):
                before = client.read_register(cal.id, "present_position")
                old = client.read_register(cal.id, "homing_offset")
            raw, offset = self._homing_offset(before, old, target)  # raw: the encoder alone
            allowed = self._offset_refused(cal.id, offset)
            if allowed:
                raise DeviceFault(
                    self.device_name,
                    f"servo id {cal.id} ({name}) on {self.url}: homing needs a Homing Offset of {offset} ticks "
                    f"(encoder {raw}, reference {math.degrees(reference_rad[name]):.2f} deg = tick {target}); "
                    f"the servo allows {allowed}: check zero_offset_ticks and direction",
                )
            with self._faults(cal.id, f"homing (write homing offset {offset})", stop=False):
                client.set_torque(cal.id, False)
                self._write_homing_offset(client, cal.id, offset)
                after = client.read_register(cal.id, "present_position")
            self._present[cal.id] = after
            records.append(JointHoming(name, raw, offset, self.homing_offset_where, True, cal.to_radians(after)))
        return records

    # --- the Arm template ---------------------------------------------------------------------

    def _read_positions(self) -> tuple[np.ndarray, dict[str, float]]:
        client = self._require_client()
        try:
            with self._faults(None, self._read_action, ids=self.ids, stop=False,
                              count=False):
                ticks = client.sync_read_register("present_position", self.ids, fast=self._fast_read)
        except DeviceFault as fault:
            if not isinstance(fault.__cause__, TransientError):
                self._raise_fault_again(fault)
            # A (fast) sync read fails when any one of six replies is lost on every attempt; ask
            # each servo on its own before calling it a fault (`counters.sync_read_fallbacks`).
            self.counters.sync_read_fallbacks += 1
            ticks = self._read_each(client)
        self._present.update(ticks)
        radians = [cal.to_radians(ticks[cal.id]) for cal in self.calibration]
        n = len(self.active_ids)
        if self._enabled:
            self._supervise_following()
        return np.array(radians[:n]), dict(zip(self.held_names, radians[n:]))

    def _write_positions(self, positions: np.ndarray) -> None:
        if self._fault is not None:
            raise DeviceFault(
                self.device_name, f"stopped after a fault, reactivate first: {self._fault.message}"
            )
        self._sync_write_goals(self._active_goal_ticks(positions))

    def _stop(self) -> None:
        """Torque hold: goal := present position. Never raises; a dead line keeps the last goal."""
        self.counters.stops += 1
        if self.client is None:
            return
        # No retries: a stop must not wait out a dead line; without a reply, hold where the arm
        # was last seen.
        with suppress(BusError, serial.SerialException, OSError):
            self._present.update(self.client.sync_read_register("present_position", self.active_ids,
                                                                fast=self._fast_read, retries=0))
        goals = {i: self._hold_ticks(i, self._present[i]) for i in self.active_ids if i in self._present}
        try:
            if goals:
                self.client.sync_write_register("goal_position", goals)
                self._goal.update(goals)
        except (BusError, serial.SerialException, OSError):
            pass  # nothing more the host can do; a servo that lost the line keeps its last goal

    def _set_enabled(self, enabled: bool) -> None:
        self._torque(enabled, strict=True)
        if enabled:
            self._stall.clear()

    # --- internals ------------------------------------------------------------------------------

    def _require_client(self) -> Any:
        if self.client is None:
            raise LifecycleError(self.device_name, "serial port not open")
        return self.client

    def _limits_rad(self) -> list[tuple[float, float]]:
        limits = [(lim.lower, lim.upper) for lim in self.spec.limits]
        limits += [(hold - self.held_margin, hold + self.held_margin) for hold in self.spec.held.values()]
        return limits

    def _limit_ticks(self, cal: JointCalibration, low: float, high: float) -> tuple[int, int]:
        a, b = sorted((cal.to_ticks(low), cal.to_ticks(high)))
        # Inward rounding: the servo's own limits never lie outside the calibrated ones.
        min_ticks, max_ticks = math.ceil(a - 1e-9), math.floor(b + 1e-9)
        if min_ticks < 0 or max_ticks >= cal.ticks_per_rev:
            raise ConfigError(
                self.section,
                "zero_offset_ticks",
                f"servo id {cal.id}: limits [{math.degrees(low):.1f}, {math.degrees(high):.1f}] deg map to "
                f"ticks [{min_ticks}, {max_ticks}], outside 0..{cal.ticks_per_rev - 1}; "
                "choose a zero offset that keeps the joint's range on one turn",
            )
        return min_ticks, max_ticks

    def _hold_ticks(self, device_id: int, present: int) -> int:
        """The goal that holds a servo where it stands. Not a commanded target: a servo that
        overshot its limit register stands outside it, and a goal there would be refused by
        the servo (which would then keep moving to its old goal), so it holds at the limit."""
        low, high = self.limit_ticks[device_id]
        return min(max(present, low), high)

    def _goal_ticks(self, cal: JointCalibration, name: str, radians: float) -> int:
        """The goal register value for `radians`, refused outside the servo's limits.

        Compared in ticks with a tolerance of one: the limit registers are the calibrated
        limits rounded inward, so a goal the safety layer clipped to a limit can round to one
        tick past its register; it goes to the register's tick. Farther is a real overrun.
        """
        ticks = round(cal.to_ticks(radians))
        low, high = self.limit_ticks[cal.id]
        if not low - 1 <= ticks <= high + 1:
            lo_rad, hi_rad = sorted((cal.to_radians(low), cal.to_radians(high)))
            raise UnsafeCommandError(
                self.device_name,
                f"{name} (servo id {cal.id}) goal {math.degrees(radians):.4f} deg = {ticks} ticks outside "
                f"its limits [{low}, {high}] ticks ([{math.degrees(lo_rad):.4f}, {math.degrees(hi_rad):.4f}] "
                "deg); refused, not clamped (the safety layer clips)",
            )
        return min(max(ticks, low), high)

    def _active_goal_ticks(self, positions: np.ndarray) -> dict[int, int]:
        # Every goal is checked before any is sent: a refusal sends nothing.
        return {
            cal.id: self._goal_ticks(cal, name, float(q))
            for cal, name, q in zip(self.calibration, self.spec.joint_names, np.asarray(positions, dtype=float))
        }

    def _sync_write_goals(self, goals: dict[int, int]) -> None:
        if not goals:
            return
        client = self._require_client()
        with self._faults(None, "sync write of goal position", ids=list(goals)):
            client.sync_write_register("goal_position", goals)
        self._goal.update(goals)

    def _torque(self, enabled: bool, *, strict: bool) -> None:
        if self.client is None:
            return
        retries = None if strict else 0  # best effort on the way down: never wait out a dead line
        for device_id in self.ids:
            try:
                # Best effort (on the way down) is neither a stop nor a fault to count.
                with self._faults(device_id, f"torque {'on' if enabled else 'off'}", stop=enabled,
                                  count=strict, retries=retries):
                    self.client.set_torque(device_id, enabled, retries=retries)
            except DeviceFault:
                if strict:
                    raise

    def _check_hardware_error(self, device_id: int) -> None:
        client = self._require_client()
        with self._faults(device_id, "hardware error status read"):
            bits, names = client.read_hardware_error(device_id)
        if bits:
            raise DeviceFault(
                self.device_name,
                f"servo id {device_id} has a latched hardware error ({', '.join(names) or hex(bits)}); "
                "find the cause, then reboot the servo to clear it",
            )

    def _supervise_following(self) -> None:
        """A joint that lags its goal and makes no progress for `stall_timeout_s` is stuck."""
        now = self.clock.now()
        for device_id in self.active_ids:
            if device_id not in self._goal:
                continue
            present, goal = self._present[device_id], self._goal[device_id]
            cal = self.calibration[self.ids.index(device_id)]
            if abs(goal - present) <= self.following_error * cal.ticks_per_rad:
                self._stall.pop(device_id, None)
                continue
            since, where = self._stall.setdefault(device_id, (now, present))
            if abs(present - where) > 2:  # still moving toward its goal: restart the window
                self._stall[device_id] = (now, present)
            elif now - since > self.stall_timeout_s:
                self._raise_fault(
                    device_id,
                    f"stuck: following error {math.degrees(abs(goal - present) / cal.ticks_per_rad):.1f} deg "
                    f"with no motion for {now - since:.2f} s (present {present}, goal {goal} ticks)",
                )

    def _read_each(self, client: Any) -> dict[int, int]:
        ticks: dict[int, int] = {}
        for device_id in self.ids:
            try:
                with self._faults(device_id, "read of present position (after a failed sync read)",
                                  stop=False, count=False):
                    ticks[device_id] = client.read_register(device_id, "present_position")
            except DeviceFault as fault:
                if not isinstance(fault.__cause__, ResponseTimeout):
                    self._raise_fault_again(fault)
                rest = [i for i in self.ids if i not in ticks and i != device_id]
                silent = [device_id, *self._silent_ids(rest)]
                who: int | str = silent[0] if len(silent) == 1 else f"ids {silent}"
                self._raise_fault(
                    who,
                    f"no reply to sync read of present position, nor to single reads, within "
                    f"{client.timeout_s * 1000:.0f} ms after {client.retries} retries{self._read_via}",
                    fault.__cause__,
                )
        return ticks

    def _raise_fault_again(self, fault: DeviceFault) -> None:
        """A fault first raised without stopping or counting: count it, stop, raise it."""
        self.counters.device_faults += 1
        self.counters.last_fault = fault.message
        if self._enabled:
            self._fault = fault
            self._stop()
        raise fault

    def _silent_ids(self, ids: Sequence[int]) -> list[int]:
        """Which of `ids` do not answer a single read: names the servo behind a sync-read timeout."""
        client = self._require_client()
        silent = []
        for device_id in ids:
            try:
                client.read_register(device_id, "present_position", retries=0)  # only asking who answers
            except ResponseTimeout:
                silent.append(device_id)
            except (BusError, serial.SerialException, OSError):
                pass
        return silent

    def _raise_fault(self, device_id: int | str | None, what: str, cause: BaseException | None = None,
                     *, stop: bool = True, count: bool = True) -> None:
        if isinstance(device_id, str):
            who = f"servo {device_id}"
        else:
            who = f"servo id {device_id}" if device_id is not None else "servos"
        fault = DeviceFault(self.device_name, f"{who} on {self.url}: {what}")
        if count:
            self.counters.device_faults += 1
            self.counters.last_fault = fault.message
        if stop and self._enabled:
            self._fault = fault
            self._stop()
        raise fault from cause

    @contextmanager
    def _faults(self, device_id: int | None, action: str, *, ids: Sequence[int] | None = None,
                stop: bool = True, count: bool = True, retries: int | None = None) -> Iterator[None]:
        """Turn what the client raises (after its retries, `retries` when the call asked for
        its own) into DeviceFault, arm stopped."""
        try:
            yield
        except (BusError, serial.SerialException, OSError) as exc:
            who, what = self._describe(exc, device_id, action, ids if count else None, retries)
            self._raise_fault(who, what, exc, stop=stop, count=count)

    def _describe(self, exc: BaseException, device_id: int | None, action: str,
                  ids: Sequence[int] | None, retries: int | None = None) -> tuple[int | str | None, str]:
        """(the servo to blame, what happened) for an error the client gave up on."""
        if isinstance(exc, HardwareAlert):
            names = exc.names or (self._hardware_error_names(exc.hardware_error) if exc.hardware_error else ())
            return exc.device_id, (
                f"hardware alert during {action} ({', '.join(names) or 'unknown'}); the servo dropped torque"
            )
        refused = self._describe_refusal(exc, action)
        if refused is not None:
            return refused
        if isinstance(exc, ResponseTimeout):
            who: int | str | None = exc.device_id if exc.device_id is not None else device_id
            if who is None and ids:
                silent = self._silent_ids(ids)
                who = silent[0] if len(silent) == 1 else f"ids {silent or list(ids)}"
            if retries is None:
                retries = self._require_client().retries
            return who, f"no reply to {action} within {exc.timeout_s * 1000:.0f} ms after {retries} retries"
        if isinstance(exc, ChecksumError):
            return device_id, f"checksum error during {action} after retries: {exc}"
        if isinstance(exc, BusError):
            return device_id, f"{action} failed: {exc}"
        return device_id, f"serial port error during {action}: {exc}"

    def _close_client(self) -> None:
        if self.client is not None:
            try:
                self.client.close()
            except Exception:  # noqa: BLE001 - a vanished port is already closed
                pass
            self._last_stats = self.client.stats
            self.client = None
