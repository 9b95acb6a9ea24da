"""Wall time of the default experiment (`pointing run`, sim backend) and where it goes.

A script, not a test:  .venv/bin/python benchmarks/bench_run.py [--episodes N] [--seed N]

The run is `pointing.run.runner.Runner(config, RunDirectory(tmp), evaluate=None).start()` on
the default config (`pointing.setup.config.load(None)`), in a temporary directory, exactly as
`pointing run` does it minus the progress bar, the evaluation and the figures. To see how
the time splits, these methods are wrapped with timers in this process only:

* rendering        sim_backend.render.TiledRenderer._render (every tile a frame renders)
* vision           pointing.perception.vision.Segmenter.detect
* MRAN fit         pointing.learner.sensorimotor.SensorimotorMap.partial_fit
* MRAN predict     pointing.learner.sensorimotor.SensorimotorMap.predict
* physics + safety hal.safety.SafeArm.move_to (its physics steps, SimWorld.step, shown
                   apart in the second table)
* checkpoints      pointing.run.runner.Runner._checkpoint (deactivate, snapshot, write, restore)
* backend open     pointing.run.runner.open_backend (PyBullet world, arm body, camera view)
* the rest         the run's wall time minus all of the above: the experiment's own
                   bookkeeping, the Q-learning, the event log, workspace box, metrics...

Every timer counts its own time only: a wrapped call made inside another wrapped call is
taken out of the outer one (a render inside a move would count as rendering), so the rows
add up to the total. The timers themselves cost about a microsecond a call; the number of
calls is shown so that can be judged.
"""

from __future__ import annotations

import argparse
import functools
import math
import platform
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pybullet
from bench_result import Result, Row, add_json_option, write
from rich.console import Console
from rich.table import Table

import pointing.run.runner
import sim_backend.render
import sim_backend.world
from hal.safety import SafeArm
from pointing.learner.sensorimotor import SensorimotorMap
from pointing.perception.vision import Segmenter
from pointing.run.directory import RunDirectory
from pointing.run.experiment import Experiment
from pointing.run.runner import Runner
from pointing.setup.config import load


@dataclass
class Bucket:
    seconds: float = 0.0
    calls: int = 0


