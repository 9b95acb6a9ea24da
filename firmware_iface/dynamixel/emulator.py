"""A chain of emulated X-series servos (any mix of the models `models` knows) behind a pseudo-terminal.

    emu = DynamixelChainEmulator(ids=range(1, 7))
    emu.start()                      # serving thread; or emu.serve_forever() in the foreground
    client = DynamixelClient(emu.port)
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping, Sequence

from firmware_iface.serial_bus.servo_chain_server import ServoChainServer

from .chain import REPLY_LEVELS, ServoChain
from .errors import RESULT_FAIL, ChecksumError
from .faults import LineFaults
from .models import XM430_W350, ModelSpec
from .protocol import BROADCAST_ID, Packet, PacketDecoder
from .records import LOG_LIMIT, BoundedLog, GoalRecord, Refusal
from .servo_model import EmulatedServo

__all__ = ["DynamixelChainEmulator"]


class DynamixelChainEmulator(ServoChainServer[EmulatedServo]):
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

    The chain never stops serving (`PtyChainServer`): a frame whose CRC does not match is
    answered with a CRC error by the servo it names (counted in `crc_errors`); a fault of the
    emulator itself gets a status packet with error 'result_fail' (a unicast instruction to a
    servo on the chain) or no reply at all.
    """

    chain: ServoChain
    thread_name = "dynamixel-emulator"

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
        super().__init__(PacketDecoder(), faults)
        self.spec = spec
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

    @property
    def crc_errors(self) -> int:
        """Instructions whose CRC did not match, answered with a CRC error."""
        return self.checksum_errors

    # --- the instructions --------------------------------------------------------------------

    def _fault_reply(self, packet: Packet) -> list[bytes]:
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

    def _checksum_replies(self, error: ChecksumError) -> list[bytes]:
        return [] if error.device_id is None else self.chain.crc_error(error.device_id)
