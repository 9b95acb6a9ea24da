"""The developmental experiment: LCAS stages (a) to (f) and Algorithm 2, one tick at a time.

A tick first pays the I/O the world is owed (go to rest, have the demonstrator place an
object), then moves and looks, and only then updates what was learned. Before the world has
answered, a tick changes only what `TICK_START_FIELDS` names (the debts it pays, the rest
area it sees first, the placement in force) and draws from the generator; the learned
models, the records and the counters change after the tick's last I/O. So a device fault
in any tick leaves a run that a checkpoint of the tick's start (those fields, the
generator's state, the world as it was) holds whole, and a resumed run repeats that tick.
The run's closing rest is a tick of its own, for the same reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol, Unpack

import numpy as np

from hal.arm import MoveResult
from hal.demonstrator import Demonstrator, Placement
from hal.spec import JointLimits
from hal.types import JointState
from pointing.learner.lcas import REST_ON_SATURATION, Event, Stage, next_stage
from pointing.learner.mran import FitOptions, FitResult
from pointing.learner.parts import Learner, LearnerParams
from pointing.perception.percept import Eyes, ObjectSight, Sight, VisionLost, find_placed
from pointing.perception.vision import check_cover
from pointing.run.state import PendingAction, PlacementInForce, PointingPattern, ReachSample, RunState, StageRecord

TICK_START_FIELDS = ("pending", "rest_px", "in_force")
"""The run-state fields a tick may change before its last I/O (the rest only after it)."""

PLACEMENTS = {PendingAction.PLACE_IN_REACH: Placement.IN_REACH,
              PendingAction.PLACE_OUT_OF_REACH: Placement.OUT_OF_REACH}

# Per joint (J1, J2), whether its (lower, upper) limit censors (`SensorimotorMap.partial_fit`'s
# `limits`, and its `band_end`): J2's upper only, the straight elbow the demonstrator accepts
# short of straight.
_STRAIGHT_ELBOW_ONLY = ((False, False), (False, True))

# The placement a stage works with, for a run state of a build that did not record it.
STAGE_PLACEMENT = {Stage.B_REACH: (Placement.IN_REACH, False), Stage.C_ATTEMPT: (Placement.OUT_OF_REACH, False),
                   Stage.D_RANDOM: (Placement.OUT_OF_REACH, False),
                   Stage.E_INTERACTION: (Placement.OUT_OF_REACH, True)}


class LearnerArm(Protocol):
    """What the experiment asks of the arm: an `ArmInterface` has it, and so has a recording of one."""

    @property
    def limits(self) -> tuple[JointLimits, ...]: ...
    def read(self) -> JointState: ...
    def move_to(self, positions: np.ndarray) -> MoveResult: ...


class World(Protocol):
    """The part of a `Robot` the experiment acts on: the arm and the demonstrator. The runner
    may hand it the robot itself or a recording wrapper, the replay a recorded world."""

    @property
    def arm(self) -> LearnerArm: ...
    @property
    def demonstrator(self) -> Demonstrator: ...


def rehearsal_index(reaching: Sequence[ReachSample], near_px: np.ndarray | None, nearest: int,
                    rng: np.random.Generator, hands: np.ndarray | None = None) -> int:
    """Which hand-eye sample to rehearse beside a pointing sample at `near_px`: with
    `nearest` = k > 0, one of the k samples seen nearest to it in the image, else any. The
    EKF disturbs most the units that pointing shares with the edge of reach, so that edge is
    what needs rehearsing (ours). `hands`: the samples' hand_px as an (n, 2) array, if the
    caller keeps one."""
    if nearest <= 0 or near_px is None:
        return int(rng.integers(len(reaching)))
    if hands is None:
        hands = np.array([r.hand_px for r in reaching], dtype=float)
    order = np.argsort(np.hypot(*(hands - np.asarray(near_px, dtype=float)).T), kind="stable")
    return int(order[int(rng.integers(min(nearest, len(order))))])


def pointing_line(hand_px: np.ndarray, target_px: np.ndarray, eye_px: tuple[float, float] | None,
                  span: tuple[float, float], samples: int) -> list[np.ndarray]:
    """Where a pointing pattern is replayed, as well as at its object (ours). Pointing is the eye, the
    hand and the object in one line (paper, section 2), so the same gesture points at an
    object anywhere on that line past the hand.

    The demonstrator reacts to the first pose inside its angular window, so the object sits
    off the gesture's own line, always to the side the attempts came from. Drawn from the eye
    through the hand, the line is where the stored gesture really points, and the samples on
    it carry no such bias; from the hand through the object (`eye_px` None) they carry it,
    more the farther out they lie. Either way they lie at `span` times the hand-object
    distance past the hand."""
    if not samples:
        return []
    reach = np.asarray(target_px, dtype=float) - hand_px
    if eye_px is not None:
        sight = hand_px - np.asarray(eye_px, dtype=float)
        reach = sight * (float(np.hypot(*reach)) / max(float(np.hypot(*sight)), 1e-9))
    return [hand_px + s * reach for s in np.linspace(*span, samples)]


class Experiment:
    def __init__(
        self,
        robot: World,
        eyes: Eyes,
        learner: Learner,
        params: LearnerParams,
        state: RunState,
        rng: np.random.Generator,
        log: Callable[[str, dict[str, Any]], None] = lambda kind, data: None,
    ) -> None:
        self.robot = robot
        self.arm = robot.arm
        self.eyes = eyes
        self.learner = learner
        self.params = params
        self.state = state
        self.rng = rng
        self.log = log
        self.limits = robot.arm.limits
        self._hands: tuple[list[ReachSample], np.ndarray] | None = None  # `_hands_of`'s
        if not state.stages:
            state.stages.append(StageRecord(Stage.A_BABBLING.value, 0))
            state.pending.append(PendingAction.GO_TO_REST)

    # --- the loop ------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.state.finished and not self.state.pending

    def tick(self) -> bool:
        """One stimulus, or the closing rest. Returns True when a checkpoint is due (stage
        boundary, period, or the end of the run once the arm is at rest)."""
        stage_before = self.state.stage
        self._settle_debts()
        if self.state.finished:
            return True
        handler = {
            Stage.A_BABBLING: self._babble,
            Stage.B_REACH: self._reach,
            Stage.C_ATTEMPT: self._attempt,
            Stage.D_RANDOM: self._attempt,
            Stage.E_INTERACTION: self._capture,
        }[self.state.current_stage]
        handler()
        self.state.tick += 1
        if self.state.episode >= self.params.episodes and not self.state.finished:
            self._finish()
            return False  # the closing rest is the next tick; the last checkpoint follows it
        return self.state.stage != stage_before or self.state.tick % self.params.checkpoint_every == 0

    def _settle_debts(self) -> None:
        while self.state.pending:
            debt = self.state.pending[0]
            if debt is PendingAction.GO_TO_REST:
                self.arm.move_to(np.array(self.params.rest_pose))
                self._check_rest_area(self.eyes.look())
            elif debt in PLACEMENTS:
                demonstrator = self.robot.demonstrator
                demonstrator.place(PLACEMENTS[debt])
                self.state.in_force = PlacementInForce(PLACEMENTS[debt], False, demonstrator.note())
            else:
                raise ValueError(f"unknown pending action {debt!r}")
            self.state.pending.pop(0)

    def put_back_the_world(self) -> PlacementInForce | None:
        """On a resume that could not restore the world (a lab, or a checkpoint without a
        snapshot): have the demonstrator make the placement in force again, unless a new one
        is owed anyway. A run state of a build that did not record the placement gets the
        one its stage works with, made anew. Returns what was asked for."""
        state = self.state
        if state.finished or any(debt in PLACEMENTS for debt in state.pending):
            return None
        record = state.in_force
        if record is None:
            if state.current_stage not in STAGE_PLACEMENT:
                return None
            placement, handed_over = STAGE_PLACEMENT[state.current_stage]
            record = PlacementInForce(placement, handed_over, None)
        seen = state.target_px if record.placement is Placement.OUT_OF_REACH and not record.handed_over else None
        demonstrator = self.robot.demonstrator
        demonstrator.place_again(record.placement, handed_over=record.handed_over, note=record.note, seen_px=seen)
        self.log("placed_again", {"placement": record.placement.value, "handed_over": record.handed_over,
                                  "recorded": state.in_force is not None})
        state.in_force = PlacementInForce(record.placement, record.handed_over, demonstrator.note())
        return record

    def _find_object(self, purpose: str) -> ObjectSight:
        return find_placed(self.eyes, self.robot.demonstrator, purpose)

    # --- stage (a): motor babbling, stimuli at the hand ---------------------------------------
    def _babble(self) -> None:
        lower = np.array([lim.lower for lim in self.limits])
        upper = np.array([lim.upper for lim in self.limits])
        goal = self.rng.uniform(lower, upper)
        joints = self.arm.move_to(goal).state.positions
        sight = self.eyes.look()
        if sight.hand_px is None:
            self._hand_unseen(joints)
            return
        fit = self._train(sight.hand_px, joints, remember=True)
        if self.params.babbling_novelty == "grew":
            novel = fit.grew
        else:
            # The MRAN's own novelty test, without the distance test that only says where a
            # new unit would go (the "grew" reading ends babbling after ~25 samples; docs/ARCHITECTURE.md, departure 1).
            novel = fit.grew or fit.error_norm > self.learner.sensorimotor.mran.e1
        self._stimulus(0.0 if novel else 1.0)

    # --- stage (b): an object within reach --------------------------------------------------
    def _reach(self) -> None:
        before = self._find_object("for the reach of stage (b)")
        goal = self.learner.sensorimotor.predict(before.object_px)
        joints = self.arm.move_to(goal).state.positions
        after = self.eyes.look()
        cover = check_cover(before.detections, after.detections, self.params.cover_threshold_px,
                            self.params.partly_hidden)
        if after.hand_px is not None:
            self._train(after.hand_px, joints, remember=True)
        else:
            self._hand_unseen(joints)
        self.log("reach", {"covered": cover.covered, "how": cover.how, "distance_px": cover.distance_px})
        saturated = self._stimulus(1.0 if cover.covered else 0.0)
        if not saturated:
            self.state.pending.append(PendingAction.PLACE_IN_REACH)

    # --- stages (c) and (d): attempts at an object out of reach ------------------------------
    def _attempt(self) -> None:
        state = self.state
        start_px = None
        s = action = -1  # Q state and action; only the joint-step moves have them
        if state.target_px is None:
            sight = self._find_object("at the start of a pointing episode")
            target, start_px = sight.object_px, sight.hand_px
            goal, kind = self.learner.sensorimotor.predict(target), "mran"
        else:
            target = np.array(state.target_px)
            here = self.eyes.look()
            if here.hand_px is None:
                raise VisionLost(self.eyes.device_name, "the hand is out of view during attempts")
            s = self.learner.policy.state_of(here.hand_px, target)
            joints = self.arm.read().positions
            action = self.learner.policy.choose(s, None, self.rng, self.learner.policy.executable(joints, self.limits))
            goal = self.learner.policy.apply(joints, action, self.limits)
            kind = "q" if state.current_stage is Stage.C_ATTEMPT else "random"
        result = self.arm.move_to(goal)
        after = self.eyes.look()
        reacted = self.robot.demonstrator.watch(result.state)
        # --- the world has answered; now learn ---
        if reacted:  # the object is at the hand now, where the demonstrator put it
            state.in_force = PlacementInForce(Placement.OUT_OF_REACH, True, self.robot.demonstrator.note())
        if state.target_px is None:
            state.target_px = [float(v) for v in target]
        elif after.hand_px is not None:
            policy = self.learner.policy
            r = policy.reward(after.hand_px, target)
            policy.update(s, action, r, policy.state_of(after.hand_px, target),
                          policy.executable(result.state.positions, self.limits))
        state.attempts += 1
        self._record_move(kind, result.state.positions, after, start_px)
        if reacted:
            state.reacted_joints = [float(v) for v in result.state.positions]
            state.reacted_hand_px = None if after.hand_px is None else [float(v) for v in after.hand_px]
            state.interactions += 1
            self.log("interaction", {"episode": state.episode, "attempts": state.attempts,
                                     "joints_deg": np.degrees(result.state.positions).round(3).tolist()})
            self._transition(Event.INTERACTION)
            self._stimulus(0.0, may_saturate=False)  # the interaction is itself novel: stage (e)
            return
        if state.attempts >= self.params.max_attempts:
            self.log("gave_up", {"episode": state.episode, "attempts": state.attempts})
            self._end_episode(success=False)
            self._transition(Event.GAVE_UP)
            return
        self._stimulus(1.0)

    # --- stage (e): the demonstrator moved the object; capture it and learn the pattern ------
    def _capture(self) -> None:
        state = self.state
        before = self.eyes.look()
        if before.object_px is None:
            # Hidden under the arm after a missed capture: look again from the rest pose.
            if state.capture_tries < self.params.capture_retries:
                state.capture_tries += 1
                state.pending.append(PendingAction.GO_TO_REST)
                self.log("capture", {"covered": False, "how": "object_hidden", "try": state.capture_tries})
                return
            self._close_interaction(captured=False)
            return
        goal = self.learner.sensorimotor.predict(before.object_px)
        self.arm.move_to(goal)
        after = self.eyes.look()
        cover = check_cover(before.detections, after.detections, self.params.cover_threshold_px,
                            self.params.partly_hidden)
        state.capture_tries += 1
        self.log("capture", {"covered": cover.covered, "how": cover.how, "try": state.capture_tries})
        if not cover.covered and state.capture_tries < self.params.capture_retries:
            return
        self._close_interaction(captured=cover.covered)

    def _close_interaction(self, captured: bool) -> None:
        """The episode ends with its capture or the last failed try. The pattern (the object
        where first seen, the pose the demonstrator reacted to) goes into the temporal memory
        on a capture, or with `keep_pattern = "reacted"` on the reaction alone (ours)."""
        state = self.state
        if captured or self.params.keep_pattern == "reacted":
            assert state.target_px is not None and state.reacted_joints is not None
            state.memory.append(PointingPattern.of(state.target_px, state.reacted_joints, state.reacted_hand_px))
            self._train_on_memory()
        self._end_episode(success=captured)
        self._transition(Event.CAPTURED)

    # --- the Network Training Module (3.2.6) -------------------------------------------------
    def _train_on_memory(self) -> None:
        """The Network Training Module on pointing patterns: the new pattern with the whole
        temporal memory, `replay_passes` times. Only the new pattern, the first time it is
        seen, may grow a unit; replays refine. Each sample is followed by hand-eye samples
        from the reaching memory: the EKF moves every parameter, so pointing data alone
        would drag the reaching map with it (ours). With `replay_until = "window"` the passes
        go on until the map puts every stored pattern within the demonstrator's acceptance
        window, at most `replay_max_passes`; with "window_grow" a pattern still outside it may
        grow a unit in those passes, if the MRAN's growth tests pass (both measured, not the
        default: docs/learning-results.md)."""
        memory, newest, params = self.state.memory, len(self.state.memory) - 1, self.params
        most = params.replay_passes
        if params.replay_until != "passes":
            most = max(most, params.replay_max_passes)
        outside = np.zeros(len(memory), dtype=bool)
        for replay in range(most):
            if replay >= params.replay_passes:
                outside = self._outside_window()
                if not outside.any():
                    break
            may_grow = outside & (params.replay_until == "window_grow")
            for index in self.rng.permutation(len(memory)):
                pattern = memory[int(index)]
                joints = np.array(pattern.joints)
                grow = bool((replay == 0 and index == newest) or may_grow[index])
                self._train(np.array(pattern.target_px), joints, accepted=True, grow=grow)
                self._rehearse(np.array(pattern.target_px))
                for point in self._along_the_pointing_line(pattern):
                    self._train(point, joints, accepted=True, grow=False)
                    self._rehearse(point)

    def _outside_window(self) -> np.ndarray:
        """Per stored pattern, whether the map's joints for its target lie outside
        `replay_window` of the pose the demonstrator accepted there. A pose within `at_limit`
        of a limit is censored as its training is: an output past it toward the limit is on it."""
        memory, sm, band = self.state.memory, self.learner.sensorimotor, self.params.at_limit
        targets = np.array([p.target_px for p in memory], dtype=float)
        poses = np.array([p.joints for p in memory], dtype=float)
        off = sm.predict(targets) - poses
        upper, lower = poses >= sm.outputs.upper - band, poses <= sm.outputs.lower + band
        off = np.where((upper & (off > 0)) | (lower & (off < 0)), 0.0, off)
        return np.any(np.abs(off) > np.array(self.params.replay_window), axis=1)

    def _rehearse(self, near_px: np.ndarray | None = None) -> None:
        reaching = self.state.reach_memory
        for i in range(self.params.rehearsal_per_pattern if reaching else 0):
            k = self.params.rehearsal_nearest if (near_px is not None and i == 0) else 0
            sample = reaching[rehearsal_index(reaching, near_px, k, self.rng, self._hands_of(reaching) if k else None)]
            self._train(np.array(sample.hand_px), np.array(sample.joints), grow=False)

    def _hands_of(self, reaching: list[ReachSample]) -> np.ndarray:
        """The reaching memory's hand_px as one array, made again only when the memory grew
        (samples are only ever appended): thousands of rehearsals read it unchanged."""
        kept = self._hands
        if kept is None or kept[0] is not reaching or len(kept[1]) != len(reaching):
            kept = self._hands = (reaching, np.array([r.hand_px for r in reaching], dtype=float))
        return kept[1]

    def _along_the_pointing_line(self, pattern: PointingPattern) -> list[np.ndarray]:
        if pattern.hand_px is None:
            return []
        return pointing_line(np.array(pattern.hand_px), np.array(pattern.target_px), self.params.eye_px,
                             self.params.line_span, self.params.line_samples)

    def _consolidate_reaching(self) -> None:
        """At the saturation of a reaching stage, the hand-eye samples seen so far are
        replayed (ours: the paper trains its MRAN for ~600 iterations on reaching), then
        refined. The first pass may grow units where the map is still poor (with
        `reach_replay_growth = "new_samples"` only on the samples no earlier replay had); later
        passes and the refining ones only take EKF steps, so the network's size follows what
        was seen, not how often it was replayed (departures 2 and 8)."""
        samples, growing = self.state.reach_memory, self.params.reach_replay_passes > 0
        first_new = self.state.reach_replayed if self.params.reach_replay_growth == "new_samples" else 0
        for replay in range(self.params.reach_replay_passes + self.params.reach_refine_passes):
            for index in self.rng.permutation(len(samples)):
                sample = samples[int(index)]
                self._train(np.array(sample.hand_px), np.array(sample.joints),
                            grow=growing and replay == 0 and index >= first_new)
        self.state.reach_replayed = len(samples)

    def _train(self, inputs_px: np.ndarray, joints: np.ndarray, remember: bool = False, accepted: bool = False,
               **options: Unpack[FitOptions]) -> FitResult:
        """One training sample. `accepted`: its joints are a pose the demonstrator accepted
        (a pointing pattern), not measured where the hand was seen; with `at_limit_applies =
        "patterns"` only those are censored at the limits, with "elbow" every sample at the
        straight elbow's limit only (J2's upper), with "hand_eye_elbow" the patterns at every
        limit and the hand-eye samples at the straight elbow's only. With `straight_elbow =
        "band_end"` (the default) an accepted pose's straight elbow trains to the band's far end,
        past the limit, where the safety layer clips it (departure 11)."""
        if remember:
            self.state.reach_memory.append(ReachSample.of(inputs_px, joints))
        applies = self.params.at_limit_applies
        censor = accepted or applies != "patterns"
        elbow_only = applies == "elbow" or (applies == "hand_eye_elbow" and not accepted)
        limits = _STRAIGHT_ELBOW_ONLY if elbow_only else None
        band_end = _STRAIGHT_ELBOW_ONLY if (accepted and self.params.straight_elbow == "band_end") else None
        fit = self.learner.sensorimotor.partial_fit(inputs_px, joints, at_limit=self.params.at_limit if censor else 0.0,
                                                    limits=limits, band_end=band_end, **options)
        self.state.iteration += 1
        self.state.neurons.append(int(fit.n_units))
        self.state.erms.append(float(fit.rms_window))
        return fit

    # --- habituation, saturation and the LCAS transitions -----------------------------------
    def _stimulus(self, S: float, may_saturate: bool = True) -> bool:
        state = self.state
        g = self.learner.habituation.step(S)
        state.stimulus += 1
        state.stages[-1].stimuli += 1
        saturated = may_saturate and self.learner.saturation.check(self.learner.habituation.history)
        forced = (
            may_saturate
            and not saturated
            and state.current_stage in REST_ON_SATURATION
            and state.stages[-1].stimuli >= self.params.max_stimuli
        )
        state.excitation.append({"stimulus": state.stimulus, "stage": state.stage, "G": g, "S": S,
                                 "saturated": bool(saturated)})
        if forced:
            state.forced_saturations.append(state.stage)
            self.log("forced_saturation", {"stage": state.stage, "stimuli": state.stages[-1].stimuli})
        if saturated or forced:
            self.log("saturated", {"stage": state.stage, "stimulus": state.stimulus, "G": g})
            self._transition(Event.SATURATED)
            return True
        return False

    def _transition(self, event: Event) -> None:
        state = self.state
        old = state.current_stage
        new = next_stage(old, event)
        if event is Event.SATURATED and old in REST_ON_SATURATION:
            self._consolidate_reaching()
            state.pending.append(PendingAction.GO_TO_REST)  # the demonstrator's cue to change the placement
            state.pending.append(PendingAction.PLACE_IN_REACH if new is Stage.B_REACH
                                 else PendingAction.PLACE_OUT_OF_REACH)
            if old is Stage.B_REACH:
                state.reaching_end_iteration = state.iteration
                state.neurons_at_reaching_end = self.learner.sensorimotor.n_units
        if new is Stage.D_RANDOM and old is Stage.C_ATTEMPT:
            self.learner.policy.raise_temperature()  # the robot lifts this constraint itself
        if event in (Event.CAPTURED, Event.GAVE_UP):
            self.learner.policy.lower_temperature()
            if state.episode < self.params.episodes:
                state.pending.append(PendingAction.PLACE_OUT_OF_REACH)
        self.learner.habituation.reset()  # every change of constraint starts G afresh
        if new is not old or event in (Event.CAPTURED, Event.GAVE_UP):
            state.stages[-1].end_iteration = state.iteration
            state.stages.append(StageRecord(new.value, state.iteration))
        state.stage = new.value
        self.log("stage", {"from": old.value, "to": new.value, "event": event.value,
                           "iteration": state.iteration, "stimulus": state.stimulus})

    def _end_episode(self, success: bool) -> None:
        state = self.state
        state.attempts_per_episode.append(state.attempts)
        state.episode_success.append(bool(success))
        self.log("episode", {"episode": state.episode, "attempts": state.attempts, "success": success})
        state.episode += 1
        state.attempts = 0
        state.target_px = None
        state.reacted_joints = None
        state.reacted_hand_px = None
        state.capture_tries = 0

    def _finish(self) -> None:
        state = self.state
        state.stages[-1].end_iteration = state.iteration
        if state.stages[-1].stimuli == 0 and state.stages[-1].start_iteration == state.iteration:
            state.stages.pop()  # the (f) loop opened a stage that never ran
        state.finished = True
        state.pending.append(PendingAction.GO_TO_REST)  # paid by the closing tick

    # --- records -----------------------------------------------------------------------------
    def _record_move(self, kind: str, joints: np.ndarray, after: Sight, start_px: np.ndarray | None) -> None:
        state = self.state
        if state.episode >= self.params.trajectories_kept:
            return
        if not state.trajectories or state.trajectories[-1]["episode"] != state.episode:
            start = None if start_px is None else [round(float(v), 3) for v in start_px]
            state.trajectories.append({"episode": state.episode, "target_px": state.target_px,
                                       "start_px": start, "moves": []})
        state.trajectories[-1]["moves"].append({
            "kind": kind,
            "joints_deg": [round(math.degrees(v), 4) for v in joints],
            "hand_px": None if after.hand_px is None else [round(float(v), 3) for v in after.hand_px],
        })

    def _check_rest_area(self, sight: Sight) -> None:
        """The first rest defines where the rest area appears; later rests must land in it,
        or the camera or the arm has moved since (logged for the lab to see)."""
        state = self.state
        hand = None if sight.hand_px is None else [float(v) for v in sight.hand_px]
        if state.rest_px is None and hand is not None:
            state.rest_px = hand
        off = None if hand is None or state.rest_px is None else float(np.hypot(*np.subtract(hand, state.rest_px)))
        inside = off is not None and off <= self.params.rest_radius_px
        self.log("rest", {"stage": state.stage, "hand_px": hand, "in_rest_area": inside,
                          "off_px": None if off is None else round(off, 3)})

    def _hand_unseen(self, joints: np.ndarray) -> None:
        self.state.hand_unseen += 1
        self.log("hand_unseen", {"joints_deg": np.degrees(joints).round(3).tolist()})
