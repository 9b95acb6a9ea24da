"""A chain of emulated servos behind a pseudo-terminal, whatever their protocol: the servos by
id and what a test does to one of them (jam it, latch a hardware error, move it from outside).

A protocol's emulator subclasses `ServoChainServer`, builds its `servos` and the `chain` that
answers instruction packets, and keeps its protocol's own replies (faults, checksums).
"""

from __future__ import annotations

from typing import Any, Generic, Protocol, TypeVar

from .pty_server import PtyChainServer


class EmulatedServoLike(Protocol):
    stuck: bool

    def raise_hardware_error(self, bit: int = ...) -> None: ...

    def set_joint_ticks(self, ticks: float) -> None: ...


ServoT = TypeVar("ServoT", bound=EmulatedServoLike)
ServoT_co = TypeVar("ServoT_co", bound=EmulatedServoLike, covariant=True)


class ChainLike(Protocol[ServoT_co]):
    def find(self, device_id: int) -> ServoT_co | None: ...

    def answer(self, packet: Any) -> list[bytes]: ...


class ServoChainServer(PtyChainServer, Generic[ServoT]):
    """`PtyChainServer` with servos: `servos` in chain order, `chain` answering for them."""

    servos: list[ServoT]
    chain: ChainLike[ServoT]

    def servo(self, device_id: int) -> ServoT:
        """The servo with `device_id`. Raises KeyError when the chain has none."""
        servo = self.chain.find(device_id)
        if servo is None:
            raise KeyError(f"no servo with id {device_id} on the chain {self.port}")
        return servo

    def set_stuck(self, device_id: int, stuck: bool = True) -> None:
        """The joint no longer moves (a jammed gear, a held link), or moves again."""
        with self.lock:
            self.servo(device_id).stuck = stuck

    def inject_hardware_error(self, device_id: int, bit: int | None = None) -> None:
        """Latch a hardware error: status bit `bit`, the servo's overload bit when None."""
        with self.lock:
            servo = self.servo(device_id)
            if bit is None:
                servo.raise_hardware_error()
            else:
                servo.raise_hardware_error(bit)

    def set_joint_ticks(self, device_id: int, ticks: float) -> None:
        """Where an outside physics model put the joint, in encoder ticks."""
        with self.lock:
            self.servo(device_id).set_joint_ticks(ticks)

    def _answer(self, packet: Any) -> list[bytes]:
        return self.chain.answer(packet)
