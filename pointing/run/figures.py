"""The run's figures, drawn from metrics.json alone so `pointing plots` can redraw them.

Figs. 7-10 follow the paper's; the last two show what the paper never did: attempts per
episode, and pointing success over the episodes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch
from matplotlib.ticker import MaxNLocator

from hal.files import atomic_write

STAGE_COLOURS = {
    "a_babbling": "tab:blue",
    "b_reach_in_range": "tab:green",
    "c_attempt": "tab:orange",
    "d_random": "tab:red",
    "e_interaction": "tab:purple",
}
MOVE_COLOURS = {"mran": "tab:blue", "q": "tab:orange", "random": "tab:red"}


def _figure(size: tuple[float, float], right: float = 0.975) -> tuple[plt.Figure, plt.Axes]:
    """One axes on a figure of `size` (in), its margins fixed: room for the tick labels, the
    axis labels and the title (and, with `right` < 1, a legend beside the axes). Fixed rather
    than `tight_layout`, which measures every text of the figure once more before the draw
    (a quarter of the figures' time)."""
    fig, ax = plt.subplots(figsize=size)
    width, height = size
    fig.subplots_adjust(left=0.7 / width, right=right, bottom=0.58 / height, top=1 - 0.36 / height)
    return fig, ax


def _save(fig: plt.Figure, path: Path) -> Path:
    # Whole or not at all: a stop or a kill mid-drawing leaves no half PNG that `missing`
    # would take for a figure drawn.
    try:
        atomic_write(path, lambda handle: fig.savefig(handle, format="png", dpi=110))
    finally:
        plt.close(fig)
    return path


def _reaching_end(ax: plt.Axes, metrics: dict[str, Any]) -> None:
    end = metrics["mran"].get("reaching_end_iteration")
    if end is not None:
        ax.axvline(end, color="grey", linestyle="--", linewidth=1)
        ax.text(end, ax.get_ylim()[1], " pointing data", va="top", fontsize=8, color="grey")


def neurons(metrics: dict[str, Any], path: Path) -> Path:
    fig, ax = _figure((6, 3.5))
    ax.plot(range(1, len(metrics["mran"]["neurons"]) + 1), metrics["mran"]["neurons"], color="black")
    ax.set(xlabel="training iteration", ylabel="MRAN neurons", title="Neurons (cf. paper Fig. 7)")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # a network has whole neurons
    _reaching_end(ax, metrics)
    return _save(fig, path)


def error(metrics: dict[str, Any], path: Path) -> Path:
    fig, ax = _figure((6, 3.5))
    ax.plot(range(1, len(metrics["mran"]["erms"]) + 1), metrics["mran"]["erms"], color="black")
    ax.set(xlabel="training iteration", ylabel="windowed RMS error (normalised)",
           title="Output error (cf. paper Fig. 8)")
    _reaching_end(ax, metrics)
    return _save(fig, path)


def excitation(metrics: dict[str, Any], path: Path, psi: float = 0.1) -> Path:
    fig, ax = _figure((8.5, 3.5), right=0.83)
    records = metrics["excitation"]
    for stage, colour in STAGE_COLOURS.items():
        points = [(r["stimulus"], r["G"]) for r in records if r["stage"] == stage]
        if points:
            xs, ys = zip(*points)
            ax.scatter(xs, ys, s=6, color=colour, label=stage)
    sat = [(r["stimulus"], r["G"]) for r in records if r["saturated"]]
    if sat:
        xs, ys = zip(*sat)
        ax.scatter(xs, ys, s=40, facecolors="none", edgecolors="black", label="saturated")
    ax.axhline(psi, color="grey", linestyle=":", linewidth=1)
    ax.set(xlabel="stimulus", ylabel="global excitation G", title="Excitation (cf. paper Fig. 9)", ylim=(-0.02, 1.05))
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    return _save(fig, path)


def _pick_episode(metrics: dict[str, Any]) -> dict[str, Any] | None:
    """The first episode that went through all three kinds of move, as the paper's Fig. 10."""
    episodes = metrics.get("trajectories", [])
    for episode in episodes:
        kinds = {m["kind"] for m in episode["moves"]}
        if {"mran", "q", "random"} <= kinds:
            return episode
    return episodes[0] if episodes else None


def trajectory(metrics: dict[str, Any], path: Path) -> Path:
    fig, ax = _figure((8.5, 5), right=0.8)
    episode = _pick_episode(metrics)
    if episode is None:
        ax.text(0.5, 0.5, "no pointing episode recorded", ha="center", transform=ax.transAxes)
        return _save(fig, path)
    moves = [m for m in episode["moves"] if m["hand_px"] is not None]
    previous = episode.get("start_px")
    points = [p for p in [previous, episode.get("target_px")] if p is not None]
    if previous is not None:
        ax.scatter(previous[0], previous[1], s=30, color="black", zorder=3, label="hand at the start")
    for number, move in enumerate(moves):
        here = move["hand_px"]
        points.append(here)
        if previous is not None:
            width = 2.2 if move["kind"] == "mran" else 1.0
            # A bare arrow, not an annotation: an empty text per move is measured at every draw.
            ax.add_patch(FancyArrowPatch(previous, here, arrowstyle="->", color=MOVE_COLOURS[move["kind"]],
                                         lw=width, mutation_scale=10, shrinkA=0, shrinkB=0))
        if number == len(moves) - 1:
            ax.annotate("pointing", here, textcoords="offset points", xytext=(6, -12), fontsize=8)
        previous = here
    if moves:  # every move's point in one collection: one per point was most of the figure's time
        ax.scatter([m["hand_px"][0] for m in moves], [m["hand_px"][1] for m in moves], s=10,
                   color=[MOVE_COLOURS[m["kind"]] for m in moves])
    if episode.get("target_px"):
        ax.scatter(episode["target_px"][0], episode["target_px"][1], marker="*", s=200, color="magenta",
                   label="object")
    labels = {"mran": "1: MRAN gesture", "q": "2: Q moves (T low)", "random": "3: random moves (T = 100)"}
    drawn = {move["kind"] for move in moves}
    for kind, colour in MOVE_COLOURS.items():
        if kind in drawn:  # the legend names only the kinds of move this episode made
            ax.plot([], [], color=colour, label=labels[kind])
    xs, ys = zip(*points)
    pad = 30
    # Equal scales on a square window around the episode; image rows grow downwards.
    cx, cy = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
    half = max(max(xs) - min(xs), max(ys) - min(ys)) / 2 + pad
    ax.set_xlim(cx - half, cx + half)
    ax.set_ylim(cy + half, cy - half)
    ax.set_aspect("equal", adjustable="box")
    ax.set(xlabel="x (px)", ylabel="y (px)",
           title=f"Episode {episode['episode'] + 1}: hand trajectory (cf. paper Fig. 10)")
    # Beside the axes, not at matplotlib's "best" place: finding it measures every arrow's
    # text against every spot, half of what the whole figure cost.
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    return _save(fig, path)


def attempts(metrics: dict[str, Any], path: Path) -> Path:
    fig, ax = _figure((6, 3.5))
    values = metrics["pointing"]["attempts_per_episode"]
    ax.bar(range(1, len(values) + 1), values, color="tab:orange")
    ax.set(xlabel="episode", ylabel="attempts until the demonstrator reacted", title="Attempts per episode")
    return _save(fig, path)


def success(metrics: dict[str, Any], path: Path) -> Path:
    fig, ax = _figure((6, 3.5))
    wins = metrics["pointing"]["episode_success"]
    # Success of the first gesture: the MRAN alone pointed and the demonstrator reacted at once.
    first = [a == 1 for a in metrics["pointing"]["attempts_per_episode"]]
    running = [sum(first[: i + 1]) / (i + 1) for i in range(len(first))]
    ax.step(range(1, len(wins) + 1), [int(w) for w in wins], where="mid", label="episode captured", alpha=0.5)
    ax.plot(range(1, len(running) + 1), running, color="black", label="first gesture pointed (running mean)")
    ax.set(xlabel="episode", ylabel="rate", ylim=(-0.05, 1.05), title="Pointing success over episodes")
    ax.legend(fontsize=7)
    return _save(fig, path)


FIGURES = (
    (neurons, "fig7_neurons.png"),
    (error, "fig8_error.png"),
    (excitation, "fig9_excitation.png"),
    (trajectory, "fig10_trajectory.png"),
    (attempts, "attempts_per_episode.png"),
    (success, "pointing_success.png"),
)


def draw_all(metrics: dict[str, Any], directory: Path) -> list[Path]:
    """Every figure of a run into `directory` (each PNG written whole, atomically)."""
    directory.mkdir(parents=True, exist_ok=True)
    return [draw(metrics, directory / name) for draw, name in FIGURES]


def missing(directory: Path) -> list[str]:
    """The figures `directory` does not hold yet (a run stopped while they were drawn)."""
    return [name for _, name in FIGURES if not (directory / name).is_file()]
