"""`pointing run`: open the backend, run the experiment tick by tick, checkpoint, resume.

Checkpoints are taken with the arm at rest and deactivated, and the world (on backends
that can) is set back to the snapshot just written, so that a run resumed from any
checkpoint continues exactly as the uninterrupted run does.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hal.config_schema import ConfigError
from hal.errors import HalError
from hal.lifecycle import LifecycleState
from hal.registry import Robot, open_robot
from pointing.learner.sensorimotor import SensorimotorMap
from pointing.perception.percept import Eyes
from pointing.perception.vision import Segmenter
from pointing.run import checkpoint as ckpt
from pointing.run import metrics
from pointing.run.directory import RunDirectory
from pointing.run.experiment import Experiment, Learner
from pointing.run.state import RunState
from pointing.setup.build_learner import build_learner, learner_params, learner_rng
from pointing.setup.build_vision import vision_params
from pointing.setup.calibrated import CalibrationUse
from pointing.setup.camera_model import eye_px, workspace_box_px
from pointing.setup.config import Config, config_hash, robot_spec


class Stopped(Exception):
    """SIGINT or SIGTERM arrived; the arm holds and a checkpoint was written at the tick boundary."""

    def __init__(self, signum: int, tick: int, directory: Path) -> None:
        self.signum, self.tick, self.directory = signum, tick, directory
        name = signal.Signals(signum).name
        super().__init__(f"stopped by {name} at tick {tick}; the arm holds where it was and a checkpoint "
                         f"is written; continue with: pointing run --resume {directory}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum  # 130 for SIGINT, 143 for SIGTERM, as shells report them


@contextmanager
def _signals_noted() -> Iterator[list[int]]:
    """SIGINT and SIGTERM only note themselves while the loop runs; the loop stops at the next
    tick boundary, where the state is whole, instead of wherever the signal fell."""
    noted: list[int] = []
    previous = {s: signal.signal(s, lambda signum, _frame: noted.append(signum))
                for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield noted
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@dataclass
class RunOutcome:
    directory: RunDirectory
    metrics: dict[str, Any]
    already_finished: bool = False


def open_backend(config: Config) -> Robot:
    return open_robot(config.backend, robot_spec(config), config.backend_options)


def start_devices(robot: Robot) -> None:
    robot.arm.configure()
    robot.camera.configure()
    robot.arm.activate()


class Runner:
    def __init__(
        self,
        config: Config,
        directory: RunDirectory,
        *,
        calibration: CalibrationUse | None = None,
        on_tick: Callable[[Experiment], None] | None = None,
        evaluate: Callable[[Config, Learner], dict[str, Any]] | None = None,
    ) -> None:
        self.config = config
        self.directory = directory
        self.hash = config_hash(config)
        self.calibration = calibration
        self.on_tick = on_tick
        self.evaluate = evaluate
        self.wall_before = 0.0

    # --- entry points ------------------------------------------------------------------
    def start(self) -> RunOutcome:
        # Open the backend first: a backend that cannot start leaves no half-made run behind.
        robot = self._open()
        try:
            learner = build_learner(self.config, workspace_box_px(self.config, robot))
            robot.arm.configure()
            robot.camera.configure()
            self.directory.create(self.config, None if self.calibration is None else self.calibration.source)
        except BaseException:
            robot.close()
            raise
        self.directory.open_events()
        return self._run(learner, RunState(), learner_rng(self.config.seed), world_snapshot=None, robot=robot)

    def resume(self) -> RunOutcome:
        self.directory.acquire("--resume")
        try:
            done = self.directory.finished_metrics()
            if done is not None and done.get("finished"):
                self.directory.release()
                return RunOutcome(self.directory, done, already_finished=True)
            loaded = ckpt.read(self.directory.checkpoint, self.hash)
        except BaseException:
            self.directory.release()
            raise
        learner, state, rng = self._restore(loaded)
        self.wall_before = loaded.document.wall_time_s
        self.directory.open_events(truncate_to=loaded.document.events_offset)
        self._event(state, "resumed", {"tick": state.tick})
        return self._run(learner, state, rng, world_snapshot=loaded.document.world)

    # --- the loop ----------------------------------------------------------------------
    def _run(self, learner: Learner, state: RunState, rng: np.random.Generator,
             world_snapshot: dict[str, Any] | None, robot: Robot | None = None) -> RunOutcome:
        started = time.monotonic()
        robot = robot or self._open()
        try:
            if robot.arm.state is LifecycleState.UNCONFIGURED:
                robot.arm.configure()
                robot.camera.configure()
            if world_snapshot is not None and robot.resumable is not None:
                robot.resumable.restore(world_snapshot)
            robot.arm.activate()
            eyes = Eyes(robot.camera, Segmenter(vision_params(self.config)), self.config.camera.max_frame_age_s)
            params = learner_params(self.config, eye_px(self.config, robot))
            self._event(state, "camera_model", {"input_box_px": list(learner.sensorimotor.inputs.box),
                                                "eye_px": None if params.eye_px is None else list(params.eye_px)})
            experiment = Experiment(robot, eyes, learner, params, state, rng,
                                    log=lambda kind, data: self._event(state, kind, data))
            if state.tick == 0:
                self._checkpoint(robot, experiment, started)
            with _signals_noted() as signals:
                while not experiment.done:
                    if signals:
                        self._stop(robot, experiment, started, signals[0])
                    try:
                        due = experiment.tick()
                    except HalError as exc:
                        self._fault(robot, experiment, started, exc)
                        raise
                    if self.on_tick is not None:
                        self.on_tick(experiment)
                    if due:
                        self._checkpoint(robot, experiment, started)
        except BaseException:
            self.directory.close()
            raise
        finally:
            robot.close()
        evaluation = self.evaluate(self.config, learner) if self.evaluate is not None else None
        result = self._metrics(state, started, evaluation)
        self.directory.write_metrics(result)
        self.directory.close()
        return RunOutcome(self.directory, result)

    def _open(self) -> Robot:
        """The backend, refused when the calibration was made with other devices."""
        robot = open_backend(self.config)
        if self.calibration is not None:
            try:
                self.calibration.check_devices(robot.identity())
            except BaseException:
                robot.close()
                raise
        return robot

    def _fault(self, robot: Robot, experiment: Experiment, started: float, exc: HalError) -> None:
        """A device failed: stop the arm, keep what was learned, say why."""
        try:
            robot.arm.estop()
        except HalError:
            pass
        self._event(experiment.state, "fault", {"device": exc.device, "message": exc.message})
        self._write_checkpoint(robot, experiment, started, snapshot=None)

    def _stop(self, robot: Robot, experiment: Experiment, started: float, signum: int) -> None:
        """Hold the arm where it is, checkpoint as at any tick boundary, and end the run."""
        stopped = Stopped(signum, experiment.state.tick, self.directory.path)
        self._event(experiment.state, "stopped", {"signal": signal.Signals(signum).name})
        self._checkpoint(robot, experiment, started)
        robot.arm.deactivate()
        raise stopped

    def _checkpoint(self, robot: Robot, experiment: Experiment, started: float) -> None:
        robot.arm.deactivate()
        snapshot = robot.resumable.snapshot() if robot.resumable is not None else None
        self._write_checkpoint(robot, experiment, started, snapshot)
        if snapshot is not None:
            robot.resumable.restore(snapshot)  # both runs continue from exactly this state
        robot.arm.activate()

    def _write_checkpoint(self, robot: Robot, experiment: Experiment, started: float,
                          snapshot: dict[str, Any] | None) -> None:
        learner = experiment.learner
        document = ckpt.CheckpointDocument(
            config_hash=self.hash,
            build=ckpt.this_build(),
            state=experiment.state,
            habituation=learner.habituation.state_dict(),
            policy=learner.policy.state_dict(),
            rng=experiment.rng.bit_generator.state,
            world=snapshot,
            events_offset=self.directory.events_offset(),
            wall_time_s=self.wall_before + time.monotonic() - started,
        )
        ckpt.write(self.directory.checkpoint, document, learner.sensorimotor.to_arrays())

    def _restore(self, loaded: ckpt.Checkpoint) -> tuple[Learner, RunState, np.random.Generator]:
        """The learner, the run state and the generator of a checkpoint that `ckpt.read`
        validated; what only this config can judge (G0, the Q table's states) is judged here."""
        source = str(self.directory.checkpoint)
        document = loaded.document
        try:
            sensorimotor = SensorimotorMap.from_file(loaded.map)
            learner = build_learner(self.config, sensorimotor.inputs.box)
            learner.sensorimotor = sensorimotor
            learner.habituation.load_state_dict(loaded.meta["habituation"], source, "meta.habituation")
            learner.policy.load_state_dict(loaded.meta["policy"], source, "meta.policy")
            rng = learner_rng(self.config.seed)
            rng.bit_generator.state = document.rng.model_dump()
        except ConfigError as exc:
            raise ckpt.refused(exc, loaded.build) from None
        except (TypeError, ValueError) as exc:
            raise ckpt.refused(ConfigError(source, "", str(exc)), loaded.build) from None
        return learner, document.state, rng

    def _event(self, state: RunState, kind: str, data: dict[str, Any]) -> None:
        self.directory.event({"tick": state.tick, "stage": state.stage, "kind": kind, **data})

    def _metrics(self, state: RunState, started: float, evaluation: dict[str, Any] | None) -> dict[str, Any]:
        return metrics.build(
            state,
            backend=self.config.backend,
            seed=self.config.seed,
            wall_time_s=self.wall_before + time.monotonic() - started,
            config_hash=self.hash,
            calibration_hash=None if self.calibration is None else self.calibration.sha256,
            evaluation=evaluation,
        )


def default_out(config: Config) -> Path:
    return Path("runs") / f"{config.backend}-seed{config.seed}-{time.strftime('%Y%m%d-%H%M%S')}"
