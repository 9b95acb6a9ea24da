"""Stateful emulator of CiA 402 servo drives on a python-can bus.

Each drive is a ``canopen.LocalNode`` loaded from our EDS (``od.py``): canopen's SDO server
and NMT slave answer the host, and this module adds what a drive's firmware does: the 402
state machine (``statemachine.TRANSITIONS``), profile position mode with the set-point
handshake, a motion model, software position limits, PDOs, heartbeat producer and consumer,
EMCY, and seeded fault injection (``faults.DriveFaults``).
"""

from __future__ import annotations

import logging
import struct
import threading
from collections.abc import Iterable, Mapping
from typing import Any

import can
import canopen
from canopen.nmt import NmtSlave
from canopen.objectdictionary import ODVariable
from canopen.sdo import SdoAbortedError, SdoServer

from . import codec
from .clock import Clock, ManualClock, WallClock
from .errors import Cia402ConfigError, Cia402Error, Cia402FrameError
from .faults import (
    EMCY_FOLLOWING_ERROR,
    EMCY_HEARTBEAT,
    EMCY_OVERLOAD,
    EMCY_PDO_LENGTH,
    ERR_COMMUNICATION,
    ERR_CURRENT,
    ERR_GENERIC,
    ERR_PROFILE,
    DriveFaults,
)
from .motion import ProfileMotion
from .od import object_dictionary, sdo_variable
from .statemachine import (
    AUTOMATIC,
    CW_HALT,
    CW_NEW_SETPOINT,
    CW_RELATIVE,
    FAULT_TRANSITION,
    STATE_BITS,
    SW_FOLLOWING_ERROR,
    SW_INTERNAL_LIMIT,
    SW_REMOTE,
    SW_SETPOINT_ACK,
    SW_TARGET_REACHED,
    State,
    apply,
    decode_command,
)

logger = logging.getLogger(__name__)

MODE_NONE, MODE_PROFILE_POSITION = 0, 1
ABORT_READ_ONLY = 0x06010002
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_PDO_TOO_LONG = 0x06040042
ABORT_VALUE_RANGE = 0x06090030
ABORT_DEVICE_STATE = 0x08000022
FAULT_KINDS = {
    "overload": (EMCY_OVERLOAD, ERR_CURRENT),
    "following_error": (EMCY_FOLLOWING_ERROR, ERR_PROFILE),
}
_MAPPING_PAIRS = {0x1600: 0x1400, 0x1A00: 0x1800}  # mapping parameter -> its communication one
PDO_COB_ID_EXTENDED = 0x20000000  # bit 29 of a PDO's COB-ID entry: a 29-bit identifier


def _node_id(node: canopen.LocalNode) -> int:
    """The node's id. canopen types it Optional (a dictionary may leave it out); every node
    here is made with one, so None is a bug, refused by name."""
    if node.id is None:
        raise Cia402ConfigError(None, "the emulated drive's node has no node id")
    return node.id


class _TickedNmt(NmtSlave):
    """canopen's NMT slave without its heartbeat thread: the emulator's tick sends heartbeats
    on the emulator's clock, so a manual clock controls them too."""

    def start_heartbeat(self, heartbeat_time_ms: int) -> None:
        pass

    def stop_heartbeat(self) -> None:
        pass

    def update_heartbeat(self) -> None:
        pass


class _DriveSdoServer(SdoServer):
    """canopen's SDO server whose replies pass through the drive's fault injection."""

    def __init__(self, node: canopen.LocalNode, drive: EmulatedDrive) -> None:
        node_id = _node_id(node)
        super().__init__(codec.SDO_RX_BASE + node_id, codec.SDO_TX_BASE + node_id, node)
        self._drive = drive

    def send_response(self, response: bytes | bytearray) -> None:
        self._drive.send_sdo_reply(bytes(response))


class _DriveNode(canopen.LocalNode):
    def __init__(self, node_id: int, drive: EmulatedDrive) -> None:
        super().__init__(node_id, object_dictionary(node_id))
        # LocalNode registers its NMT slave's 0x1017 handler, which starts a wall-clock
        # heartbeat thread; ours is ticked, so the handler is swapped with the slave.
        self._write_callbacks.remove(self.nmt.on_write)
        self.nmt = _TickedNmt(_node_id(self), self)
        self.sdo = _DriveSdoServer(self, drive)


