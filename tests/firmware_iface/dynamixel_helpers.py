"""Fixtures shared by the Dynamixel tests: an emulated chain on a pty and a client on it."""

from __future__ import annotations

import pytest

from firmware_iface.dynamixel import DynamixelChainEmulator, DynamixelClient, LineFaults
from hal.clock import ManualClock

IDS = [1, 2, 3, 4, 5, 6]


@pytest.fixture
def clock() -> ManualClock:
    return ManualClock()


@pytest.fixture
def faults() -> LineFaults:
    return LineFaults(seed=4)


@pytest.fixture
def emulator(clock, faults):
    with DynamixelChainEmulator(IDS, clock=clock, faults=faults) as emu:
        yield emu


@pytest.fixture
def client(emulator, monkeypatch):
    # Class-level knobs, shortened for every client the test makes.
    monkeypatch.setattr(DynamixelClient, "timeout_s", 0.05)
    monkeypatch.setattr(DynamixelClient, "retries", 2)
    with DynamixelClient(emulator.port) as dxl:
        yield dxl
