"""Seeded fault injection on an emulated chain's replies: the line faults a real bus shows.

The corruption flips the frame's last byte, which is the checksum on every serial bus here
(Dynamixel's CRC-16 high byte, Feetech's one-byte checksum)."""

from __future__ import annotations

import random
from collections import Counter
from dataclasses import dataclass, field


@dataclass
class LineFaults:
    """Knobs for what happens to each status packet on its way back to the host.

    drop_p:     probability a reply is never sent (the host sees a timeout)
    corrupt_p:  probability a reply's CRC is broken (the host sees a checksum error)
    delay_p:    probability a reply is held back by `delay_s` seconds before it is sent
    seed:       the draws are reproducible: same seed, same faults on the same traffic
    `injected` counts what was actually done, so tests can compare it with the client's stats.
    """

    drop_p: float = 0.0
    corrupt_p: float = 0.0
    delay_p: float = 0.0
    delay_s: float = 0.0
    seed: int = 0
    injected: Counter[str] = field(default_factory=Counter)

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)

    def reseed(self, seed: int) -> None:
        self.seed = seed
        self._rng = random.Random(seed)

    def apply(self, frame: bytes) -> tuple[bytes | None, float]:
        """(the frame to send or None, seconds to wait first)."""
        # Draw all three every time, so one knob's value never shifts another's sequence.
        drop, corrupt, delay = self._rng.random(), self._rng.random(), self._rng.random()
        if drop < self.drop_p:
            self.injected["dropped"] += 1
            return None, 0.0
        if corrupt < self.corrupt_p:
            self.injected["corrupted"] += 1
            frame = frame[:-1] + bytes([frame[-1] ^ 0xFF])
        wait = 0.0
        if delay < self.delay_p:
            self.injected["delayed"] += 1
            wait = self.delay_s
        return frame, wait
