"""What one simulated move and one camera frame cost in wall time, at two camera sizes.

A script, not a test:  .venv/bin/python benchmarks/bench_sim.py [--moves N] [--seed N]

Every move is SafeArm.move_to over 20-40 deg per joint, ramped by the safety layer at its
rate limit and control period, so a move is a few hundred physics steps of simulated time.
All numbers are medians over the same random moves, measured in one process.

The frames table renders the same random scenes (arm anywhere, object in reach) each way:
in one piece (one TinyRenderer call, as before the tiles), whole (80 x 60 px tiles: what
`read()` and recorded frames get), coloured (only the tiles under the balls: what a look
gets) and unchanged (the same scene asked again: not rendered).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import bench_result
import numpy as np
import pybullet
from bench_result import Row, add_json_option, write
from rich.console import Console
from rich.table import Table

from hal.geometry import forward
from hal.registry import Robot, RobotSpec
from pointing.setup.config import load, robot_spec
from sim_backend.backend import Options, open_robot
from sim_backend.render import TiledRenderer
from sim_backend.world import SimWorld

SIZES = ((320, 240), (640, 480))
MOVE_DEG = (20.0, 40.0)
MARGIN_DEG = 2.0
WARM_UP = 20  # moves and frames before timing: first calls pay for allocations and caches


@dataclass(frozen=True)
class Result:
    size: tuple[int, int]
    move_ms: float
    frame_ms: float
    move_frame_ms: float
    sim_s_per_move: float


@dataclass(frozen=True)
class FrameCosts:
    size: tuple[int, int]
    one_piece_ms: float
    whole_ms: float
    coloured_ms: float
    unchanged_ms: float


def goals(spec: RobotSpec, start: np.ndarray, n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """A chain of goals, each 20-40 deg away from the last on every joint, inside the limits."""
    low = np.array([lim.lower for lim in spec.arm.limits]) + math.radians(MARGIN_DEG)
    high = np.array([lim.upper for lim in spec.arm.limits]) - math.radians(MARGIN_DEG)
    out: list[np.ndarray] = []
    here = np.asarray(start, dtype=float)
    while len(out) < n:
        step = np.radians(rng.uniform(*MOVE_DEG, 2)) * rng.choice([-1.0, 1.0], 2)
        goal = here + step
        if np.all((goal >= low) & (goal <= high)):
            out.append(goal)
            here = goal
    return out


def median_ms(action: Callable[[], object], n: int) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        action()
        times.append(time.perf_counter() - t0)
    return 1000 * statistics.median(times)


def opened(width: int, height: int, seed: int) -> tuple[Robot, RobotSpec]:
    """The sim robot, its arm and camera active, and the spec its world was built from."""
    cfg = load(None, {"camera": {"width_px": width, "height_px": height}, "seed": seed})
    options = cfg.backend_options
    if not isinstance(options, Options):
        raise TypeError(f"the benchmark needs the sim backend's options, the config's backend is {cfg.backend!r}")
    spec = robot_spec(cfg)
    robot = open_robot(spec, options)
    for device in (robot.arm, robot.camera):
        device.configure()
        device.activate()
    return robot, spec


def measure(width: int, height: int, moves: int, seed: int) -> Result:
    robot, spec = opened(width, height, seed)
    with robot:
        clock = robot.arm.clock  # the backend's own clock: simulated time
        rng = np.random.default_rng(seed)
        plan = iter(goals(spec, robot.arm.read().positions, 3 * moves + WARM_UP, rng))
        for _ in range(WARM_UP):
            robot.arm.move_to(next(plan))
            robot.camera.read()

        sim0 = clock.now()
        move_ms = median_ms(lambda: robot.arm.move_to(next(plan)), moves)
        sim_per_move = (clock.now() - sim0) / moves
        # Each read after a move: a read of an unchanged scene is not rendered (frames table).
        frames = []
        for _ in range(moves):
            robot.arm.move_to(next(plan))
            frames.append(median_ms(robot.camera.read, 1))
        frame_ms = statistics.median(frames)

        def move_and_frame() -> None:
            robot.arm.move_to(next(plan))
            robot.camera.read()

        both_ms = median_ms(move_and_frame, moves)
    return Result((width, height), move_ms, frame_ms, both_ms, sim_per_move)


def frame_costs(width: int, height: int, scenes: int, seed: int) -> FrameCosts:
    """Median ms per frame of each kind, over the same random scenes."""
    robot, spec = opened(width, height, seed)
    with robot:
        world: SimWorld = robot.world
        one_piece = TiledRenderer(world.client, world.view, tile_px=(width, height))
        rng = np.random.default_rng(seed)
        low = np.array([lim.lower for lim in spec.arm.limits])
        high = np.array([lim.upper for lim in spec.arm.limits])
        times: dict[str, list[float]] = {k: [] for k in ("one", "whole", "coloured", "unchanged")}

        def timed(kind: str, action: Callable[[], object]) -> None:
            t0 = time.perf_counter()
            action()
            times[kind].append(time.perf_counter() - t0)

        for k in range(scenes + WARM_UP):
            world.arm.reset(rng.uniform(low, high))
            world.place_object(forward(spec.arm, rng.uniform(low, high)))
            if k < WARM_UP:
                world.render()
                continue
            # A new scene each time, so neither of the first two is served from the last image.
            timed("coloured", world.render_coloured)
            timed("whole", world.render)
            timed("unchanged", world.render)
            timed("one", one_piece.whole)
    ms = {k: 1000 * statistics.median(v) for k, v in times.items()}
    return FrameCosts((width, height), ms["one"], ms["whole"], ms["coloured"], ms["unchanged"])


def report_frames(costs: list[FrameCosts], scenes: int) -> None:
    console = Console(width=120)
    table = Table(title=f"sim camera: wall ms per frame, median of {scenes} random scenes")
    for column in ("camera", "one piece", "whole (tiles)", "coloured", "unchanged", "one piece / coloured",
                   "whole / one piece"):
        table.add_column(column, justify="right")
    for c in costs:
        table.add_row(f"{c.size[0]}x{c.size[1]}", f"{c.one_piece_ms:.2f}", f"{c.whole_ms:.2f}",
                      f"{c.coloured_ms:.2f}", f"{c.unchanged_ms:.2f}", f"{c.one_piece_ms / c.coloured_ms:.1f}x",
                      f"{c.whole_ms / c.one_piece_ms:.2f}")
    console.print(table)


def report(results: list[Result], moves: int) -> None:
    console = Console(width=120)
    table = Table(title=f"sim backend: wall ms per operation, median of {moves}")
    for column in ("camera", "move only", "frame only", "move + frame", "move+frame / frame",
                   "sim s per move", "sim / wall (move)"):
        table.add_column(column, justify="right")
    for r in results:
        table.add_row(
            f"{r.size[0]}x{r.size[1]}",
            f"{r.move_ms:.2f}",
            f"{r.frame_ms:.2f}",
            f"{r.move_frame_ms:.2f}",
            f"{r.move_frame_ms / r.frame_ms:.2f}",
            f"{r.sim_s_per_move:.3f}",
            f"{1000 * r.sim_s_per_move / r.move_ms:.0f}x",
        )
    console.print(table)
    small, large = results
    ratios = Table(title=f"{large.size[0]}x{large.size[1]} over {small.size[0]}x{small.size[1]}")
    for column in ("move only", "frame only", "move + frame"):
        ratios.add_column(column, justify="right")
    ratios.add_row(*(f"{getattr(large, f) / getattr(small, f):.2f}"
                     for f in ("move_ms", "frame_ms", "move_frame_ms")))
    console.print(ratios)
    console.print(f"pybullet API {pybullet.getAPIVersion()}, numpy {np.__version__}")


def result(results: list[Result], moves: int) -> bench_result.Result:
    small, large = results
    size = {r: f"{r.size[0]}x{r.size[1]}" for r in results}
    return bench_result.Result("bench_sim", (
        Row(f"one move + frame, {size[large]} vs {size[small]}, median ms of {moves}",
            f"{size[small]} {small.move_frame_ms:.1f} ms", f"{size[large]} {large.move_frame_ms:.1f} ms",
            large.move_frame_ms / small.move_frame_ms),
        Row(f"one move, wall vs simulated time, median of {moves}", f"simulated {1000 * small.sim_s_per_move:.0f} ms",
            f"wall {small.move_ms:.1f} ms", small.move_ms / (1000 * small.sim_s_per_move)),
    ), {f"{size[r]} {what} ms": getattr(r, f"{what}_ms") for r in results for what in ("move", "frame", "move_frame")})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=200, help="random moves per measurement")
    parser.add_argument("--scenes", type=int, default=100, help="random scenes per frame measurement")
    parser.add_argument("--seed", type=int, default=0)
    add_json_option(parser)
    args = parser.parse_args()
    results = [measure(w, h, args.moves, args.seed) for w, h in SIZES]
    report(results, args.moves)
    report_frames([frame_costs(w, h, args.scenes, args.seed) for w, h in SIZES], args.scenes)
    write(args.json, result(results, args.moves))


if __name__ == "__main__":
    main()
