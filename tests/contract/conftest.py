"""One contract, every backend: the way python-can runs one back-to-back suite on many buses.

Backends that need hardware run only when an environment variable names the device, and
are skipped with the reason otherwise.
"""

from __future__ import annotations

import os

import pytest

from hal.registry import BACKENDS, open_robot
from pointing.setup.config import load, robot_spec


def _open(name: str):
    descriptor = BACKENDS[name]
    needs = descriptor.device_env
    if needs and not os.environ.get(needs):
        pytest.skip(f"backend {name!r} needs real hardware: set {needs}")
    overrides: dict = {"backend": name}
    if needs and descriptor.device_option:
        overrides[descriptor.section] = {descriptor.device_option: os.environ[needs]}
    config = load(None, overrides)
    return open_robot(name, robot_spec(config), config.backend_options)


@pytest.fixture(params=list(BACKENDS))
def robot(request):
    robot = _open(request.param)
    yield robot
    robot.close()


@pytest.fixture
def active_arm(robot):
    robot.arm.configure()
    robot.arm.activate()
    return robot.arm
