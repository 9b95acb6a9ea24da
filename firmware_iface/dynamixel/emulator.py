"""A chain of emulated XM430-W350 servos behind a pseudo-terminal.

    emu = DynamixelChainEmulator(ids=range(1, 7))
    emu.start()                      # serving thread; or emu.serve_forever() in the foreground
    client = DynamixelClient(emu.port)
"""

from __future__ import annotations

import logging
import os
import select
import struct
import threading
import time
import tty
from collections import Counter
from collections.abc import Callable, Iterable, Iterator

from . import protocol
from .control_table import XM430_W350, ModelSpec
from .errors import DynamixelError
from .faults import LineFaults
from .protocol import BROADCAST_ID, Packet, PacketDecoder
from .servo_model import DATA_LENGTH, HW_OVERLOAD_BIT, OK, RESULT_FAIL, EmulatedServo, GoalRecord

INSTRUCTION_ERROR = 2
logger = logging.getLogger(__name__)


class ManualClock:
    """A clock tests advance by hand, so the motion model is deterministic."""

    def __init__(self, start: float = 0.0) -> None:
        self.now = start

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds


class DynamixelChainEmulator:
    """Stateful emulator of a daisy chain of Dynamixel X-series servos on a pseudo-terminal.

    Each servo has the full X-series control table as a byte array and answers ping, read,
    write, reboot, sync read and sync write (Protocol 2.0, with byte stuffing and CRC), as the
    firmware does: EEPROM writes refused with error 'access' while torque is on, read-only
    registers refused, goal positions clamped to the servo's own min/max position limit
    registers, Status Return Level honoured, the alert bit set while a hardware error is latched
    (which also drops torque until a reboot). A motion model moves each joint toward its goal at
    the profile velocity (the velocity limit when that is 0), timed by `clock`.

    Knobs:
      ids                  servo ids on the chain (default 1..6)
      spec                 model (default XM430-W350, model number 1020)
      clock                seconds; `time.monotonic` or a `ManualClock` for tests
      faults               `LineFaults`: seeded drop / corrupt-CRC / delay of replies
      refuse_out_of_limit  answer an out-of-limit goal with error 'data_limit' instead of clamping
      set_stuck(id)        the joint no longer moves (a jammed gear, a held link)
      inject_hardware_error(id, bit)  latch a hardware error, 'overload' (bit 5) by default
      set_present_position(id, ticks) let an outside physics model decide where a joint is
                           (under `lock`; `handled` and `wait_until_handled` tell when the
                           host's packets have all been handled)

    Records: `goal_log` holds every goal position received, as received and as applied, so a
    test can prove nothing outside the limits reached the wire; `servos` gives each servo.

    The chain never stops serving: a mangled instruction is dropped unanswered, as on the real
    bus, and counted in `dropped_frames`, and so is a frame the line falls silent in (for the
    serving thread's 20 ms poll); a fault of the emulator itself while it handles a
    packet (a bug, never the host's) is counted by type in `handler_faults`, kept in
    `last_handler_fault` and logged, and the packet gets a status packet with error
    'result_fail' (a unicast instruction to a servo on the chain) or no reply at all.
    """

    def __init__(
        self,
        ids: Iterable[int] = range(1, 7),
        *,
        spec: ModelSpec = XM430_W350,
        clock: Callable[[], float] = time.monotonic,
        faults: LineFaults | None = None,
        refuse_out_of_limit: bool = False,
    ) -> None:
        self.spec = spec
        self.faults = faults or LineFaults()
        self.goal_log: list[GoalRecord] = []
        self.servos = [
            EmulatedServo(i, spec, clock, self.goal_log, refuse_out_of_limit=refuse_out_of_limit) for i in ids
        ]
        self.lock = threading.RLock()
        self.handled = 0  # instruction packets handled (for a caller that must wait for them)
        self.dropped_frames = 0  # mangled instructions (bad CRC, length or id), left unanswered
        self.handler_faults: Counter[str] = Counter()  # the emulator's own faults, by exception type
        self.last_handler_fault: Exception | None = None
        self._handled_changed = threading.Condition(self.lock)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master, self._slave = os.openpty()
        # Raw before anyone opens it: no echo, no line editing, no CR/LF translation.
        tty.setraw(self._slave)
        # Never block on a host that stopped reading: like a real bus, unread bytes are lost.
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        self._decoder = PacketDecoder()

    # --- the servos --------------------------------------------------------------------------

    def servo(self, device_id: int) -> EmulatedServo:
        for servo in self.servos:
            if servo.id == device_id:
                return servo
        raise KeyError(f"no servo with id {device_id} on the chain")

    def set_stuck(self, device_id: int, stuck: bool = True) -> None:
        with self.lock:
            self.servo(device_id).stuck = stuck

    def inject_hardware_error(self, device_id: int, bit: int = HW_OVERLOAD_BIT) -> None:
        with self.lock:
            self.servo(device_id).raise_hardware_error(bit)

    def set_present_position(self, device_id: int, ticks: float) -> None:
        with self.lock:
            self.servo(device_id).set_present_position(ticks)

    # --- the instructions --------------------------------------------------------------------

    def wait_until_handled(self, count: int, timeout_s: float) -> bool:
        """Until `handled` reaches `count`; False when `timeout_s` passed first."""
        with self._handled_changed:
            return self._handled_changed.wait_for(lambda: self.handled >= count, timeout_s)

    def handle(self, packet: Packet) -> list[bytes]:
        """The status frames the chain sends back for one instruction packet (no line faults).
        Never raises: see the class doc for what a fault of the emulator becomes."""
        with self.lock:
            try:
                return self._handle(packet)
            except Exception as exc:  # noqa: BLE001 - the chain must keep serving whatever happens
                return self._handler_fault(packet, exc)
            finally:
                self.handled += 1
                self._handled_changed.notify_all()

    def _handler_fault(self, packet: Packet, exc: Exception) -> list[bytes]:
        self.handler_faults[type(exc).__name__] += 1
        self.last_handler_fault = exc
        logger.warning("fault of the emulator while handling %s (counted in handler_faults)", packet, exc_info=exc)
        # The Status Return Level the instruction's own reply needs (see `_reply`).
        level = {protocol.PING: 0, protocol.READ: 1, protocol.WRITE: 2, protocol.REBOOT: 2}.get(packet.instruction)
        if packet.id == BROADCAST_ID or level is None:
            return []
        servo = next((s for s in self.servos if s.id == packet.id), None)
        if servo is None:
            return []
        try:
            reply = self._reply(servo, RESULT_FAIL, level=level)
        except Exception:  # noqa: BLE001 - not even an error status: the reply is dropped
            return []
        return [] if reply is None else [reply]

    def feed(self, data: bytes) -> Iterator[bytes]:
        """The status frames the chain sends back for `data`, the bytes as they came off the line
        (no line faults): what the serving thread does with every read from the pseudo-terminal.
        Split frames are kept until the rest arrives; never raises."""
        self._decoder.feed(data)
        while True:
            try:
                packet = self._decoder.next_packet()
            except DynamixelError:
                self.dropped_frames += 1  # a mangled instruction gets no answer, as on the real bus
                continue
            if packet is None:
                return
            yield from self.handle(packet)

    def _handle(self, packet: Packet) -> list[bytes]:
        with self.lock:
            if packet.instruction == protocol.STATUS:
                return []  # another device's reply on the bus
            if packet.instruction == protocol.SYNC_READ:
                return self._sync_read(packet)
            if packet.instruction == protocol.SYNC_WRITE:
                self._sync_write(packet)
                return []
            targets = self.servos if packet.id == BROADCAST_ID else [s for s in self.servos if s.id == packet.id]
            replies = []
            for servo in targets:
                reply = self._unicast(servo, packet)
                if reply is not None and (packet.id != BROADCAST_ID or packet.instruction == protocol.PING):
                    replies.append(reply)
            return replies

    def _reply(self, servo: EmulatedServo, error: int, params: bytes = b"", level: int = 2) -> bytes | None:
        # Status Return Level: 0 answers ping only, 1 adds read, 2 answers everything.
        if servo.get("status_return_level") < level:
            return None
        return protocol.status(servo.id, error | servo.status_error_byte, params)

    def _unicast(self, servo: EmulatedServo, packet: Packet) -> bytes | None:
        params = packet.params
        if packet.instruction == protocol.PING:
            info = struct.pack("<HB", servo.get("model_number"), servo.get("firmware_version"))
            return self._reply(servo, OK, info, level=0)
        if packet.instruction == protocol.READ:
            if len(params) != 4:
                return self._reply(servo, DATA_LENGTH, level=1)
            error, data = servo.read(*struct.unpack("<HH", params))
            return self._reply(servo, error, data, level=1)
        if packet.instruction == protocol.WRITE:
            if len(params) < 3:
                return self._reply(servo, DATA_LENGTH)
            (address,) = struct.unpack_from("<H", params)
            return self._reply(servo, servo.write(address, params[2:]))
        if packet.instruction == protocol.REBOOT:
            reply = self._reply(servo, OK)  # the servo answers, then restarts
            servo.reboot()
            return reply
        return self._reply(servo, INSTRUCTION_ERROR)

    def _sync_read(self, packet: Packet) -> list[bytes]:
        if len(packet.params) < 5:
            return []
        address, length = struct.unpack_from("<HH", packet.params)
        replies = []
        for device_id in packet.params[4:]:  # each servo answers in the order it is listed
            servo = next((s for s in self.servos if s.id == device_id), None)
            if servo is not None:
                error, data = servo.read(address, length)
                reply = self._reply(servo, error, data, level=1)
                if reply is not None:
                    replies.append(reply)
        return replies

    def _sync_write(self, packet: Packet) -> None:
        if len(packet.params) < 4:
            return
        address, length = struct.unpack_from("<HH", packet.params)
        body = packet.params[4:]
        for offset in range(0, len(body) - length, length + 1):
            device_id, data = body[offset], body[offset + 1 : offset + 1 + length]
            servo = next((s for s in self.servos if s.id == device_id), None)
            if servo is not None and len(data) == length:
                servo.write(address, data)

    # --- serving the pseudo-terminal ---------------------------------------------------------

    def _serve_once(self, wait_s: float) -> None:
        ready, _, _ = select.select([self._master], [], [], wait_s)
        if not ready:
            if self._decoder.pending:
                # The line went quiet inside a frame: like a servo's reception timeout, the
                # part received is dropped, so noise that looked like the start of a long frame
                # cannot swallow the next instructions while it waits for the rest.
                self._decoder.clear()
                self.dropped_frames += 1
            return
        try:
            data = os.read(self._master, 4096)
        except BlockingIOError:
            return
        for frame in self.feed(data):
            out, wait = self.faults.apply(frame)
            if wait:
                time.sleep(wait)
            if out is not None:
                self._write(out)

    def _write(self, frame: bytes) -> None:
        try:
            os.write(self._master, frame)
        except BlockingIOError:
            pass

    def serve_forever(self) -> None:
        """Answer the pseudo-terminal until `stop()` (or Ctrl-C in the foreground)."""
        self._stop.clear()
        try:
            while not self._stop.is_set():
                self._serve_once(0.02)
        except KeyboardInterrupt:
            pass

    def start(self) -> DynamixelChainEmulator:
        self._thread = threading.Thread(target=self.serve_forever, name="dynamixel-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None

    def close(self) -> None:
        self.stop()
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> DynamixelChainEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