class EmulatedDrive:
    """One emulated drive. Its knobs are ``faults`` (a ``DriveFaults``), ``inject_fault``,
    ``force_state`` and ``serial_number`` (0x1018:4, the node id unless set); what it saw is
    in ``received_targets``, ``clamped_targets``, ``emcy_sent`` and ``rejected_frames``."""

    def __init__(self, node_id: int, network: canopen.Network, clock: Clock,
                 faults: DriveFaults, initial_position: int = 0) -> None:
        self.node_id = node_id
        self.faults = faults
        self._clock = clock
        self._network = network
        self.node = _DriveNode(node_id, self)
        network.add_node(self.node)
        self.node.add_read_callback(self._on_read)
        self.node.add_write_callback(self._on_write)
        self._od = self.node.object_dictionary

        self.state = State.NOT_READY_TO_SWITCH_ON
        self.motion = ProfileMotion(position=float(initial_position))
        self.actual = float(initial_position)
        self.target: int | None = None  # the set-point being followed; None holds position
        self.controlword = 0
        self.mode = MODE_NONE
        self.error_code = 0
        self.error_register = 0
        self.setpoint_ack = False
        self.limit_active = False
        self.following_error = False

        self.serial_number = node_id  # 0x1018:4, a knob: another drive, another serial
        self.received_targets: list[int] = []
        self.clamped_targets: list[tuple[int, int]] = []  # (received, applied)
        self.emcy_sent: list[int] = []
        self.rejected_frames = 0
        self.sdo_replies_dropped = 0
        self.sdo_replies_delayed = 0
        self._delayed: list[tuple[float, bytes]] = []
        self._pending_writes: list[tuple[int, int, int]] | None = None
        self._host_heartbeat_at: float | None = None
        self._last_tick: float | None = None
        self._next_heartbeat = 0.0
        self._next_tpdo = 0.0
        self._last_tpdo: bytes | None = None

    # -- object dictionary access -----------------------------------------------------------

    def od_int(self, index: int, subindex: int = 0) -> int:
        return int(sdo_variable(self.node.sdo, index, subindex).raw)

    @property
    def statusword(self) -> int:
        word = STATE_BITS[self.state] | SW_REMOTE
        if self._target_reached():
            word |= SW_TARGET_REACHED
        if self.limit_active:
            word |= SW_INTERNAL_LIMIT
        if self.setpoint_ack:
            word |= SW_SETPOINT_ACK
        if self.following_error:
            word |= SW_FOLLOWING_ERROR
        return word

    @property
    def position_actual(self) -> int:
        return round(self.actual)

    @property
    def monitoring_host(self) -> bool:
        """True once a heartbeat of the consumer's producer arrived (CiA 301: monitoring
        starts with the first heartbeat after 0x1016 is set)."""
        return self._host_heartbeat_at is not None

    @property
    def limits(self) -> tuple[int, int]:
        return self.od_int(0x607D, 1), self.od_int(0x607D, 2)

    def _on_read(self, index: int, subindex: int, od: ODVariable) -> int | None:
        live = {0x6041: lambda: self.statusword, 0x6064: lambda: self.position_actual,
                0x6061: lambda: self.mode, 0x603F: lambda: self.error_code,
                0x1001: lambda: self.error_register}
        if (index, subindex) == (0x1018, 4):
            return self.serial_number
        return live[index]() if index in live else None

    def _on_write(self, index: int, subindex: int, od: ODVariable, data: bytes) -> None:
        # Runs before canopen stores the value; raising SdoAbortedError refuses the write.
        value = od.decode_raw(data)
        if not isinstance(value, int):
            # Every object of the drive's dictionary is an integer (od.OBJECTS).
            raise TypeError(f"0x{index:04X}:{subindex}: expected an integer, decoded {value!r}")
        self._validate_write(index, subindex, value)
        if self._pending_writes is not None:
            self._pending_writes.append((index, subindex, value))
        else:
            self._react([(index, subindex, value)])

    def _validate_write(self, index: int, subindex: int, value: int) -> None:
        if index in _MAPPING_PAIRS:
            if self.faults.refuse_pdo_remap:
                raise SdoAbortedError(ABORT_READ_ONLY)
            if codec.cob_id_of(self.node_id, self.od_int(_MAPPING_PAIRS[index], 1)) is not None \
                    and self.node.nmt.state == "OPERATIONAL":
                raise SdoAbortedError(ABORT_DEVICE_STATE)  # CiA 301: disable the PDO first
            if subindex == 0 and value > 8:
                raise SdoAbortedError(ABORT_PDO_TOO_LONG)
            if subindex > 0 and value:
                self._validate_mapping_entry(value)
        elif index in _MAPPING_PAIRS.values() and subindex == 1 and value & PDO_COB_ID_EXTENDED:
            # CiA 301: bit 29 asks for a 29-bit identifier, which these drives do not speak;
            # stored, it would stop the drive from recognising its own PDOs.
            raise SdoAbortedError(ABORT_VALUE_RANGE)
        elif index == 0x6060 and value not in (MODE_NONE, MODE_PROFILE_POSITION):
            raise SdoAbortedError(ABORT_VALUE_RANGE)

    def _validate_mapping_entry(self, raw: int) -> None:
        try:
            entry = codec.decode_mapping_entry(self.node_id, raw)
            var = self._od.get_variable(entry.index, entry.subindex)
        except Cia402FrameError:
            raise SdoAbortedError(ABORT_NOT_MAPPABLE) from None
        if var is None or not var.pdo_mappable or len(var) != entry.bits:
            raise SdoAbortedError(ABORT_NOT_MAPPABLE)

    def _react(self, writes: list[tuple[int, int, int]]) -> None:
        # Targets and limits first, the controlword last: an RPDO carrying both a target and a
        # new set-point must see the new target.
        for index, _subindex, value in sorted(writes, key=lambda w: w[0] == 0x6040):
            if index == 0x6040:
                self._apply_controlword(value)
            elif index == 0x607A:
                self.received_targets.append(value)
            elif index == 0x6060:
                self.mode = value
            elif index == 0x1016:
                self._host_heartbeat_at = None  # monitoring restarts with the next heartbeat

    # -- 402 state machine and profile position ---------------------------------------------

    def _apply_controlword(self, controlword: int) -> None:
        previous, self.controlword = self.controlword, controlword
        if self.state in AUTOMATIC:
            return  # NOT READY TO SWITCH ON and FAULT REACTION ACTIVE ignore commands
        new_state, transition = apply(self.state, decode_command(controlword, previous))
        if transition is not None:
            self._enter(new_state, transition)
        if self.state == State.OPERATION_ENABLED and self.mode == MODE_PROFILE_POSITION:
            self._setpoint_handshake(controlword, previous)

    def _enter(self, new_state: State, transition: str) -> None:
        logger.debug("node %d: %s -> %s (transition %s)", self.node_id, self.state.value,
                     new_state.value, transition)
        if new_state == State.OPERATION_ENABLED:
            # Enabling never makes the joint jump: the demand starts where the joint is.
            self.motion.position, self.motion.velocity = self.actual, 0.0
            self.target = None
        elif new_state not in (State.QUICK_STOP_ACTIVE,):
            self.motion.stop_here()
            self.target = None
            self.setpoint_ack = False
        if transition == "15":
            self.error_code, self.error_register, self.following_error = 0, 0, False
            self._emcy(0x0000, 0)  # CiA 301 "error reset"
        self.state = new_state

    def _setpoint_handshake(self, controlword: int, previous: int) -> None:
        rising = controlword & CW_NEW_SETPOINT and not previous & CW_NEW_SETPOINT
        if rising:
            requested = self.od_int(0x607A)
            if controlword & CW_RELATIVE:
                base = self.target if self.target is not None else self.position_actual
                requested += base
            low, high = self.limits
            applied = min(max(requested, low), high)
            self.limit_active = applied != requested
            if self.limit_active:
                self.clamped_targets.append((requested, applied))
            self.target = applied
            self.setpoint_ack = True
        elif not controlword & CW_NEW_SETPOINT:
            self.setpoint_ack = False

    def _target_reached(self) -> bool:
        if self.state == State.QUICK_STOP_ACTIVE:
            return self.motion.standing
        if self.state != State.OPERATION_ENABLED:
            return False
        if self.controlword & CW_HALT or self.target is None:
            return self.motion.standing
        return self.motion.standing and abs(self.actual - self.target) < 1.0

    def fault(self, code: int, register_bits: int) -> None:
        """Transition 13: the drive stops and reports ``code`` by EMCY and 0x603F."""
        if self.state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            return
        self.error_code = code
        self.error_register |= register_bits | ERR_GENERIC
        self.following_error = code == EMCY_FOLLOWING_ERROR
        self._enter(State.FAULT_REACTION_ACTIVE, FAULT_TRANSITION)
        self._emcy(code, self.error_register)

    def inject_fault(self, kind: str) -> None:
        """One-shot fault: ``"overload"`` (EMCY 0x2310) or ``"following_error"`` (0x8611)."""
        code, register = FAULT_KINDS[kind]
        self.fault(code, register)

    def demand(self) -> int | None:
        """The profile generator's position demand, counts, while the drive drives its motor
        (OPERATION ENABLED or QUICK STOP ACTIVE, not stuck, not bus-off); None otherwise. An
        outside physics model moves the joint there."""
        if self.state not in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE) \
                or self.faults.stuck or self.faults.bus_off:
            return None
        return round(self.motion.position)

    def set_position_actual(self, counts: float) -> None:
        """Where an outside physics model put the joint: 0x6064, sent in the TPDO when it
        changed. A drive that is not driving its motor follows with its demand, so an enable
        starts where the joint is."""
        changed, self.actual = counts != self.actual, float(counts)
        if self.state not in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE):
            self.motion.position = self.actual
        if changed and not self.faults.bus_off:
            try:
                self._send_tpdo(self._clock.now())
            except Cia402FrameError:
                self.rejected_frames += 1  # a mapping made unusable by a bad write

    def force_state(self, state: State) -> None:
        """Put the state machine in ``state`` directly (tests of the transition table)."""
        self.state = state
        self.motion.stop_here()
        self.target = None

    # -- frames ------------------------------------------------------------------------------

    def _send(self, cob_id: int, data: bytes) -> None:
        self._network.send_message(cob_id, data)

    def _emcy(self, code: int, register: int) -> None:
        self.emcy_sent.append(code)
        self._send(codec.EMCY_BASE + self.node_id, codec.encode_emcy(code, register))

    def send_sdo_reply(self, reply: bytes) -> None:
        fate = self.faults.reply_fate()
        if fate == "drop":
            self.sdo_replies_dropped += 1
        elif fate == "delay":
            self.sdo_replies_delayed += 1
            self._delayed.append((self._clock.now() + self.faults.sdo_delay_s, reply))
        else:
            self._send(codec.SDO_TX_BASE + self.node_id, reply)

    def on_nmt(self, command: int) -> None:
        if command == codec.NMT_START:
            self.node.nmt.state = "OPERATIONAL"
            self._send_tpdo(self._clock.now(), force=True)
        elif command == codec.NMT_STOP:
            self.node.nmt.state = "STOPPED"
        elif command == codec.NMT_ENTER_PRE_OPERATIONAL:
            self.node.nmt.state = "PRE-OPERATIONAL"
        else:
            self._reset(application=command == codec.NMT_RESET_NODE)

    def _reset(self, application: bool) -> None:
        store = self.node.data_store
        for index in list(store):
            if application or index < 0x2000:
                del store[index]
        if application:
            self.state, self.mode, self.controlword = State.NOT_READY_TO_SWITCH_ON, MODE_NONE, 0
            self.error_code = self.error_register = 0
            self.motion.stop_here()
            self.target = None
        self._host_heartbeat_at = None
        self.boot()

    def boot(self) -> None:
        """Send the boot-up message and enter PRE-OPERATIONAL, as after power-on."""
        self.node.nmt.state = "INITIALISING"  # canopen's slave sends the boot-up frame here
        self.node.nmt.state = "PRE-OPERATIONAL"
        self._next_heartbeat = self._clock.now()

    def on_sdo_request(self, data: bytes) -> None:
        codec.check_sdo_length(self.node_id, data)
        if self.node.nmt.state == "STOPPED":
            return  # CiA 301: no SDO in STOPPED
        self.node.sdo.on_request(codec.SDO_RX_BASE + self.node_id, bytearray(data), 0.0)

    def rpdo_cob_id(self) -> int | None:
        return codec.cob_id_of(self.node_id, self.od_int(0x1400, 1))

    def _mapping(self, index: int) -> tuple[codec.MappedObject, ...]:
        count = self.od_int(index, 0)
        if count > 8:
            raise Cia402FrameError(self.node_id, f"0x{index:04X} maps {count} objects")
        return tuple(codec.decode_mapping_entry(self.node_id, self.od_int(index, s))
                     for s in range(1, count + 1))

    def on_rpdo(self, data: bytes) -> None:
        if self.node.nmt.state != "OPERATIONAL":
            return  # PDOs only count in OPERATIONAL
        try:
            parts = codec.split_pdo(self.node_id, self._mapping(0x1600), data)
        except Cia402FrameError:
            self._emcy(EMCY_PDO_LENGTH, self.error_register | ERR_COMMUNICATION)
            raise
        self._pending_writes = []
        try:
            for mapped, chunk in parts:
                self.node.set_data(mapped.index, mapped.subindex, chunk)
            writes = self._pending_writes
        except SdoAbortedError as exc:
            raise Cia402FrameError(self.node_id, f"RPDO refused: {exc}") from None
        finally:
            self._pending_writes = None
        self._react(writes)
        self._send_tpdo(self._clock.now())

    def on_sdo_processed(self) -> None:
        self._send_tpdo(self._clock.now())

    def on_heartbeat_from(self, producer: int) -> None:
        consumer = self.od_int(0x1016, 1)
        if consumer & 0xFFFF and (consumer >> 16) & 0x7F == producer:
            self._host_heartbeat_at = self._clock.now()

    def _send_tpdo(self, now: float, force: bool = False) -> None:
        if self.node.nmt.state != "OPERATIONAL":
            return
        cob_id = codec.cob_id_of(self.node_id, self.od_int(0x1800, 1))
        if cob_id is None:
            return
        frame = b"".join(self.node.get_data(m.index, m.subindex) for m in self._mapping(0x1A00))
        event_timer = self.od_int(0x1800, 5) / 1000.0
        due = event_timer > 0 and now >= self._next_tpdo
        if force or due or frame != self._last_tpdo:
            self._send(cob_id, frame)
            self._last_tpdo = frame
            self._next_tpdo = now + event_timer

    # -- time --------------------------------------------------------------------------------

    def tick(self, now: float) -> None:
        dt = 0.0 if self._last_tick is None else now - self._last_tick
        self._last_tick = now
        if self.state in AUTOMATIC:
            self.state = AUTOMATIC[self.state][0]
        self._move(dt)
        self._supervise_host(now)
        self._produce_heartbeat(now)
        self._release_delayed(now)
        try:
            self._send_tpdo(now)
        except Cia402FrameError:
            self.rejected_frames += 1  # a mapping made unusable by a bad write: send nothing

    def _move(self, dt: float) -> None:
        if self.state == State.OPERATION_ENABLED:
            halted = bool(self.controlword & CW_HALT)
            target = None if halted or self.target is None else float(self.target)
        elif self.state == State.QUICK_STOP_ACTIVE:
            target = None
        else:
            self.motion.stop_here()
            return
        self.motion.step(dt, target, self.od_int(0x6081), self.od_int(0x6083),
                         self.od_int(0x6084))
        if not self.faults.stuck:
            self.actual = self.motion.position
        elif abs(self.motion.position - self.actual) > self.od_int(0x6065):
            self.fault(EMCY_FOLLOWING_ERROR, ERR_PROFILE)

    def _supervise_host(self, now: float) -> None:
        consumer_ms = self.od_int(0x1016, 1) & 0xFFFF
        if consumer_ms and self._host_heartbeat_at is not None \
                and now - self._host_heartbeat_at > consumer_ms / 1000.0:
            self._host_heartbeat_at = None
            self.fault(EMCY_HEARTBEAT, ERR_COMMUNICATION)

    def _produce_heartbeat(self, now: float) -> None:
        period_ms = self.od_int(0x1017)
        if period_ms and now >= self._next_heartbeat:
            self._send(codec.HEARTBEAT_BASE + self.node_id, bytes([self.node.nmt._state]))
            self._next_heartbeat = now + period_ms / 1000.0

    def _release_delayed(self, now: float) -> None:
        due = [reply for at, reply in self._delayed if at <= now]
        self._delayed = [(at, reply) for at, reply in self._delayed if at > now]
        for reply in due:
            self._send(codec.SDO_TX_BASE + self.node_id, reply)


