"""A run's metrics beside the paper's results (section 4.1) and the issue's tolerances.

Pure functions of metrics.json, so `pointing run` prints them and a test can check them on
crafted numbers.
"""

from __future__ import annotations

from typing import Any


def _first(stages: list[dict[str, Any]], name: str) -> dict[str, Any] | None:
    return next((s for s in stages if s["name"] == name), None)


def pointing_data_start(m: dict[str, Any]) -> int | None:
    """Training iteration at which the first pointing pattern was learned."""
    first = _first(m["stages"], "e_interaction")
    return None if first is None else first["end_iteration"]


def neurons_after_episodes(m: dict[str, Any], episodes: int) -> int | None:
    """Neurons when the given number of episodes had ended (each new episode opens a (c))."""
    starts = [s["start_iteration"] for s in m["stages"] if s["name"] == "c_attempt"]
    neurons = m["mran"]["neurons"]
    if len(starts) <= episodes or not neurons:
        return None
    return neurons[max(starts[episodes] - 1, 0)]


def error_recovery(m: dict[str, Any], baseline_window: int = 50) -> dict[str, Any]:
    """How far the error jumps when pointing data arrives and how long it takes to fall back
    to 1.5 times its level just before (the paper: "becomes large again and then falls")."""
    erms, start = m["mran"]["erms"], pointing_data_start(m)
    if start is None or start < baseline_window or start >= len(erms):
        return {"before": None, "peak": None, "recovered_after": None}
    before = sum(erms[start - baseline_window:start]) / baseline_window
    window = erms[start:start + 300]
    peak_at = max(range(len(window)), key=window.__getitem__)
    recovered = next((i for i in range(peak_at, len(window)) if window[i] <= 1.5 * before), None)
    return {"before": round(before, 4), "peak": round(window[peak_at], 4), "recovered_after": recovered}


def summary(m: dict[str, Any]) -> dict[str, Any]:
    neurons, erms = m["mran"]["neurons"], m["mran"]["erms"]
    at_end = m["mran"]["neurons_at_reaching_end"] or 0
    reach_stage = _first(m["stages"], "b_reach_in_range")
    ten = neurons_after_episodes(m, 10)
    return {
        "neurons_at_reaching_end": at_end,
        "share_of_reaching_neurons_by_250": round(neurons[249] / at_end, 3) if len(neurons) > 249 and at_end else None,
        "error_250_over_first_50": (round(erms[249] / (sum(erms[:50]) / 50), 3) if len(erms) > 249 else None),
        "stage_b_stimuli": None if reach_stage is None else reach_stage["stimuli"],
        "neurons_added_by_10_episodes": None if ten is None else ten - at_end,
        "neurons_final": m["mran"]["neurons_final"],
        "error_recovery": error_recovery(m),
    }
