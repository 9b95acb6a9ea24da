"""Short runs of the whole experiment for the end-to-end tests."""

from __future__ import annotations

import contextlib
import io
import json
import os
import socket
import subprocess
import sys
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any


def short_run(episodes: int = 2) -> str:
    return f"""\
[learner]
episodes = {episodes}
checkpoint_every = 40
[evaluation]
reach_targets = 8
point_targets = 8
"""


SHORT_RUN = short_run()


def checkpoint_meta(arrays: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint's JSON document from its arrays: UTF-8 bytes, or the numpy text of older builds."""
    meta = arrays["meta"]
    return json.loads(meta.tobytes() if meta.dtype.kind == "u" else str(meta))


def short_config(directory: Path, extra: str = "", *, figures: bool = False, episodes: int = 2) -> Path:
    """The short run's config; its figures only when asked (see quick_run), `extra` more tables."""
    path = directory / "short.toml"
    path.write_text(short_run(episodes) + f"[record]\nfigures = {str(figures).lower()}\n" + extra)
    return path


def pointing(*args: str, env: dict[str, str] | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pointing.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})})


def command(*args: str) -> subprocess.CompletedProcess:
    """`pointing ARGS` run in this process, answered as `pointing()` answers: for the tests of
    what a command does rather than of its process (exit by signal, a second process, a kill),
    without a process's start-up (about half a second of imports each). The command's own
    output is captured; the log lines of its loggers go to pytest's capture, not to `stderr`."""
    from pointing.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse's refusal of a flag
            code = exc.code if isinstance(exc.code, int) else 2
    return subprocess.CompletedProcess(["pointing", *args], code, out.getvalue(), err.getvalue())


STAGE_ORDER = ("a_babbling", "b_reach_in_range", "c_attempt", "d_random", "e_interaction")


class Notifications:
    """The supervisor's end of sd_notify (`pointing.notify`): an abstract Unix socket the runs
    started with its `env` tell their checkpoints to. Waiting on it is waiting for the event."""

    def __init__(self) -> None:
        name = f"pointing-test-{os.getpid()}-{uuid.uuid4().hex}"
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
        self.sock.bind("\0" + name)
        self.env = {"NOTIFY_SOCKET": "@" + name}

    def wait_for(self, proc: subprocess.Popen, matches: Callable[[dict[str, str]], bool],
                 limit: float = 300.0) -> dict[str, str]:
        """The first message `matches` accepts. Raises AssertionError if `proc` ends first or,
        as a backstop against a hang, after `limit` seconds."""
        backstop = time.monotonic() + limit
        self.sock.settimeout(2.0)  # how often a process that died silently is noticed, no more
        while time.monotonic() < backstop:
            try:
                data = self.sock.recv(1 << 16)
            except TimeoutError:
                assert proc.poll() is None, "the process ended before the awaited checkpoint: " + _said(proc)
                continue
            fields = dict(line.split("=", 1) for line in data.decode().splitlines() if "=" in line)
            if matches(fields):
                return fields
        raise AssertionError("the awaited checkpoint never came")

    def close(self) -> None:
        self.sock.close()


def _said(proc: subprocess.Popen) -> str:
    stream = proc.stderr
    return stream.read() if stream is not None and proc.poll() is not None else ""


class Started(subprocess.Popen):
    """`pointing ARGS` in a process of its own, telling its checkpoints to `notifications`."""

    def __init__(self, args: tuple[str, ...], **popen: Any) -> None:
        self.notifications = Notifications()
        super().__init__([sys.executable, "-m", "pointing.cli", *args], text=True,
                         env={**os.environ, **self.notifications.env}, **popen)


def start(*args: str, stdout: Any = subprocess.DEVNULL, stderr: Any = subprocess.PIPE, **popen: Any) -> Started:
    return Started(args, stdout=stdout, stderr=stderr, **popen)


def wait_for_stage(run_dir: Path, stage: str, proc: Started, limit: float = 300.0) -> None:
    """Until the run in `run_dir` (of `proc`, a run or a sweep) has written a checkpoint in
    `stage` or a later one: learning under way there, a checkpoint behind it."""
    wanted = STAGE_ORDER.index(stage)

    def reached(fields: dict[str, str]) -> bool:
        return (Path(fields.get("X_POINTING_RUN", "")).resolve() == run_dir.resolve()
                and STAGE_ORDER.index(fields.get("X_POINTING_STAGE", STAGE_ORDER[0])) >= wanted)

    proc.notifications.wait_for(proc, reached, limit)


def metrics(run_dir: Path) -> dict:
    return json.loads((run_dir / "metrics.json").read_text())


def comparable(m: dict) -> dict:
    """metrics.json without what may honestly differ between two runs of one seed."""
    return {k: v for k, v in m.items() if k != "wall_time_s"}