class _EmulatorNetwork(canopen.Network):
    """A canopen network whose received frames all go through the emulator's one entry point,
    and whose sent frames are dropped for drives that are bus-off."""

    def __init__(self, bus: can.BusABC, emulator: Cia402Emulator) -> None:
        super().__init__(bus)
        self._emulator = emulator

    def notify(self, can_id: int, data: bytearray, timestamp: float) -> None:
        self._emulator.on_frame(can_id, bytes(data))

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        drive = self._emulator.drives.get(codec.node_of(can_id))
        if drive is not None and drive.faults.bus_off:
            return
        super().send_message(can_id, data, remote)


class Cia402Emulator:
    """Emulated CiA 402 drives sharing one python-can bus.

    Knobs, per drive (``emulator[node_id]``):

    * ``.faults.sdo_drop_rate``, ``.faults.sdo_delay_rate``, ``.faults.sdo_delay_s``: dropped
      and delayed SDO replies, drawn from a generator seeded with ``seed`` and the node id;
    * ``.faults.stuck``: the joint stops moving, which ends in a following-error fault
      (EMCY 0x8611) once the demand is 0x6065 counts away;
    * ``.inject_fault("overload")`` (EMCY 0x2310) or ``.inject_fault("following_error")``
      (EMCY 0x8611): FAULT REACTION ACTIVE, then FAULT on the next tick;
    * ``.faults.bus_off``: the drive goes silent and deaf (the host sees its heartbeat stop);
    * ``.faults.refuse_pdo_remap``: PDO mapping writes are aborted (host falls back to SDO);
    * ``.force_state(state)``: set the 402 state directly;
    * ``settle_on_frame=True``: the automatic transitions (NOT READY TO SWITCH ON, FAULT
      REACTION ACTIVE) also complete on every received frame, not only on a tick, for a
      manual clock that is advanced seldom (in step with a simulation).

    An outside physics model couples through ``drive.demand()`` (where the drive wants the
    joint) and ``drive.set_position_actual(counts)`` (where it is), under ``emulator.lock``;
    ``frames_handled`` counts the frames received so far.

    Behaviour a test can rely on: a target outside 0x607D is clamped to the nearest limit and
    flagged (statusword bit 11, ``clamped_targets``); every value written to 0x607A is kept
    in ``received_targets``; when the heartbeat of the host named in 0x1016 is silent longer
    than its consumer time, the drive faults with EMCY 0x8130; quick stop decelerates and
    stays in QUICK STOP ACTIVE (option code 6). Every new set-point is taken at once (bit 5
    is not needed).

    Time: pass ``clock=ManualClock()`` and call ``advance(dt)``; otherwise a thread ticks the
    drives every ``TICK_S`` seconds of wall time. ``on_frame`` is the one entry point for
    received frames; it never raises, malformed frames are counted in ``frame_errors``.
    """

    TICK_S = 0.005
    NOTIFIER_CYCLE = 0.05  # short, so stop() does not wait a second for the notifier

    def __init__(self, node_ids: Iterable[int] = range(1, 7), *, channel: str = "cia402",
                 interface: str = "virtual", bus: can.BusABC | None = None,
                 clock: Clock | None = None, seed: int = 0,
                 initial_positions: Mapping[int, int] | None = None,
                 settle_on_frame: bool = False, **bus_kwargs: Any) -> None:
        self.node_ids = tuple(node_ids)
        if not self.node_ids or len(set(self.node_ids)) != len(self.node_ids) \
                or not all(1 <= n <= 127 for n in self.node_ids):
            raise ValueError(f"node ids must be distinct and within 1..127: {self.node_ids}")
        self.clock: Clock = clock or WallClock()
        self._bus_args = dict(interface=interface, channel=channel, **bus_kwargs)
        if interface == "virtual":
            self._bus_args.setdefault("receive_own_messages", False)
        self._bus = bus
        self._own_bus = bus is None
        self._seed = seed
        self._initial = dict(initial_positions or {})
        self.lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.network: _EmulatorNetwork | None = None
        self.drives: dict[int, EmulatedDrive] = {}
        self.frame_errors = 0
        self.last_frame_error: Cia402Error | None = None
        self.settle_on_frame = settle_on_frame
        self.frames_handled = 0

    def __getitem__(self, node_id: int) -> EmulatedDrive:
        return self.drives[node_id]

    def start(self) -> Cia402Emulator:
        if self._bus is None:
            self._bus = can.Bus(**self._bus_args)
        self.network = _EmulatorNetwork(self._bus, self)
        self.network.NOTIFIER_CYCLE = self.NOTIFIER_CYCLE
        with self.lock:
            for node_id in self.node_ids:
                faults = DriveFaults(seed=self._seed * 1000 + node_id)
                self.drives[node_id] = EmulatedDrive(node_id, self.network, self.clock, faults,
                                                     self._initial.get(node_id, 0))
            self.network.connect()
            for drive in self.drives.values():
                drive.boot()
            self._tick_locked()
        if not isinstance(self.clock, ManualClock):
            self._thread = threading.Thread(target=self._run, name="cia402-emulator",
                                            daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.network is not None:
            if self.network.notifier is not None:
                self.network.notifier.stop(self.network.NOTIFIER_SHUTDOWN_TIMEOUT)
            if self._own_bus and self._bus is not None:
                self._bus.shutdown()
            self.network = None

    def __enter__(self) -> Cia402Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        while not self._stop.wait(self.TICK_S):
            self.step()

    def step(self) -> None:
        with self.lock:
            self._tick_locked()

    def _tick_locked(self) -> None:
        now = self.clock.now()
        for drive in self.drives.values():
            if not drive.faults.bus_off:
                drive.tick(now)

    def advance(self, dt: float) -> None:
        """Move a manual clock forward in ticks of ``TICK_S``, running the drives each tick."""
        if not isinstance(self.clock, ManualClock):
            raise TypeError("advance() needs the emulator to run on a ManualClock")
        remaining = dt
        while remaining > 1e-12:
            step = min(self.TICK_S, remaining)
            self.clock.advance(step)
            self.step()
            remaining -= step

    def on_frame(self, can_id: int, data: bytes) -> None:
        """Handle one received frame; malformed ones are counted, nothing is raised."""
        with self.lock:
            if self.settle_on_frame:
                for drive in self.drives.values():
                    if drive.state in AUTOMATIC and not drive.faults.bus_off:
                        drive.state = AUTOMATIC[drive.state][0]
            try:
                self._dispatch(can_id, bytes(data))
            except (Cia402Error, SdoAbortedError, struct.error) as exc:
                # struct.error can only come from canopen's own decoding of a frame we
                # already length-checked; it is still a bad frame, not an emulator crash.
                self.frame_errors += 1
                self.last_frame_error = exc if isinstance(exc, Cia402Error) else \
                    Cia402FrameError(codec.node_of(can_id), str(exc))
            finally:
                self.frames_handled += 1

    def _dispatch(self, can_id: int, data: bytes) -> None:
        live = [d for d in self.drives.values() if not d.faults.bus_off]
        if can_id == codec.NMT_COB_ID:
            command, target = codec.decode_nmt(data)
            for drive in live:
                if target in (0, drive.node_id):
                    drive.on_nmt(command)
            return
        base, node_id = can_id & 0x780, codec.node_of(can_id)
        if base == codec.HEARTBEAT_BASE:
            codec.decode_heartbeat(node_id, data)
            for drive in live:
                drive.on_heartbeat_from(node_id)
            return
        for drive in live:
            if can_id == codec.SDO_RX_BASE + drive.node_id:
                drive.on_sdo_request(data)
                drive.on_sdo_processed()
            elif can_id == drive.rpdo_cob_id():
                drive.on_rpdo(data)
