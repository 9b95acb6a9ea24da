"""The emulator and client on a real SocketCAN interface (vcan0 or hardware), when present."""

from __future__ import annotations

import math
import os

import can
import pytest

from firmware_iface.cia402 import Cia402Emulator, State

from .cia402_helpers import JOINTS, START_COUNTS, FastClient

CHANNEL = os.environ.get("CIA402_SOCKETCAN_CHANNEL", "vcan0")


def _socketcan_available() -> bool:
    try:
        can.Bus(interface="socketcan", channel=CHANNEL).shutdown()
    except Exception:  # noqa: BLE001 - any failure means: not usable here
        return False
    return True


pytestmark = pytest.mark.skipif(not _socketcan_available(),
                                reason=f"no socketcan on this machine (channel {CHANNEL})")


def test_bring_up_and_move_over_socketcan():
    with Cia402Emulator(channel=CHANNEL, interface="socketcan",
                        initial_positions=START_COUNTS) as emulator:
        with FastClient(JOINTS, interface="socketcan", channel=CHANNEL) as client:
            assert client.state("j1") == State.OPERATION_ENABLED
            assert client.move_to("j1", math.radians(80)) == pytest.approx(math.radians(80),
                                                                           abs=1e-4)
            assert emulator[1].received_targets
