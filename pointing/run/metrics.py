"""metrics.json (its keys: docs/results.md, "metrics.json"), built from a run's state alone so that a resumed run
and an uninterrupted one write the same file, wall time aside, and the line-fault counters
of a backend with a line (`line_faults`, by line: what was lost and retried on the wire,
summed over the run's sessions; left out for the simulator, which has no line)."""

from __future__ import annotations

import platform
from importlib import metadata
from typing import Any

import cv2
import numpy as np

from hal.errors import HalError
from pointing.run.state import RunState


def versions() -> dict[str, str]:
    def version(name: str) -> str:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return "unknown"

    return {
        "package": version("pointing-stack"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pybullet": version("pybullet"),
        "opencv": cv2.__version__,
    }


STRAIGHT_DEG = 175.0  # the "straight elbow": within one 5-degree step of 180


def q_moves_straighten(state: RunState) -> dict[str, Any]:
    """Of the episodes whose attempts went on to Q moves, how many reached a straight elbow."""
    with_q = [t for t in state.trajectories if any(m["kind"] == "q" for m in t["moves"])]
    straight = [t for t in with_q
                if any(m["kind"] == "q" and m["joints_deg"][1] >= STRAIGHT_DEG for m in t["moves"])]
    return {"episodes_with_q_moves": len(with_q),
            "reached_straight_elbow": len(straight),
            "rate": round(len(straight) / len(with_q), 4) if with_q else None}


def unfinished_evaluation(method: str, why: BaseException) -> dict[str, Any]:
    """The `evaluation` of a run whose evaluation was refused, failed or stopped: every measure
    there, unmeasured (None), with what happened, so the session's metrics are never lost."""
    if isinstance(why, (KeyboardInterrupt, EOFError)):
        status = "stopped"  # Ctrl-C, or the person's input closed
    elif isinstance(why, HalError):
        status = "failed"  # a device fault
    else:
        status = "refused"
    return {"reach_error_px": {"mean": None, "p95": None}, "reach_success_rate": None,
            "pointing_success_rate": None, "pointing_angle_error_deg": {"mean": None, "p95": None},
            "n_reach": 0, "n_point": 0, "method": method, "status": status,
            "reason": str(why) or type(why).__name__}


def evaluation_owed(metrics: dict[str, Any]) -> bool:
    """Whether a finished run's metrics still owe their evaluation (one that did not finish)."""
    evaluation = metrics.get("evaluation")
    return isinstance(evaluation, dict) and "status" in evaluation


def _mean(values: list[int]) -> float | None:
    return round(sum(values) / len(values), 3) if values else None


def build(
    state: RunState,
    *,
    backend: str,
    seed: int,
    wall_time_s: float,
    config_hash: str,
    calibration_hash: str | None,
    evaluation: dict[str, Any] | None,
    line_faults: dict[str, dict[str, int]] | None = None,
) -> dict[str, Any]:
    lines = {"line_faults": line_faults} if line_faults else {}
    return {
        "backend": backend,
        "seed": seed,
        "wall_time_s": round(wall_time_s, 3),
        "versions": versions(),
        "config_hash": config_hash,
        "calibration_hash": calibration_hash,
        "finished": state.finished,
        "stages": [
            {"name": s.name, "start_iteration": s.start_iteration, "end_iteration": s.end_iteration,
             "stimuli": s.stimuli}
            for s in state.stages
        ],
        "mran": {
            "neurons": state.neurons,
            "erms": state.erms,
            "reaching_end_iteration": state.reaching_end_iteration,
            "neurons_at_reaching_end": state.neurons_at_reaching_end,
            "neurons_final": state.neurons[-1] if state.neurons else 0,
        },
        "excitation": state.excitation,
        "pointing": {
            "episodes": len(state.attempts_per_episode),
            "interactions": state.interactions,
            # every interaction hands the object to the hand; an episode it did not end captured failed there
            "capture_failures": state.interactions - sum(state.episode_success),
            "attempts_per_episode": state.attempts_per_episode,
            "episode_success": state.episode_success,
            "patterns": len(state.memory),
            "attempts_first_five_mean": _mean(state.attempts_per_episode[:5]),
            "attempts_last_five_mean": _mean(state.attempts_per_episode[-5:]),
            "q_moves": q_moves_straighten(state),
        },
        "trajectories": state.trajectories,
        "hand_unseen": state.hand_unseen,
        "forced_saturations": state.forced_saturations,
        "evaluation": evaluation,
        **lines,
    }