@dataclass
class Profile:
    """Exclusive wall time per category; nested timed calls are charged to the inner one."""

    buckets: dict[str, Bucket] = field(default_factory=dict)
    _stack: list[list[float]] = field(default_factory=list)  # per open call: [start, nested]

    def timed(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        bucket = self.buckets.setdefault(name, Bucket())

        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            frame = [time.perf_counter(), 0.0]
            self._stack.append(frame)
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - frame[0]
                self._stack.pop()
                bucket.seconds += elapsed - frame[1]
                bucket.calls += 1
                if self._stack:
                    self._stack[-1][1] += elapsed

        return wrapper


# (category, owner, attribute): wrapped on the class / module, for this process only.
TARGETS: tuple[tuple[str, Any, str], ...] = (
    ("rendering", sim_backend.render.TiledRenderer, "_render"),
    ("vision", Segmenter, "detect"),
    ("MRAN fit", SensorimotorMap, "partial_fit"),
    ("MRAN predict", SensorimotorMap, "predict"),
    ("physics steps", sim_backend.world.SimWorld, "step"),
    ("safety layer", SafeArm, "move_to"),
    ("checkpoints", Runner, "_checkpoint"),
    ("backend open", pointing.run.runner, "open_backend"),
)


def install(profile: Profile) -> Callable[[], None]:
    originals = [(owner, attr, getattr(owner, attr)) for _, owner, attr in TARGETS]
    for name, owner, attr in TARGETS:
        setattr(owner, attr, profile.timed(name, getattr(owner, attr)))

    def uninstall() -> None:
        for owner, attr, original in originals:
            setattr(owner, attr, original)

    return uninstall


@dataclass
class RunFacts:
    wall_s: float
    ticks: int
    iterations: int
    episodes: int
    units: int
    sim_s: float
    finished: bool


def run_once(episodes: int | None, seed: int | None, profile: Profile) -> RunFacts:
    config = load(None, {"seed": seed, "learner": None if episodes is None else {"episodes": episodes}})
    seen: dict[str, Experiment] = {}

    def on_tick(experiment: Experiment) -> None:
        seen["experiment"] = experiment

    # The experiment may see the robot through the recording's wrapper, which has no ground
    # truth: the simulated time is read from the robot the runner opened.
    opened: list[Any] = []
    open_backend = pointing.run.runner.open_backend

    def kept(*args: Any, **kwargs: Any) -> Any:
        opened.append(open_backend(*args, **kwargs))
        return opened[-1]

    pointing.run.runner.open_backend = kept  # type: ignore[assignment]
    uninstall = install(profile)
    try:
        with tempfile.TemporaryDirectory(prefix="bench_run-") as tmp:
            runner = Runner(config, RunDirectory(Path(tmp) / "run"), on_tick=on_tick, evaluate=None)
            t0 = time.perf_counter()
            outcome = runner.start()
            wall = time.perf_counter() - t0
    finally:
        uninstall()
        pointing.run.runner.open_backend = open_backend
    experiment = seen["experiment"]
    state = experiment.state
    return RunFacts(
        wall_s=wall,
        ticks=state.tick,
        iterations=state.iteration,
        episodes=state.episode,
        units=experiment.learner.sensorimotor.n_units,
        sim_s=float(getattr(opened[0].truth, "time", math.nan)) if opened else math.nan,
        finished=bool(outcome.metrics.get("finished", state.finished)),
    )


def report(facts: RunFacts, profile: Profile, episodes_label: str) -> None:
    b = profile.buckets
    total = facts.wall_s
    rows: list[tuple[str, float, int]] = [
        ("rendering (TiledRenderer._render)", b["rendering"].seconds, b["rendering"].calls),
        ("vision (Segmenter.detect)", b["vision"].seconds, b["vision"].calls),
        ("MRAN partial_fit", b["MRAN fit"].seconds, b["MRAN fit"].calls),
        ("MRAN predict", b["MRAN predict"].seconds, b["MRAN predict"].calls),
        ("physics + safety (SafeArm.move_to - rendering)",
         b["safety layer"].seconds + b["physics steps"].seconds, b["safety layer"].calls),
        ("checkpoints (Runner._checkpoint)", b["checkpoints"].seconds, b["checkpoints"].calls),
        ("backend open (open_backend)", b["backend open"].seconds, b["backend open"].calls),
    ]
    measured = sum(s for _, s, _ in rows)
    rows.append(("the rest", total - measured, 0))

    console = Console(width=130)
    table = Table(title=f"`pointing run` on the sim backend, default config, {episodes_label}: "
                        f"{total:.1f} s wall")
    for column in ("part", "calls", "seconds", "ms / call", "share of total", "ratio to total"):
        table.add_column(column, justify="left" if column == "part" else "right")
    for name, seconds, calls in rows:
        table.add_row(name, str(calls) if calls else "-", f"{seconds:.2f}",
                      f"{1000 * seconds / calls:.3f}" if calls else "-",
                      f"{100 * seconds / total:.1f} %", f"{seconds / total:.3f}")
    table.add_row("total (Runner.start)", "-", f"{total:.2f}", "-", "100.0 %", "1.000", style="bold")
    console.print(table)

    move = b["safety layer"].seconds + b["physics steps"].seconds
    inside = Table(title="inside physics + safety")
    for column in ("part", "calls", "seconds", "ms / call", "share of the row", "ratio to total"):
        inside.add_column(column, justify="left" if column == "part" else "right")
    for name, key in (("physics steps (SimWorld.step)", "physics steps"),
                      ("safety layer, arm I/O (rest of move_to)", "safety layer")):
        s, n = b[key].seconds, b[key].calls
        inside.add_row(name, str(n), f"{s:.2f}", f"{1000 * s / n:.3f}" if n else "-",
                       f"{100 * s / move:.1f} %" if move else "-", f"{s / total:.3f}")
    console.print(inside)

    facts_table = Table(title="the run")
    for column in ("ticks", "MRAN iterations", "episodes", "MRAN units", "moves", "frames",
                   "sim s", "sim / wall", "finished"):
        facts_table.add_column(column, justify="right")
    facts_table.add_row(str(facts.ticks), str(facts.iterations), str(facts.episodes), str(facts.units),
                        str(b["safety layer"].calls), str(b["rendering"].calls), f"{facts.sim_s:.0f}",
                        f"{facts.sim_s / total:.1f}x", str(facts.finished))
    console.print(facts_table)
    console.print(f"pybullet API {pybullet.getAPIVersion()}, numpy {np.__version__}, "
                  f"Python {platform.python_version()}, {platform.machine()}")


def result(facts: RunFacts, profile: Profile, episodes_label: str) -> Result:
    seconds = {name: bucket.seconds for name, bucket in profile.buckets.items()}
    total = facts.wall_s
    run = f"the default run ({episodes_label}, no evaluation)"
    return Result("bench_run", (
        Row(f"{run}: wall vs simulated time", f"simulated {facts.sim_s:.0f} s", f"wall {total:.1f} s",
            total / facts.sim_s),
        *(Row(f"{run}: share of the wall time in {name}", f"the run {total:.1f} s", f"{name} {seconds[name]:.1f} s",
              seconds[name] / total) for name in ("rendering", "checkpoints")),
    ), {"wall_s": total, "sim_s": facts.sim_s, "ticks": facts.ticks, "mran_units": facts.units,
        **{f"{name} s": s for name, s in seconds.items()},
        **{f"{name} calls": bucket.calls for name, bucket in profile.buckets.items()}})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=None,
                        help="pointing episodes (default: the config's default)")
    parser.add_argument("--seed", type=int, default=None, help="the run's seed (default: the config's)")
    add_json_option(parser)
    args = parser.parse_args()
    if args.episodes is not None and args.episodes < 1:
        parser.error("--episodes must be at least 1")
    profile = Profile()
    facts = run_once(args.episodes, args.seed, profile)
    default = load(None).learner.episodes
    label = f"{facts.episodes} episodes" + (" (the default)" if args.episodes in (None, default) else "")
    report(facts, profile, label)
    write(args.json, result(facts, profile, label))


if __name__ == "__main__":
    main()
