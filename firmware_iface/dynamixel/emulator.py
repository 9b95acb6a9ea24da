"""A chain of emulated X-series servos (any mix of the models `models` knows) behind a pseudo-terminal.

    emu = DynamixelChainEmulator(ids=range(1, 7))
    emu.start()                      # serving thread; or emu.serve_forever() in the foreground
    client = DynamixelClient(emu.port)
"""

from __future__ import annotations

import logging
import os
import select
import threading
import time
import tty
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence

from .chain import REPLY_LEVELS, ServoChain
from .errors import RESULT_FAIL, ChecksumError, DynamixelError
from .faults import LineFaults
from .models import XM430_W350, ModelSpec
from .protocol import BROADCAST_ID, Packet, PacketDecoder
from .records import LOG_LIMIT, BoundedLog, GoalRecord, Refusal
from .servo_model import HW_OVERLOAD_BIT, EmulatedServo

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

    Each servo has its model's control table (`models.MODELS`) as a byte array and follows the ROBOTIS
    e-manual (Protocol 2.0, byte stuffing and CRC): every instruction of `chain.py`, each
    item's access and range checked and refused with the manual's status error (range, length,
    limit, access: EEPROM is locked while torque is on), a goal position outside the min/max
    position limits refused with a data limit error (the servo does not clamp), Status Return
    Level honoured, Homing Offset applied to Present Position, the alert bit set while a
    hardware error is latched (which also drops torque until a reboot). A motion model moves
    each joint toward its goal at the profile velocity (the velocity limit when that is 0),
    timed by `clock`.

    Knobs:
      ids                  servo ids on the chain (default 1..6)
      spec                 model of every servo (default XM430-W350, model number 1020)
      models               one model per id instead (a mixed chain), in the order of `ids`
      clock                seconds; `time.monotonic` or a `ManualClock` for tests
      faults               `LineFaults`: seeded drop / corrupt-CRC / delay of replies
      clamp_goals          clamp an out-of-limit goal position instead of refusing it (off:
                           the real servo refuses)
      fast_sync_read       the firmware has Fast Sync Read and Fast Bulk Read (on); off, like
                           older firmware, they are answered with an instruction error
      encoder_offset_ticks {id: ticks} each encoder reads that much more than the joint's
                           true position (a horn mounted off), until homing corrects it
      log_limit            entries kept in each log
      set_stuck(id)        the joint no longer moves (a jammed gear, a held link)
      inject_hardware_error(id, bit)  latch a hardware error, 'overload' (bit 5) by default
      set_joint_ticks(id, ticks) let an outside physics model decide where a joint is
                           (under `lock`; `handled` and `wait_until_handled` tell when the
                           host's packets have all been handled)

    Records, each a `BoundedLog` of the newest `log_limit` entries: `goal_log` holds every goal
    position received, as received and as applied (None: refused), so a test can prove nothing
    outside the limits reached the wire; `refusals` every write a servo refused, with the reason
    in words; `servos` gives each servo.

    The chain never stops serving: a frame whose CRC does not match is answered with a CRC error
    by the servo it names (counted in `crc_errors`); any other mangled instruction is dropped
    unanswered, as on the real bus, and counted in `dropped_frames`, and so is a frame the line
    falls silent in (for the
    serving thread's 20 ms poll); a fault of the emulator itself while it handles a packet or
    serves the line (a bug, never the host's) is counted by type in `handler_faults`, kept in
    `last_handler_fault` and logged, and the packet gets a status packet with error
    'result_fail' (a unicast instruction to a servo on the chain) or no reply at all.
    """

    def __init__(
        self,
        ids: Iterable[int] = range(1, 7),
        *,
        spec: ModelSpec = XM430_W350,
        models: Sequence[ModelSpec] | None = None,
        clock: Callable[[], float] = time.monotonic,
        faults: LineFaults | None = None,
        clamp_goals: bool = False,
        fast_sync_read: bool = True,
        encoder_offset_ticks: Mapping[int, int] | None = None,
        log_limit: int = LOG_LIMIT,
    ) -> None:
        self.spec = spec
        self.faults = faults or LineFaults()
        self.goal_log: BoundedLog[GoalRecord] = BoundedLog(log_limit)
        self.refusals: BoundedLog[Refusal] = BoundedLog(log_limit)
        offsets = dict(encoder_offset_ticks or {})
        ids = list(ids)
        specs = [spec] * len(ids) if models is None else list(models)
        if len(specs) != len(ids):
            raise ValueError(f"one model per servo id: {len(ids)} ids, {len(specs)} models")
        self.servos = [
            EmulatedServo(i, model, clock, self.goal_log, self.refusals, clamp_goals=clamp_goals,
                          encoder_offset_ticks=offsets.get(i, 0))
            for i, model in zip(ids, specs)
        ]
        self.chain = ServoChain(self.servos, fast_reads=fast_sync_read)
        self.lock = threading.RLock()
        self.handled = 0  # instruction packets handled (for a caller that must wait for them)
        self.dropped_frames = 0  # mangled instructions (bad length or id, line gone quiet), unanswered
        self.crc_errors = 0  # instructions whose CRC did not match, answered with a CRC error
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
        servo = self.chain.find(device_id)
        if servo is None:
            raise KeyError(f"no servo with id {device_id} on the chain {self.port}")
        return servo

    def set_stuck(self, device_id: int, stuck: bool = True) -> None:
        with self.lock:
            self.servo(device_id).stuck = stuck

    def inject_hardware_error(self, device_id: int, bit: int = HW_OVERLOAD_BIT) -> None:
        with self.lock:
            self.servo(device_id).raise_hardware_error(bit)

    def set_joint_ticks(self, device_id: int, ticks: float) -> None:
        with self.lock:
            self.servo(device_id).set_joint_ticks(ticks)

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
                return self.chain.answer(packet)
            except Exception as exc:  # noqa: BLE001 - the chain must keep serving whatever happens
                return self._handler_fault(packet, exc)
            finally:
                self.handled += 1
                self._handled_changed.notify_all()

    def _count_fault(self, exc: Exception, what: object) -> None:
        self.handler_faults[type(exc).__name__] += 1
        self.last_handler_fault = exc
        logger.warning("fault of the emulator on %s while handling %s (counted in handler_faults)",
                       self.port, what, exc_info=exc)

    def _handler_fault(self, packet: Packet, exc: Exception) -> list[bytes]:
        self._count_fault(exc, packet)
        level = REPLY_LEVELS.get(packet.instruction)
        if packet.id == BROADCAST_ID or level is None:
            return []
        servo = self.chain.find(packet.id)
        if servo is None:
            return []
        try:
            reply = self.chain.reply(servo, RESULT_FAIL, level=level)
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
            except ChecksumError as error:
                self.crc_errors += 1
                if error.device_id is not None:
                    with self.lock:
                        replies = self.chain.crc_error(error.device_id)
                    yield from replies
                continue
            except DynamixelError:
                self.dropped_frames += 1  # a mangled instruction gets no answer, as on the real bus
                continue
            if packet is None:
                return
            yield from self.handle(packet)

    def line_quiet(self) -> None:
        """The line went quiet: a frame received only in part is dropped, like a servo's
        reception timeout, so noise that looked like the start of a long frame cannot swallow
        the next instructions while it waits for the rest."""
        if self._decoder.pending:
            self._decoder.clear()
            self.dropped_frames += 1

    # --- serving the pseudo-terminal ---------------------------------------------------------

    def _serve_once(self, wait_s: float) -> None:
        ready, _, _ = select.select([self._master], [], [], wait_s)
        if not ready:
            self.line_quiet()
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
                try:
                    self._serve_once(0.02)
                except Exception as exc:  # noqa: BLE001 - a fault of ours must not silence the chain
                    self._count_fault(exc, "the line")
                    self._stop.wait(0.02)  # a fault that repeats must not spin a core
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
