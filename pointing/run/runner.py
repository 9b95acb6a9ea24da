"""`pointing run`: open the backend, run the experiment tick by tick, checkpoint, resume.

The run's own checkpoints (at stage boundaries and every `checkpoint_every` ticks) are
taken with the arm at rest and deactivated, and the world (on backends that can) is set
back to the snapshot just written, so that a run resumed from any of them continues
exactly as the uninterrupted run does.

A signal or a device fault stops the run at a tick that the uninterrupted run does not
checkpoint, so nothing may be done there that the uninterrupted run does not do. Before
every tick the runner keeps a `TickStart`: the few run-state fields a tick changes before
its last I/O, the generator's state, the arm's motion state and the world's snapshot (a
few numbers). A signal (noted, acted on at the next tick boundary) or a fault (in the
middle of a tick) writes the checkpoint from it, without deactivating the arm first; the
fault also drops what the unfinished tick logged. A resume puts the world back (the sim
restores the snapshot; where there is none, the demonstrator makes the placement in force
again), activates the arm and puts its motion state back when the arm stands where that
state holds it, and then repeats the tick.
"""

from __future__ import annotations

import dataclasses
import logging
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hal.config_schema import ConfigError
from hal.demonstrator import Demonstrator, interrupt_person
from hal.errors import HalError
from hal.files import atomic_write_bytes
from hal.lifecycle import LifecycleState
from hal.registry import Robot, open_robot
from hal.safety import Motion, SafeArm
from hal.truth import FaultDrills
from pointing.learner.parts import Learner
from pointing.learner.sensorimotor import SensorimotorMap
from pointing.notify import notify
from pointing.perception.percept import Eyes
from pointing.perception.vision import Segmenter
from pointing.run import checkpoint as ckpt
from pointing.run import metrics
from pointing.run.directory import RunDirectory
from pointing.run.experiment import TICK_START_FIELDS, Experiment, World
from pointing.run.state import RunState
from pointing.run.trace import LearnerTrace
from pointing.run.view import ViewFile
from pointing.run.write_behind import WriteBehind
from pointing.setup.build_learner import build_learner, learner_params, learner_rng
from pointing.setup.build_vision import vision_params
from pointing.setup.calibrated import CalibrationUse
from pointing.setup.camera_model import eye_px, workspace_box_px
from pointing.setup.config import Config, accepted_hashes, config_hash, evaluation_method, has_person, robot_spec

if TYPE_CHECKING:
    from pointing.record.session import SessionRecorder


log = logging.getLogger("pointing.run")
VIEW = "view.jpg"  # the camera's latest frame, kept in the run directory while a person demonstrates


