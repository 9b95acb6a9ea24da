"""The developmental learner of Chao et al. (2014), the experiment, and its public API.

    import pointing

    with pointing.open_robot("sim") as robot:
        robot.move_to(pointing.Degrees(95), pointing.Degrees(150))
        print(robot.joints(), robot.detect())

    result = pointing.run(seed=0, episodes=4, out="runs/mine")
    print(result.metrics.evaluation)

Angles on this surface are `Degrees` (a bare number is refused: its unit is unknown),
lengths metres, image positions pixels. The names are loaded when first used (PEP 562), so
`import pointing` (and the `pointing` command's start-up) stays quick.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what the names below are, for type checkers and the API reference
    from pointing.api.angles import Degrees, Joints
    from pointing.api.robot import Detection, Move, Robot, load_config, open_robot
    from pointing.api.runs import Evaluation, Metrics, RunResult, RunStopped, Stage, evaluate, replay, run, sweep

_HOMES: dict[str, str] = {
    "Degrees": "pointing.api.angles", "Joints": "pointing.api.angles",
    "open_robot": "pointing.api.robot", "Robot": "pointing.api.robot", "Move": "pointing.api.robot",
    "Detection": "pointing.api.robot", "load_config": "pointing.api.robot",
    "run": "pointing.api.runs", "evaluate": "pointing.api.runs", "replay": "pointing.api.runs",
    "sweep": "pointing.api.runs",
    "RunResult": "pointing.api.runs", "RunStopped": "pointing.api.runs", "Metrics": "pointing.api.runs",
    "Evaluation": "pointing.api.runs", "Stage": "pointing.api.runs",
}

__all__ = [
    "Degrees", "Detection", "Evaluation", "Joints", "Metrics", "Move", "Robot", "RunResult", "RunStopped", "Stage",
    "__version__", "evaluate", "load_config", "open_robot", "replay", "run", "sweep",
]


def __getattr__(name: str) -> Any:
    if name == "__version__":
        from importlib.metadata import version

        return version("pointing-stack")
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'pointing' has no attribute {name!r}")
    return getattr(importlib.import_module(home), name)