# Twice the default rate limit and half the control rate: half the physics steps and a quarter
# of the control cycles of the defaults, which are most of a short run's time (and, on the
# emulated serial and CAN lines, where every control cycle crosses the protocol code, most of
# the suite's). The defaults' rate and period are the default-config runs'.
FAST_ARM = """\
[safety]
max_speed_deg_s = 180.0
control_period_s = 0.02
"""


# The quickest run that still crosses every stage: stage (a) cut at 100 stimuli (logged as
# unsaturated, as a stage that never saturates is), two episodes, a small evaluation. For
# emulated lines, where a stimulus costs about twenty of the sim's (every control step
# crosses the protocol code), and for tests of what runs runs (sweeps), not of what they learn.
# No figures unless asked: drawing them is about a second a run, a third of a quick run, and
# the runs that test them (test_run_end_to_end, the sweep's) ask for them.
def quick_run(episodes: int = 2, *, figures: bool = False, record: str = "", learner: str = "",
              evaluation: str = "reach_targets = 3\npoint_targets = 3\n") -> str:
    """The shortest run that crosses every stage, for the tests of how a run goes (signals,
    faults, resumes, recordings, backends), not of what it learns: the arm of `FAST_ARM`, and
    without departure 8's four refining passes of the reaching replay (EKF steps only, over half
    of a quick run's MRAN updates), which the default-config runs of the suite and
    tests/pointing/test_replay_growth.py exercise. A straight elbow trains to its stored value
    (departure 11's band end is the default-config runs' and test_replay_growth's): with the
    band end, seed 0's two episodes need no random moves and the quick run would not cross
    stage (d). `learner`, `evaluation` and `record` hold more keys of those tables."""
    return f"""{FAST_ARM}\
[learner]
episodes = {episodes}
max_stimuli_per_stage = 100
reach_refine_passes = 0
straight_elbow = "stored"
{learner}[evaluation]
{evaluation}[record]
figures = {str(figures).lower()}
{record}"""


QUICK_RUN = quick_run()
STAGES = {"a_babbling", "b_reach_in_range", "c_attempt", "d_random", "e_interaction"}


def quick_config(directory: Path, extra: str = "", episodes: int = 2, *, figures: bool = False,
                 record: str = "") -> Path:
    """The quick run's config; `record` holds more keys of its [record] table, `extra` more tables."""
    path = directory / "quick.toml"
    path.write_text(quick_run(episodes, figures=figures, record=record) + extra)
    return path


def open_backend_named(name: str, overrides: dict | None = None):
    """A backend opened exactly as `pointing run --backend NAME` opens it."""
    from hal.registry import open_robot
    from pointing.setup.config import load, robot_spec

    config = load(None, {"backend": name, **(overrides or {})})
    return open_robot(name, robot_spec(config), config.backend_options)


def assert_short_run_finishes(backend: str, directory: Path) -> dict:
    """`pointing run --backend BACKEND` of the quick run ends cleanly, every stage crossed."""
    done = command("run", "--backend", backend, "--config", str(quick_config(directory)),
                   "--out", str(directory / "run"))
    assert done.returncode == 0, done.stderr[-2000:]
    m = metrics(directory / "run")
    assert m["backend"] == backend and m["finished"] is True
    assert m["pointing"]["episodes"] == 2 and {s["name"] for s in m["stages"]} == STAGES
    assert m["evaluation"]["n_reach"] == 3 and m["evaluation"]["n_point"] == 3
    return m


def move_and_compare_with_the_sim(robot, goal_deg, atol_deg: float):
    """Move an emulated backend's arm over the wire; the sim arm must end there and the
    backend must report what the physics did. Returns the emulator for further checks."""
    import math

    import numpy as np

    emulator, world = robot.emulator, robot.world
    robot.arm.configure()
    robot.arm.activate()
    goal = np.radians(goal_deg)
    result = robot.arm.move_to(goal)
    truth, _ = world.arm.read()
    assert np.all(np.abs(truth - goal) <= robot.arm.safety.arrival_tolerance)
    assert np.allclose(result.state.positions, truth, atol=math.radians(atol_deg))
    assert robot.bridge.steps > 0
    return emulator


def run_to_the_end(*args: str, out: Path, sessions: int = 5) -> subprocess.CompletedProcess:
    """`pointing run ARGS --out OUT`, then on a device fault `run --resume OUT` (or, when the
    fault came before the run directory was made, the same run again), at most `sessions`
    times: what a lab does on a line that loses replies."""
    done = command("run", *args, "--out", str(out))
    for _ in range(sessions - 1):
        if done.returncode != 1:
            break
        started = (out / "config.toml").is_file()
        done = command("run", "--resume", str(out)) if started else command("run", *args, "--out", str(out))
    return done

