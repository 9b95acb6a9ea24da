"""A chain of emulated STS3215 servos behind a pseudo-terminal.

    emu = FeetechChainEmulator(ids=range(1, 7))
    emu.start()                      # serving thread; or emu.serve_forever() in the foreground
    client = FeetechClient(emu.port)

Knobs and records as on the Dynamixel chain's emulator: `clock`, seeded `faults`,
`encoder_offset_ticks`, `goal_log` / `refusals` (bounded logs), `set_stuck`,
`inject_hardware_error(id, bit)` (a status bit; one the unloading condition names drops
torque), `set_joint_ticks` for an outside physics model, `power_cycle(id)` (what the EEPROM
lock kept is what comes back). The line never dies (`PtyChainServer`); a frame with a bad
checksum gets no reply, as the servo's status byte has no bit for it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping

from firmware_iface.serial_bus.faults import LineFaults
from firmware_iface.serial_bus.records import LOG_LIMIT, BoundedLog, GoalRecord, Refusal
from firmware_iface.serial_bus.servo_chain_server import ServoChainServer

from .chain import ServoChain
from .memory_table import STS3215, ModelSpec
from .protocol import PacketDecoder
from .servo_model import EmulatedServo

__all__ = ["FeetechChainEmulator"]


class FeetechChainEmulator(ServoChainServer[EmulatedServo]):
    """Stateful emulator of a daisy chain of Feetech STS3215 servos on a pseudo-terminal."""

    chain: ServoChain
    thread_name = "feetech-emulator"

    def __init__(
        self,
        ids: Iterable[int] = range(1, 7),
        *,
        spec: ModelSpec = STS3215,
        clock: Callable[[], float] = time.monotonic,
        faults: LineFaults | None = None,
        encoder_offset_ticks: Mapping[int, int] | None = None,
        log_limit: int = LOG_LIMIT,
    ) -> None:
        super().__init__(PacketDecoder(), faults)
        self.spec = spec
        self.goal_log: BoundedLog[GoalRecord] = BoundedLog(log_limit)
        self.refusals: BoundedLog[Refusal] = BoundedLog(log_limit)
        offsets = dict(encoder_offset_ticks or {})
        self.servos = [
            EmulatedServo(i, spec, clock, self.goal_log, self.refusals, encoder_offset_ticks=offsets.get(i, 0))
            for i in ids
        ]
        self.chain = ServoChain(self.servos)

    def power_cycle(self, device_id: int) -> None:
        with self.lock:
            self.servo(device_id).power_cycle()
