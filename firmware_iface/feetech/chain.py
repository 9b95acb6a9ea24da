"""What a chain of emulated STS servos answers to each instruction.

Ping, read, write, reg write, action, sync read and sync write. A unicast instruction is
answered by the servo it names (reads and pings always; the rest only at Status Return Level
1); a broadcast is answered by none, as the vendor's table says of id 254; a sync read by each
listed servo present, in the order listed. An instruction the servos do not know, or one
whose parameters do not parse, gets no reply. No I/O here: `emulator.py` serves this on a pty.
"""

from __future__ import annotations

from . import protocol
from .protocol import BROADCAST_ID, Packet
from .servo_model import EmulatedServo


class ServoChain:
    """Servos on one line, answering instructions in the order the real chain would."""

    def __init__(self, servos: list[EmulatedServo]) -> None:
        self.servos = servos

    def find(self, device_id: int) -> EmulatedServo | None:
        return next((s for s in self.servos if s.id == device_id), None)

    def reply(self, servo: EmulatedServo, params: bytes = b"", *, always: bool = False,
              as_id: int | None = None) -> bytes | None:
        """A servo's status packet, or None when its Status Return Level (0) keeps it silent;
        from `as_id` when the instruction changed the servo's id (it answers as addressed)."""
        if not always and servo.get("status_return_level") == 0:
            return None
        return protocol.status(servo.id if as_id is None else as_id, servo.status_error_byte, params)

    def answer(self, packet: Packet) -> list[bytes]:
        """The status frames the chain sends back for one instruction packet."""
        instruction, params = packet.instruction, packet.params
        if instruction == protocol.SYNC_READ:
            return self._sync_read(params)
        if instruction == protocol.SYNC_WRITE:
            self._sync_write(params)
            return []
        targets = self.servos if packet.id == BROADCAST_ID else [s for s in self.servos if s.id == packet.id]
        replies = []
        for servo in targets:
            reply = self._unicast(servo, instruction, params)
            if reply is not None and packet.id != BROADCAST_ID:
                replies.append(reply)
        return replies

    def _unicast(self, servo: EmulatedServo, instruction: int, params: bytes) -> bytes | None:
        addressed = servo.id
        if instruction == protocol.PING:
            return self.reply(servo, always=True)
        if instruction == protocol.READ:
            if len(params) != 2:
                return None
            return self.reply(servo, servo.read(params[0], params[1]), always=True)
        if instruction in (protocol.WRITE, protocol.REG_WRITE):
            if len(params) < 2:
                return None
            if instruction == protocol.WRITE:
                servo.write(params[0], params[1:])
            else:
                servo.register_write(params[0], params[1:])
            return self.reply(servo, as_id=addressed)
        if instruction == protocol.ACTION:
            servo.action()
            return self.reply(servo, as_id=addressed)
        return None

    def _sync_read(self, params: bytes) -> list[bytes]:
        if len(params) < 3:
            return []
        address, length = params[0], params[1]
        replies = []
        for device_id in params[2:]:
            servo = self.find(device_id)
            if servo is not None:
                replies.append(protocol.status(servo.id, servo.status_error_byte, servo.read(address, length)))
        return replies

    def _sync_write(self, params: bytes) -> None:
        if len(params) < 2:
            return
        address, length = params[0], params[1]
        body, step = params[2:], length + 1
        for at in range(0, len(body) - length, step):
            data = body[at + 1 : at + step]
            servo = self.find(body[at])
            if servo is not None and len(data) == length:
                servo.write(address, data)
