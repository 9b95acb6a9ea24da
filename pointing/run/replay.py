"""`pointing replay DIR`: the learner re-run from the recording alone, the recording as its world.

The learner is rebuilt as the runner built it (the config, the `camera_model` event's input
box and eye pixel, `learner_rng(seed)`), and the very same `Experiment` runs against a
`TapeWorld`. Segments are stitched as the run was: a resumed segment repeats from the tick
its checkpoint was written at, so the segment before it counts only up to that tick; where
the resume could not restore the world, the replay has the placement made again just as
the runner did, from the recording. With no divergence the learned state must equal the
run's own checkpoint. With other settings (`--config`) the replay says where they first
change what is learned, and where the learner asks for something the recording does not
hold: the recorded world runs out there.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hal.config_schema import ConfigError, read_toml
from hal.registry import BACKEND_SECTIONS
from pointing.record import topics
from pointing.record.codec import plain, without_nulls
from pointing.record.playback import Call, Diverged, Tape, TapeArm, TapeDemonstrator, TapeEyes, TapeWorld
from pointing.record.reading import Segment, read_session
from pointing.run import checkpoint as ckpt
from pointing.run.directory import RunDirectory
from pointing.run.experiment import Experiment
from pointing.run.state import RunState
from pointing.run.trace import LearnerTrace
from pointing.setup.build_learner import build_learner, learner_params, learner_rng
from pointing.setup.config import Config, accepted_hashes, arm_spec, as_dict, derive

_STAMPS = ("seq", "backend_time_s")  # differ between a session and its replay by nature


@dataclass
class Report:
    identical: bool
    ticks: int  # ticks replayed
    calls: int  # recorded calls played back
    segments: int
    truncated: list[str]  # segments that ended without a footer (a killed session)
    divergence: Diverged | None = None
    settings_matter_at: int | None = None  # the first tick whose learning differs from the session's
    difference: dict[str, Any] | None = None  # the first difference from the checkpoint
    notes: list[str] = field(default_factory=list)
    unjudged: list[str] = field(default_factory=list)  # changed keys whose effect the recording itself holds

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"identical": self.identical, "ticks": self.ticks, "calls": self.calls,
                               "segments": self.segments, "truncated_segments": self.truncated}
        if self.unjudged:
            out["unjudged_keys"] = self.unjudged
        if self.divergence is not None:
            d = self.divergence
            out.update(tick=d.tick, channel=d.channel, expected=d.expected, got=d.got)
        elif self.difference is not None:
            out.update(self.difference)
        if self.settings_matter_at is not None or self.divergence is not None:
            out["settings_matter_at_tick"] = self.settings_matter_at
            out["world_runs_out_at_tick"] = None if self.divergence is None else self.divergence.tick
        return out


def replay(directory: Path, config_file: Path | None = None) -> Report:
    run = RunDirectory(directory)
    if not run.file(RunDirectory.CONFIG).is_file():
        raise ConfigError(str(directory), "DIR", "not a run directory (no config.toml)")
    recorded = run.load_config()
    config = recorded if config_file is None else _changed(recorded, config_file)
    session = read_session(directory)
    loaded = ckpt.read(run.checkpoint, accepted_hashes(recorded))
    kept = _stitched(session)
    calls = [Call(topic, m) for topic, m in kept if topic in topics.TAPE_TOPICS]
    learned = {m["tick"]: m for topic, m in kept if topic == topics.LEARNER}
    events = [m for topic, m in kept if topic == topics.EVENTS]
    model = _camera_model(events, session[0].path)
    changed = _changed_keys(recorded, config)
    # A box or an eye the --config sets is the learner's, as the runner would have taken it.
    box = config.learner.input_box_px if "learner.input_box_px" in changed else model["input_box_px"]
    eye = config.learner.eye_px if "learner.eye_px" in changed else model.get("eye_px")
    eye = eye if config.learner.line_through == "eye" and eye else None

    state = RunState()
    tape = Tape(calls, lambda: state.tick)
    world = TapeWorld(TapeArm(tape, arm_spec(config).limits), TapeDemonstrator(tape))
    eyes = TapeEyes(tape, str(session[0].session.get("camera", "camera")))
    learner = build_learner(config, _box(list(box), session[0].path))
    params = learner_params(config, None if eye is None else (float(eye[0]), float(eye[1])))
    experiment = Experiment(world, eyes, learner, params, state, learner_rng(config.seed))
    report = Report(True, 0, 0, len(session), [str(s.path) for s in session if s.truncated],
                    unjudged=[key for key in changed if key.split(".")[0] in UNJUDGED])
    put_back = {s.start_tick: s for s in session[1:] if not _world_restored(s)}
    target = loaded.document.state
    trace = LearnerTrace()
    try:
        while not experiment.done:
            if not target.finished and state.tick >= target.tick:
                break  # the session ended here without finishing: its checkpoint holds this tick's start
            if state.tick in put_back:
                put_back.pop(state.tick)
                experiment.put_back_the_world()
            trace.start(experiment)
            experiment.tick()
            report.ticks += 1
            mine = trace.after(experiment)
            theirs = learned.get(mine["tick"])
            key = None if theirs is None or report.settings_matter_at is not None else _first_change(theirs, mine)
            if key is not None and theirs is not None:
                report.settings_matter_at = mine["tick"]
                if config_file is None:
                    raise Diverged(mine["tick"], topics.LEARNER, {key: theirs.get(key)}, {key: mine.get(key)})
        left = [c for c in tape.left if c.message.get("tick", 0) < (target.tick if not target.finished else 1 << 62)]
        if left:
            raise Diverged(state.tick, left[0].topic, {"call": left[0].message.get("call"),
                                                       "tick": left[0].message.get("tick")}, "no further call")
    except Diverged as exc:
        report.identical, report.divergence = False, exc
        if report.settings_matter_at is None:
            report.settings_matter_at = exc.tick
    report.calls = tape.position
    if report.identical:
        report.difference = _checkpoint_difference(experiment, loaded)
        report.identical = report.difference is None
    return report


# What these tables change is itself in the recording (the detections, the arm's motion, the
# demonstrator's reactions, the world), or comes after the session (its evaluation): a replay
# plays the recording back and cannot say what they would have changed.
UNJUDGED = ("vision", "camera", "safety", "pointing", "evaluation", "record", "demonstrator",
            *BACKEND_SECTIONS)


def _changed_keys(recorded: Config, config: Config) -> list[str]:
    """The dotted keys whose values differ between two configs."""
    def flat(data: Any, prefix: str = "") -> dict[str, Any]:
        if not isinstance(data, dict):
            return {prefix: data}
        out: dict[str, Any] = {}
        for key, value in data.items():
            out.update(flat(value, f"{prefix}.{key}" if prefix else str(key)))
        return out

    before, after = flat(as_dict(recorded)), flat(as_dict(config))
    return sorted(key for key in before.keys() | after.keys() if before.get(key) != after.get(key))


def _changed(recorded: Config, path: Path) -> Config:
    """The run's own config with F's tables laid over it (F need only say what changes)."""
    return derive(recorded, read_toml(path), str(path))


def _stitched(session: list[Segment]) -> list[tuple[str, dict[str, Any]]]:
    """Each segment's messages in call order, up to the tick the next segment resumed from,
    where it repeated that tick: a resume from the run's last checkpoint (stopped in its
    evaluation or its figures) repeats none, and cuts nothing."""
    out: list[tuple[str, dict[str, Any]]] = []
    for index, segment in enumerate(session):
        following = session[index + 1] if index + 1 < len(session) else None
        repeats = following is not None and any(topic in topics.TAPE_TOPICS for topic, _ in following.messages)
        end = following.start_tick if following is not None and repeats else None
        ordered = sorted(segment.messages, key=lambda item: int(item[1].get("seq", 0)))
        out += [(topic, m) for topic, m in ordered if end is None or int(m.get("tick", 0)) < end]
    return out


def _camera_model(events: list[dict[str, Any]], source: Path) -> dict[str, Any]:
    model = next((e for e in events if e.get("kind") == "camera_model"), None)
    if model is None or not isinstance(model.get("input_box_px"), list):
        raise ConfigError(str(source), topics.EVENTS, "holds no camera_model event: the learner's input box is unknown")
    return model


def _box(box: list[Any], source: Path) -> tuple[float, float, float, float]:
    if len(box) != 4:
        raise ConfigError(str(source), "camera_model.input_box_px", f"needs 4 numbers, got {box!r}")
    return (float(box[0]), float(box[1]), float(box[2]), float(box[3]))


def _world_restored(segment: Segment) -> bool:
    resumed = next((m for t, m in segment.messages if t == topics.EVENTS and m.get("kind") == "resumed"), None)
    return resumed is None or bool(resumed.get("world_restored"))


def _first_change(theirs: dict[str, Any], mine: dict[str, Any]) -> str | None:
    keys = dict.fromkeys([*mine, *theirs])  # a field either side left out counts as null
    return next((k for k in keys if k not in _STAMPS and _plain(theirs.get(k)) != _plain(mine.get(k))), None)


def _plain(value: Any) -> Any:
    # earlier builds wrote null where this one leaves the field out
    return without_nulls(json.loads(json.dumps(plain(value))))


def _checkpoint_difference(experiment: Experiment, loaded: ckpt.Checkpoint) -> dict[str, Any] | None:
    """The first way the replay's learned state differs from the run's checkpoint; None if it does not."""
    learner = experiment.learner
    mine = {"state": experiment.state.to_json(), "habituation": learner.habituation.state_dict(),
            "policy": learner.policy.state_dict(), "rng": experiment.rng.bit_generator.state}
    for part, value in mine.items():
        got, expected = _plain(value), _plain(loaded.meta.get(part))
        if got != expected:
            keys = [k for k in (got or {}) if (expected or {}).get(k) != got[k]] if isinstance(got, dict) else []
            where = f"{part}.{keys[0]}" if keys else part
            return {"tick": experiment.state.tick, "channel": f"checkpoint:{where}",
                    "expected": _short((expected or {}).get(keys[0]) if keys else expected),
                    "got": _short(got[keys[0]] if keys else got)}
    arrays = learner.sensorimotor.to_arrays()
    for key in sorted(set(arrays) | set(loaded.map_arrays)):
        a, b = arrays.get(key), loaded.map_arrays.get(key)
        if a is None or b is None or a.shape != b.shape or not np.array_equal(a, b):
            return {"tick": experiment.state.tick, "channel": f"checkpoint:map.{key}",
                    "expected": None if b is None else _short(b.tolist()),
                    "got": None if a is None else _short(a.tolist())}
    return None


def _short(value: Any) -> Any:
    text = json.dumps(value)
    return value if len(text) <= 300 else text[:300] + "..."