class Stopped(Exception):
    """SIGINT or SIGTERM arrived; the arm holds and a checkpoint was written at the tick boundary."""

    def __init__(self, signum: int, tick: int, directory: Path) -> None:
        self.signum, self.tick, self.directory = signum, tick, directory
        name = signal.Signals(signum).name
        super().__init__(f"stopped by {name} at tick {tick}; the arm holds where it was and a checkpoint "
                         f"is written; continue with: pointing run --resume {directory}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum  # 130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP, as shells report them


class _Interrupted(BaseException):
    """A signal that came while a tick waited for the person at the keyboard (not an Exception,
    so that nothing between the prompt and the loop takes it for an error of its own)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


@contextmanager
def _signals_noted() -> Iterator[list[int]]:
    """SIGINT, SIGTERM and SIGHUP only note themselves while a session runs; the loop stops at the next
    tick boundary, where the state is whole, instead of wherever the signal fell. A tick that
    waits for the person's input is interrupted instead (they pressed Ctrl-C at the prompt),
    and the run stops as the tick began."""
    noted: list[int] = []

    def note(signum: int, _frame: object) -> None:
        noted.append(signum)
        interrupt_person(_Interrupted(signum))

    previous = {s: signal.signal(s, note) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        yield noted
    finally:
        interrupt_person(None)  # the loop has stopped for it, or is over
        for s, handler in previous.items():
            signal.signal(s, handler)


@dataclass(frozen=True)
class TickStart:
    """The run as a tick found it (ours): what a checkpoint written when a signal or a
    device fault stops the run holds. `counters` are those no tick changes before its last
    I/O; if one has changed by the time of a fault, the tick broke that rule."""

    counters: tuple[int, ...]
    fields: dict[str, Any]  # experiment.TICK_START_FIELDS, as they were
    rng: dict[str, Any]
    world: dict[str, Any] | None  # the backend's snapshot; None where it has none
    motion: Motion | None
    events_at: int  # where the event log stood

    @staticmethod
    def counters_of(state: RunState) -> tuple[int, ...]:
        return (state.tick, state.iteration, state.stimulus, state.episode, state.attempts, state.capture_tries,
                len(state.excitation), len(state.reach_memory))

    def state(self, live: RunState) -> RunState | None:
        """The run state as the tick found it; None if the tick has learned already."""
        if self.counters_of(live) != self.counters:
            return None
        return dataclasses.replace(live, **self.fields)


def _copied(value: Any) -> Any:
    return list(value) if isinstance(value, list) else value


def _added(a: dict[str, dict[str, int]], b: dict[str, dict[str, int]]) -> dict[str, dict[str, int]]:
    """Line counters of two sessions together, line by line and counter by counter."""
    total = {line: dict(counts) for line, counts in a.items()}
    for line, counts in b.items():
        mine = total.setdefault(line, {})
        for name, value in counts.items():
            mine[name] = mine.get(name, 0) + int(value)
    return total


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
        live_port: int | None = None,
    ) -> None:
        self.config = config
        self.directory = directory
        self.hash = config_hash(config)
        self.calibration = calibration
        self.on_tick = on_tick
        self.evaluate = evaluate
        self.wall_before = 0.0
        self.lines_before: dict[str, dict[str, int]] = {}  # line counters of the sessions before this one
        self.lines_now: dict[str, dict[str, int]] = {}  # this session's, read as it ends
        self.live_port = live_port  # stream the session on 127.0.0.1 (0: any free port)
        self.recorder: SessionRecorder | None = None  # this session's recording, while it runs
        self.on_recording: Callable[[SessionRecorder], None] | None = None  # told once it is open
        # told once learning ends, before the evaluation, with the metrics of what was learned
        # (the evaluation's still None): what needs only those need not wait for the evaluation
        self.on_learned: Callable[[dict[str, Any]], None] | None = None
        self.listener: Demonstrator | None = None  # told every event (the person's terminal), while a session runs
        self.writes = WriteBehind()  # the loop's checkpoints, written while it goes on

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
            if done is not None and done.get("finished") and not metrics.evaluation_owed(done):
                self.directory.release()
                return RunOutcome(self.directory, done, already_finished=True)
            loaded = ckpt.read(self.directory.checkpoint, accepted_hashes(self.config))
            # Refused before anything is changed: the log must hold what the checkpoint accounts for.
            self.directory.check_events(loaded.document.events_offset)
        except BaseException:
            self.directory.release()
            raise
        learner, state, rng = self._restore(loaded)
        document = loaded.document
        self.wall_before = document.wall_time_s
        self.lines_before = {line: dict(counts) for line, counts in (document.line_faults or {}).items()}
        self.directory.open_events(truncate_to=document.events_offset)
        motion = None if document.motion is None else Motion(document.motion.setpoint, document.motion.sent_at_s)
        return self._run(learner, state, rng, world_snapshot=document.world, motion=motion, resumed=True)

    # --- a session: bring-up, the loop, the finish ------------------------------------------
    def _run(self, learner: Learner, state: RunState, rng: np.random.Generator,
             world_snapshot: dict[str, Any] | None, robot: Robot | None = None, *,
             motion: Motion | None = None, resumed: bool = False) -> RunOutcome:
        started = time.monotonic()
        if robot is None:
            try:
                robot = self._open()
            except BaseException:
                self.directory.close()  # the run's lock and log go with the session that failed to open
                raise
        self.listener = robot.demonstrator
        # Signals are noted, not raised, from bring-up to the devices' close: the loop acts on
        # one at its next tick boundary, and a second one (Ctrl-C twice) cannot cut the
        # checkpoint, the recording or the devices' close short.
        with _signals_noted() as signals:
            try:
                try:
                    experiment = self._bring_up(robot, learner, state, rng, world_snapshot, motion, resumed, started)
                except _Interrupted as stop:  # at a prompt of the bring-up: the checkpoint read stands
                    raise Stopped(stop.signum, state.tick, self.directory.path) from None
                self._loop(robot, experiment, started, signals)
                self.writes.close()  # the session's last checkpoint on disk before its metrics
            except BaseException:
                self._settle_writes()
                self.directory.close()
                raise
            finally:
                self.lines_now = self._line_counters(robot)
                self._stop_recording(robot)
                self.listener = None
                robot.close()
        return self._finish(learner, state, started)

    def _bring_up(self, robot: Robot, learner: Learner, state: RunState, rng: np.random.Generator,
                  world_snapshot: dict[str, Any] | None, motion: Motion | None, resumed: bool,
                  started: float) -> Experiment:
        """The devices up and the world as the checkpoint holds it, the session's recording
        open, what this session runs on logged; the experiment ready for its next tick."""
        self._start_recording(robot, state, resumed)
        drills = self._drills(robot)
        if resumed and drills is not None:
            drills.fresh_noise()  # this session repeats what the one before did, not its line noise
        if robot.arm.state is LifecycleState.UNCONFIGURED:
            robot.arm.configure()
            robot.camera.configure()
        restored = world_snapshot is not None and robot.resumable is not None
        if restored:
            assert world_snapshot is not None and robot.resumable is not None
            robot.resumable.restore(world_snapshot)
        robot.arm.activate()
        moving = motion is not None and isinstance(robot.arm, SafeArm) and robot.arm.restore_motion(motion)
        notify(READY=1, STATUS=f"devices up ({self.config.backend}); learning from tick {state.tick}",
               X_POINTING_RUN=self.directory.path)
        if resumed:
            self._event(state, "resumed", {"world_restored": restored, "motion_restored": moving})
        # Each session says which devices it ran on and what configure adapted to them:
        # a resumed session may run on a drive with another dictionary or firmware.
        self._event(state, "devices", {"identity": robot.identity(), "negotiated": robot.arm.negotiated()})
        view = ViewFile(self.directory.file(VIEW)) if has_person(self.config) else None
        eyes = Eyes(robot.camera, Segmenter(vision_params(self.config)), self.config.camera.max_frame_age_s,
                    show=view)
        params = learner_params(self.config, eye_px(self.config, robot))
        self._event(state, "camera_model", {"input_box_px": list(learner.sensorimotor.inputs.box),
                                            "eye_px": None if params.eye_px is None else list(params.eye_px)})
        experiment = Experiment(*self._recorded(robot, eyes), learner, params, state, rng,
                                log=lambda kind, data: self._event(state, kind, data))
        robot.demonstrator.observe({
            "kind": "run", "tick": state.tick, "stage": state.stage, "episode": state.episode,
            "episodes": params.episodes, "view": None if view is None else str(view.path),
            "live": None if self.recorder is None or self.recorder.live_port is None
            else f"ws://127.0.0.1:{self.recorder.live_port}"})
        if resumed and not restored:
            experiment.put_back_the_world()
        if state.tick == 0:
            self._checkpoint(robot, experiment, started)
        return experiment

    def _loop(self, robot: Robot, experiment: Experiment, started: float, signals: list[int]) -> None:
        """Tick until the experiment is done: a signal stops it at the next tick boundary
        (or at the person's prompt), a device fault inside a tick checkpoints the tick's start,
        a due checkpoint is written with the arm at rest."""
        drills = self._drills(robot)
        trace = LearnerTrace()
        state = experiment.state
        while not experiment.done:
            start = self._tick_start(robot, experiment)
            if signals:
                self._stop(robot, experiment, started, signals[0], start)
            try:
                if drills is not None:
                    drills.at_tick(state.tick)
                trace.start(experiment)
                due = experiment.tick()
                if self.recorder is not None:
                    self.recorder.learner(trace.after(experiment))
            except HalError as exc:
                self._fault(robot, experiment, started, exc, start)
                raise
            except _Interrupted:
                self._stop(robot, experiment, started, signals[0], start, mid_tick=True)
            if self.on_tick is not None:
                self.on_tick(experiment)
            if due:
                try:
                    self._checkpoint(robot, experiment, started)
                except HalError as exc:
                    self._fault(robot, experiment, started, exc, None)
                    raise

    def _finish(self, learner: Learner, state: RunState, started: float) -> RunOutcome:
        """Learning is over and the devices closed: the evaluation, then the metrics (written
        whatever became of the evaluation), then the run's lock and log released."""
        try:
            if self.on_learned is not None:
                self.on_learned(self._metrics(state, started, None))
            try:
                evaluation = self.evaluate(self.config, learner) if self.evaluate is not None else None
            except (ConfigError, HalError, EOFError, KeyboardInterrupt) as exc:
                # The session is what a person gave an hour for: its metrics are written
                # whatever became of the evaluation, which is recorded as what it was.
                self.directory.write_metrics(self._metrics(state, started, metrics.unfinished_evaluation(
                    evaluation_method(self.config), exc)))
                log.warning("%s: the evaluation did not finish; the session's metrics are written without it; "
                            "`pointing run --resume %s` evaluates it again", self.directory.path, self.directory.path)
                raise
            result = self._metrics(state, started, evaluation)
            self.directory.write_metrics(result)
        finally:
            # A fault in the evaluation ends this session too: the lock and the log go with it,
            # and `run --resume` evaluates the last checkpoint again.
            self.directory.close()
        return RunOutcome(self.directory, result)

    def _settle_writes(self) -> None:
        """Before a stop, a fault or an error ends the session: the checkpoint under way is
        finished, or the one before it stays; its failure is logged, not raised (the stop's own
        checkpoint supersedes it, the error under way is the one the run reports)."""
        try:
            self.writes.close()
        except Exception as exc:  # noqa: BLE001 - the session's own error is raised; this one is said
            log.warning("%s: the last checkpoint could not be written (%s); the one before it stands",
                        self.directory.path, exc)

    @staticmethod
    def _drills(robot: Robot) -> FaultDrills | None:
        return robot.truth if isinstance(robot.truth, FaultDrills) else None

    # --- the session's recording (pointing.record; imported only when it records) -------------
    def _start_recording(self, robot: Robot, state: RunState, resumed: bool) -> None:
        record = self.config.record
        if not record.enabled and self.live_port is None:
            return
        from pointing.record.session import SessionRecorder

        clock = robot.arm.clock
        self.recorder = SessionRecorder(self.directory.path if record.enabled else None,
                                        stride=record.frame_stride, quality=record.jpeg_quality,
                                        tick=lambda: state.tick, backend_time=clock.now, live_port=self.live_port)
        self.recorder.session({"start_tick": state.tick, "resumed": resumed, "backend": self.config.backend,
                               "config_hash": self.hash, "camera": robot.camera.device_name,
                               "frame_stride": record.frame_stride, "jpeg_quality": record.jpeg_quality})
        if isinstance(robot.arm, SafeArm):
            robot.arm.observer = self.recorder.trace
        if self.on_recording is not None:
            self.on_recording(self.recorder)

    def _recorded(self, robot: Robot, eyes: Eyes) -> tuple[World, Eyes]:
        """What the experiment acts on: the robot itself, or each part behind its recorder."""
        if self.recorder is None:
            return robot, eyes
        from pointing.record.tape import RecordedWorld, RecordingArm, RecordingDemonstrator, RecordingEyes

        world = RecordedWorld(RecordingArm(robot.arm, self.recorder),
                              RecordingDemonstrator(robot.demonstrator, self.recorder))
        return world, RecordingEyes(eyes, self.recorder)

    def _stop_recording(self, robot: Robot) -> None:
        if self.recorder is None:
            return
        if isinstance(robot.arm, SafeArm):
            robot.arm.observer = None
        try:
            self.recorder.close()
        finally:
            self.recorder = None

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

    def _tick_start(self, robot: Robot, experiment: Experiment) -> TickStart:
        state = experiment.state
        return TickStart(
            counters=TickStart.counters_of(state),
            fields={name: _copied(getattr(state, name)) for name in TICK_START_FIELDS},
            rng=dict(experiment.rng.bit_generator.state),
            world=robot.resumable.snapshot() if robot.resumable is not None else None,
            motion=robot.arm.motion() if isinstance(robot.arm, SafeArm) else None,
            events_at=self.directory.events_position(),
        )

    def _fault(self, robot: Robot, experiment: Experiment, started: float, exc: HalError,
               start: TickStart | None) -> None:
        """A device failed: stop the arm, keep what was learned, say why. A fault inside a
        tick is checkpointed as the tick began (the world and the placement as they were
        asked to be), so the resumed run repeats that tick; one at a checkpoint of the run's
        own leaves the last checkpoint written as it is."""
        try:
            robot.arm.estop()
        except HalError:
            pass
        fault = {"device": exc.device, "message": exc.message}
        self._settle_writes()  # before the log is cut back
        kept = None if start is None else start.state(experiment.state)
        if start is None:
            self._event(experiment.state, "fault", fault)
        elif kept is None:
            # The tick learned before its fault (a bug of the tick's order): keep what was
            # learned, without a world to go with it; the resume has the placement made again.
            self._event(experiment.state, "fault", fault)
            self._write_checkpoint(robot, experiment, started, snapshot=None)
        else:
            self.directory.rewind_events(start.events_at)
            self._event(kept, "fault", fault)
            self._write_checkpoint(robot, experiment, started, start.world, state=kept, rng=start.rng,
                                   motion=start.motion)

    def _stop(self, robot: Robot, experiment: Experiment, started: float, signum: int, start: TickStart,
              *, mid_tick: bool = False) -> None:
        """Checkpoint at this tick boundary as the uninterrupted run stands here (the arm is
        not deactivated first), hold the arm where it is, and end the run. `mid_tick`: the
        signal interrupted a tick waiting for the person; it is checkpointed as it began (what
        it logged dropped), as a fault inside a tick is, so the resumed run repeats it."""
        stopped = Stopped(signum, experiment.state.tick, self.directory.path)
        self._settle_writes()  # before the log is cut back
        kept = start.state(experiment.state)
        if mid_tick and kept is not None:
            self.directory.rewind_events(start.events_at)
        self._event(experiment.state if kept is None else kept, "stopped", {"signal": signal.Signals(signum).name})
        if mid_tick and kept is None:  # the tick learned before it waited: keep that, without its world
            self._write_checkpoint(robot, experiment, started, snapshot=None)
        else:
            self._write_checkpoint(robot, experiment, started, start.world, state=kept, rng=start.rng,
                                   motion=start.motion)
        try:
            robot.arm.deactivate()
        except HalError:
            try:
                robot.arm.estop()
            except HalError:
                pass
        raise stopped

    def _checkpoint(self, robot: Robot, experiment: Experiment, started: float) -> None:
        robot.arm.deactivate()
        resumable = robot.resumable
        snapshot = resumable.snapshot() if resumable is not None else None
        self._write_checkpoint(robot, experiment, started, snapshot, behind=True)
        if resumable is not None and snapshot is not None:
            resumable.restore(snapshot)  # both runs continue from exactly this state
        robot.arm.activate()

    def _write_checkpoint(self, robot: Robot, experiment: Experiment, started: float,
                          snapshot: dict[str, Any] | None, *, state: RunState | None = None,
                          rng: dict[str, Any] | None = None, motion: Motion | None = None,
                          behind: bool = False) -> None:
        """The checkpoint of this moment; `behind`: written while the loop goes on (`write_behind`),
        else on disk when this returns. Raises OSError (this write, or the one before it failed)."""
        learner = experiment.learner
        try:
            self.writes.wait()  # the one before first: the files on disk follow the order taken
        finally:
            # Before what it raised: a write that failed because the directory was deleted says that.
            self.directory.check_here()
        lines = _added(self.lines_before, self._line_counters(robot))
        document = ckpt.CheckpointDocument(
            config_hash=self.hash,
            build=ckpt.this_build(),
            state=experiment.state if state is None else state,
            habituation=learner.habituation.state_dict(),
            policy=learner.policy.state_dict(),
            rng=experiment.rng.bit_generator.state if rng is None else rng,
            world=snapshot,
            events_offset=self.directory.events_offset(sync=False),
            wall_time_s=self.wall_before + time.monotonic() - started,
            motion=None if motion is None else ckpt.MotionState(setpoint=motion.setpoint, sent_at_s=motion.sent_at),
            line_faults=lines or None,
        )
        # Encoded here, where the state is what the checkpoint holds; written off the loop.
        data = ckpt.encoded(document, learner.sensorimotor.to_arrays())
        written = document.state
        status = {"STATUS": f"stage {written.stage}, episode {written.episode}: checkpoint at tick {written.tick}",
                  "X_POINTING_RUN": self.directory.path, "X_POINTING_STAGE": written.stage,
                  "X_POINTING_TICK": written.tick}
        directory, recorder = self.directory, self.recorder

        def write() -> None:
            if recorder is not None:
                recorder.flush()  # what this checkpoint accounts for is in the recording first (or more)
            directory.sync_events()  # and the log it accounts for on disk
            atomic_write_bytes(directory.checkpoint, data, make_parent=False)  # never into a new directory
            notify(**status)

        self.writes.submit(write)
        if not behind:
            self.writes.wait()

    @staticmethod
    def _line_counters(robot: Robot) -> dict[str, dict[str, int]]:
        counters = getattr(robot.arm, "line_counters", None)
        try:
            return counters() if callable(counters) else {}
        except Exception:  # noqa: BLE001 - counters are a report; a closed device has none to give
            return {}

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
        record = {"tick": state.tick, "stage": state.stage, "kind": kind, **data}
        self.directory.event(record)
        if self.recorder is not None:
            self.recorder.event(record)
        if self.listener is not None:
            self.listener.observe(record)

    def _metrics(self, state: RunState, started: float, evaluation: dict[str, Any] | None) -> dict[str, Any]:
        return metrics.build(
            state,
            backend=self.config.backend,
            seed=self.config.seed,
            wall_time_s=self.wall_before + time.monotonic() - started,
            config_hash=self.hash,
            calibration_hash=None if self.calibration is None else self.calibration.sha256,
            evaluation=evaluation,
            line_faults=_added(self.lines_before, self.lines_now),
        )


def default_out(config: Config) -> Path:
    return Path("runs") / f"{config.backend}-seed{config.seed}-{time.strftime('%Y%m%d-%H%M%S')}"
