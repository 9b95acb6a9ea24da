"""One arm interface: `hal.arm.ArmInterface` is what `Robot.arm` is typed with, every backend's
robot hands out an arm that keeps it, and a bare backend (below the safety layer) does not."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from hal.arm import ArmInterface
from hal.clock import ManualClock
from hal.mock import MockArm
from hal.safety import SafeArm
from tests.hal.conftest import SAFETY, SPEC

REPO = Path(__file__).resolve().parents[2]


def test_every_backend_hands_out_an_arm_interface(robot):
    assert isinstance(robot.arm, ArmInterface)
    assert robot.arm.clock is not None and robot.arm.limits == robot.arm.spec.limits


def test_the_safety_layer_keeps_the_interface_and_a_bare_backend_does_not():
    mock = MockArm(SPEC, ManualClock(), start=np.radians([70.0, 120.0]))
    assert isinstance(SafeArm(mock, SAFETY), ArmInterface)
    assert not isinstance(mock, ArmInterface)  # no move_to, limit, latch: never the learner's


def test_mypy_checks_the_interface_statically(tmp_path, monkeypatch, request):
    from mypy import api

    snippet = tmp_path / "uses_the_interface.py"
    snippet.write_text(textwrap.dedent('''\
        from hal.arm import ArmInterface
        from hal.mock import MockArm
        from hal.registry import Robot
        from hal.safety import SafeArm


        def safe(arm: SafeArm) -> ArmInterface:
            return arm


        def from_a_robot(robot: Robot) -> ArmInterface:
            return robot.arm


        def bare(arm: MockArm) -> ArmInterface:
            return arm  # line 16: a backend is not the learner's arm
        '''))
    monkeypatch.setenv("MYPYPATH", str(REPO))
    # pytest's cache where it is on (kept between runs: mypy is several times faster warm), else this test's own
    cache = request.config.cache.mkdir("mypy-arm-interface") if hasattr(request.config, "cache") else tmp_path / "mypy"
    out, err, status = api.run([str(snippet), "--follow-imports=silent", "--no-error-summary",
                                "--cache-dir", str(cache), "--show-error-codes"])
    errors = [line for line in out.splitlines() if ": error:" in line]
    assert len(errors) == 1 and f"{snippet.name}:16:" in errors[0], out + err
    assert 'got "MockArm", expected "ArmInterface"' in errors[0]
    assert status == 1
