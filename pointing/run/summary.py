"""The summary a finished run prints: its measures beside the paper's and the targets."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.table import Table

from pointing.run import paper_check
from pointing.run.directory import RunDirectory

__all__ = ["print_summary"]


def print_summary(m: dict[str, Any], directory: RunDirectory, *, figures: bool, out: Console) -> None:
    """The run's measures beside the paper's, as a table on `out` (a user's stdout; a sweep's
    run log), and where its metrics and figures are."""
    table = Table(title=f"run {directory.path}  ({m['backend']}, seed {m['seed']}, {m['wall_time_s']:.0f} s)")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_column("paper / target")
    if m.get("calibration_hash"):
        # The run keeps its own copy of the file it was given: that copy is the one named.
        table.caption = f"calibration {directory.calibration()} (sha256 {m['calibration_hash'][:12]}…)"
    else:
        table.caption = "no calibration: the config's own values"
    attempts = m["pointing"]["attempts_per_episode"]
    paper = paper_check.summary(m)
    recovery = paper["error_recovery"]
    rows = [
        ("neurons at the end of reaching", m["mran"]["neurons_at_reaching_end"], "20 (20 ± 6)"),
        ("  share present by iteration 250", paper["share_of_reaching_neurons_by_250"], "≥ 0.6"),
        ("error at iteration 250 / first 50", paper["error_250_over_first_50"], "≤ 0.2"),
        ("reaching ended at iteration", m["mran"]["reaching_end_iteration"], "~600"),
        ("neurons added by 10 episodes", paper["neurons_added_by_10_episodes"], "7 (7 ± 4)"),
        ("neurons at the end", m["mran"]["neurons_final"], "27 (27 ± 7)"),
        ("error on pointing data: before → peak", f"{recovery['before']} → {recovery['peak']}", "jumps"),
        ("  iterations until back within 1.5x", recovery["recovered_after"], "≤ 300"),
        ("stage (b) saturated after stimuli", paper["stage_b_stimuli"], "16 (16 ± 2)"),
        ("episodes / interactions", f"{m['pointing']['episodes']} / {m['pointing']['interactions']}", ""),
        ("captures failed after an interaction", _capture_failures(m), "0"),
        ("attempts, first 5 episodes (mean)", _mean(attempts[:5]), "falls"),
        ("attempts, last 5 episodes (mean)", _mean(attempts[-5:]), "falls"),
        ("Q moves reached J2 >= 175 deg", _q(m), "≥ 80 % of episodes"),
    ]
    e = m.get("evaluation")
    if e:
        rows += [
            ("eval: reach error mean / p95 px", f"{e['reach_error_px']['mean']} / {e['reach_error_px']['p95']}",
             "≤ 5 mean"),
            ("eval: reach covered", e["reach_success_rate"], "≥ 0.95"),
            ("eval: pointing success", e["pointing_success_rate"], "≥ 0.90"),
            ("eval: pointing angle error mean deg", e["pointing_angle_error_deg"]["mean"], ""),
        ]
    # What went wrong on the backend's lines and was retried or survived, one row per line.
    lines: dict[str, dict[str, int]] = m.get("line_faults") or {}
    if not lines:
        rows.append(("line faults", "none (no line)", ""))
    for line, counts in lines.items():
        seen = ", ".join(f"{name.replace('_', ' ')} {value}" for name, value in counts.items()
                         if value and name != "requests")
        of = f" of {counts['requests']} requests" if "requests" in counts else ""
        rows.append((f"line faults ({line})", (seen or "none") + of, "lost, retried, faulted"))
    for name, value, target in rows:
        table.add_row(name, str(value), target)
    out.print(table)
    drawn = directory.figures if figures else f"not drawn ([record] figures = false; pointing plots {directory.path})"
    out.print(f"metrics: {directory.file(RunDirectory.METRICS)}   figures: {drawn}")


def _capture_failures(m: dict[str, Any]) -> str:
    p = m["pointing"]
    # metrics.json of a build before the count: the same count from what it does hold
    failed = p.get("capture_failures", p["interactions"] - sum(p["episode_success"]))
    return f"{failed} of {p['interactions']}"


def _q(m: dict[str, Any]) -> str:
    q = m["pointing"]["q_moves"]
    return f"{q['reached_straight_elbow']} of {q['episodes_with_q_moves']} episodes"


def _mean(values: list[int]) -> str:
    return f"{sum(values) / len(values):.1f}" if values else "-"
