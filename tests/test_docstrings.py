"""The public API says what it raises: every public method of the HAL's interfaces and of
the learner's models has a docstring with a "Raises" sentence (or "Raises nothing")."""

from __future__ import annotations

import importlib
import inspect

import pytest

DOCUMENTED = [
    "hal.arm:ArmInterface", "hal.camera:Camera", "hal.demonstrator:Demonstrator", "hal.lifecycle:Lifecycle",
    "hal.registry:BackendDescriptor",  # SafeArm is documented by ArmInterface, which it implements
    "pointing.learner.mran:MRAN", "pointing.learner.sensorimotor:SensorimotorMap",
    "pointing.learner.attempt:AttemptPolicy", "pointing.learner.habituation:Habituation",
    "firmware_iface.cia402.client:Cia402Client",
]


def _public_methods(target: str) -> list[tuple[str, object]]:
    module, name = target.split(":")
    cls = getattr(importlib.import_module(module), name)
    # The class's own methods, not those it inherits from elsewhere (documented there).
    return [(f"{name}.{attr}", fn) for attr, fn in inspect.getmembers(cls, inspect.isfunction)
            if not attr.startswith("_") and fn.__qualname__.split(".")[0] == name]


@pytest.mark.parametrize("target", DOCUMENTED)
def test_every_public_method_says_what_it_raises(target):
    silent = [name for name, fn in _public_methods(target) if "Raises" not in (inspect.getdoc(fn) or "")]
    assert not silent, f"no Raises sentence in: {', '.join(silent)}"
