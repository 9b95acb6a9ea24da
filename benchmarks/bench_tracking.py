"""Does the Kalman tracking in `pointing.perception.vision` help detection on faulty frames?

Run: .venv/bin/python benchmarks/bench_tracking.py [--seed N] [--episodes N] [--placements N]
     [--video-frames N]

A measurement, not a test: it prints tables and asserts nothing about time.

Frames. Real PyBullet frames of the `sim` backend, opened as tests/pointing/test_vision_sim.py
opens it; true pixel positions come from the world's ground truth (`fingertip_px`,
`object_px`). Three streams of looks:

* `attempts` - stages (c)/(d) as `Experiment._attempt` looks: an out-of-reach object placed
  once per episode (static), one MRAN-like gesture from wherever the arm was to near the
  pointing pose, then 5-degree steps of one joint. Like the run, each pose is looked at twice
  (the `after` look of one attempt, the `here` look of the next), so the stream alternates
  "no motion" and "one step".
* `reaches` - stages (b)/(e) as `Experiment._reach` looks: an in-reach object placed, a
  look, an MRAN-like gesture to the object's inverse kinematics plus a joint error of 1-6
  degrees, a look; sometimes a return to the rest pose and a look. The hand jumps by
  hundreds of pixels between looks, the object jumps at every placement, and an accurate
  reach hides the object under the fingertip ball (the capture the run detects).
* `video` - a control that the run does not have: a smooth joint trajectory looked at every
  ~1 degree, the motion a constant-velocity model is made for.

Faults, seeded and identical across noise levels: per segment of a stream (an episode, six
placements, 30 video frames) one distractor kind - none; `small` (an object-pink patch of
0.3-0.7 times the ball's area, the whole segment); `large` (1.3-3 times, the whole segment);
`flash` (1.3-3 times, present 1-4 frames once or twice); `late` (1.3-3 times, appears
mid-segment, once the ball is being tracked, and stays) - drawn only over bare table, so the
arm hides it as it would hide a real one; and `dropout`s, the object painted over in
arm-grey for 1-3 frames (a link passing over it). Then per noise level: Gaussian defocus
blur, an exposure gain of 0.88 (so the white table is not clipped and the noise shows there),
Gaussian sensor noise per channel, and optionally JPEG compression.

The stateful methods are reset when the demonstrator places the object (the run knows when it
asks for a placement); `--no-reset` shows what happens without: the search prototypes lock
onto a patch and keep it after the ball has gone elsewhere.

Methods, each run on the very same corrupted frames, each timed as a whole (segmentation
included):

* `single-frame` - `pointing.perception.vision.detect`, what `pointing.perception.percept.Eyes`
  runs on every look: largest region per colour, centroid.
* `kalman` - `Vision.observe` as implemented (config gate_px 60, process_noise_px 4,
  measurement_noise_px 0.5, coast 3 frames): largest region per colour, then the
  constant-velocity `BlobTrack` (smoothing; a measurement past the gate restarts the track;
  coasting on prediction when nothing is found).
* `kalman smooth` - the same code with heavier smoothing (measurement 3 px, process 1 px),
  to see whether tuning the keys could make the filter earn its place.
* `kalman+search` - NOT IN THE CODE: `vision.py` has no predicted search region (the
  segmentation never sees the track's prediction). This benchmark-only prototype takes,
  of all regions of the colour, the one nearest the track's constant-velocity prediction
  (position + velocity) if within gate_px, else the largest, and feeds it to `BlobTrack`.
* `last-pos search` - benchmark-only: the region nearest the last seen centroid within
  gate_px (else the largest), raw, no filter; when nothing is found it holds the last seen
  centroid for up to coast_frames looks, as the track coasts: whether any benefit needs a
  Kalman at all.

Scores. Object errors are taken over the looks where the object is wholly visible in the
clean render and not dropped out (the table "object, visible"); looks where the arm hides it
partly (`partly`) or wholly (`hidden`, mostly the fingertip over it after a good reach: the
capture the run's `check_cover` detects by the object vanishing) or a dropout paints it over
(`dropout`) are scored apart: what each method claims there. `miss` = no position reported
although the ball is visible; `>dc` = error above delta_cover (vision.cover_threshold_px,
10 px), where a wrong position changes the cover check; `distr` = the reported object lies
nearer the pink patch than the ball (over looks with a patch in view); `ms` = median time per
frame of the method. The cover table replays `check_cover` on every reach's before/after looks
with each method's positions, against the run's decision on the pristine frames.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import time
from collections import defaultdict
from dataclasses import dataclass, field

import cv2
import numpy as np

from hal.geometry import inverse
from hal.registry import open_robot
from pointing.perception.vision import BlobTrack, Estimate, Segmenter, Vision, VisionParams, detect
from pointing.setup.build_vision import vision_params
from pointing.setup.config import load, robot_spec
from segmentation.colour import Blob, regions

Px = tuple[float, float]
ARM_GREY = (63, 63, 63)  # BGR of the rendered links
PINK = np.array([178.0, 102.0, 255.0])  # BGR of the rendered object ball's centre (hue 330 deg)
CONDITIONS = (  # name, exposure gain, noise sigma (8-bit levels, per channel), blur sigma px, JPEG quality
    ("clean", 1.0, 0.0, 0.0, None),
    ("n6 b0.8", 0.88, 6.0, 0.8, None),
    ("n12 b1.2 q75", 0.88, 12.0, 1.2, 75),
    ("n20 b1.8 q50", 0.88, 20.0, 1.8, 50),
    ("n30 b2.5 q40", 0.88, 30.0, 2.5, 40),
)
KINDS = ("none", "small", "large", "flash", "late")


# --- the recorded streams --------------------------------------------------------------------


@dataclass(frozen=True)
class Patch:
    centre: Px
    axes: Px
    angle: float
    bgr: tuple[float, float, float]


@dataclass
class Look:
    """One look of a stream: the clean render, the truth, and the faults drawn for it."""

    image: np.ndarray
    hand: np.ndarray
    obj: np.ndarray | None
    seen: str  # the object in the clean render: "visible", "partly" (arm over it), "hidden", "none"
    placed: bool = False  # the demonstrator placed the object just before this look
    role: str = ""  # "before" / "after": the two looks of a reach, as check_cover gets them
    hand_clean: Px | None = None  # the run's detection on the pristine render
    obj_clean: Px | None = None
    kind: str = "none"
    patch: Patch | None = None
    dropout: bool = False

    @property
    def scored_obj(self) -> str:
        return "dropout" if self.dropout and self.seen == "visible" else self.seen


@dataclass
class Sim:
    robot: object
    spec: object
    world: object
    params: VisionParams
    rng: np.random.Generator
    rest: np.ndarray

    def look(self) -> Look:
        image = self.robot.camera.read().image
        hand = np.asarray(self.world.fingertip_px(), dtype=float)
        obj = self.world.object_px()
        obj = None if obj is None else np.asarray(obj, dtype=float)
        seen = "none"
        clean = detect(image, self.params)
        if obj is not None:
            found = clean.object
            seen = "hidden" if found is None else ("visible" if math.dist(found.centre, obj) <= 2.0 else "partly")
        return Look(image, hand, obj, seen, hand_clean=_centre(clean.hand), obj_clean=_centre(clean.object))

    def look_placed(self) -> Look:
        lk = self.look()
        lk.placed = True
        return lk

    def move(self, joints: np.ndarray) -> None:
        limits = self.spec.arm.limits
        goal = np.array([lim.clip(float(q)) for lim, q in zip(limits, joints, strict=True)])
        self.robot.arm.move_to(goal)

    def joints(self) -> np.ndarray:
        return self.robot.arm.read().positions


def attempts_stream(sim: Sim, episodes: int, steps: int) -> tuple[list[Look], list[int]]:
    looks, segments = [], []
    demonstrator = sim.robot.demonstrator
    for episode in range(episodes):
        xy, pose = demonstrator.sample_out_of_reach()
        sim.world.place_object(xy)
        start = len(looks)
        looks.append(sim.look_placed())  # find_object at the start of the episode
        sim.move(pose + sim.rng.normal(0.0, math.radians(6.0), 2))  # the MRAN's first guess
        looks.append(sim.look())
        for _ in range(steps):
            looks.append(sim.look())  # `here`
            joint, sign = int(sim.rng.integers(2)), float(sim.rng.choice([-1.0, 1.0]))
            goal = sim.joints().copy()
            goal[joint] += sign * math.radians(5.0)
            sim.move(goal)
            looks.append(sim.look())  # `after`
        segments.append(len(looks) - start)
        if episode % 3 == 2:
            sim.move(sim.rest)
    return looks, segments


def reaches_stream(sim: Sim, placements: int, per_segment: int = 6) -> tuple[list[Look], list[int]]:
    looks, segments, start = [], [], 0
    demonstrator = sim.robot.demonstrator
    for k in range(placements):
        xy = demonstrator.sample_in_reach()
        sim.world.place_object(xy)
        looks.append(sim.look_placed())  # before
        looks[-1].role = "before"
        goal = inverse(sim.spec.arm, xy)
        error = math.radians(float(sim.rng.choice([1.0, 3.0, 6.0])))
        sim.move(goal + sim.rng.normal(0.0, error, 2))
        looks.append(sim.look())  # after: covered, captured, or missed
        looks[-1].role = "after"
        if sim.rng.random() < 0.3:
            sim.move(sim.rest)
            looks.append(sim.look())  # the rest-area check
        if (k + 1) % per_segment == 0 or k == placements - 1:
            segments.append(len(looks) - start)
            start = len(looks)
    return looks, segments


def video_stream(sim: Sim, frames: int, per_segment: int = 30) -> tuple[list[Look], list[int]]:
    looks = []
    j1, j2 = sim.spec.arm.limits
    c = np.array([(j1.lower + j1.upper) / 2, (j2.lower + j2.upper) / 2])
    amp = np.array([j1.span, j2.span]) * 0.4
    for t in range(frames):
        if t % per_segment == 0:
            sim.world.place_object(sim.robot.demonstrator.sample_in_reach())
        phase = 2 * math.pi * t * np.array([1 / 90.0, 1 / 55.0])
        sim.move(c + amp * np.sin(phase))
        looks.append(sim.look_placed() if t % per_segment == 0 else sim.look())
    return looks, [per_segment] * (frames // per_segment) + ([frames % per_segment] if frames % per_segment else [])


# --- faults ----------------------------------------------------------------------------------


def draw_faults(looks: list[Look], segments: list[int], ball_r: float, rng: np.random.Generator,
                width: int, height: int) -> None:
    """Distractor kinds per segment (balanced, shuffled), patch places, and dropouts."""
    kinds = [KINDS[i % len(KINDS)] for i in range(len(segments))]
    rng.shuffle(kinds)
    start = 0
    for kind, n in zip(kinds, segments, strict=True):
        seg = looks[start : start + n]
        for lk in seg:
            lk.kind = kind
        if kind != "none":
            factor = rng.uniform(0.3, 0.7) if kind == "small" else rng.uniform(1.3, 3.0)
            patch = _patch(seg, math.pi * ball_r**2 * factor, ball_r, rng, width, height)
            if kind == "flash":
                for _ in range(int(rng.integers(1, 3))):
                    first = int(rng.integers(0, max(1, n - 1)))
                    for lk in seg[first : first + int(rng.integers(1, 5))]:
                        lk.patch = patch
            elif kind == "late":  # appears once the ball is being tracked, and stays
                for lk in seg[int(rng.integers(n // 4, max(n // 4 + 1, 3 * n // 4))) :]:
                    lk.patch = patch
            else:
                for lk in seg:
                    lk.patch = patch
        start += n
    i = 0
    while i < len(looks):
        if looks[i].seen == "visible" and rng.random() < 0.04:
            for lk in looks[i : i + int(rng.integers(1, 4))]:
                lk.dropout = lk.seen == "visible"
            i += 3
        i += 1


def _patch(seg: list[Look], area: float, ball_r: float, rng: np.random.Generator, width: int,
           height: int) -> Patch:
    aspect = rng.uniform(0.5, 1.0)
    a = math.sqrt(area / (math.pi * aspect))
    axes = (a, a * aspect)
    objects = [lk.obj for lk in seg if lk.obj is not None]
    anchor = objects[0] if objects else np.array([width / 2, height / 2])
    for _ in range(500):
        d = rng.uniform(ball_r + a + 8.0, 260.0)
        ang = rng.uniform(0, 2 * math.pi)
        c = anchor + d * np.array([math.cos(ang), math.sin(ang)])
        if not (a + 2 <= c[0] <= width - a - 3 and a + 2 <= c[1] <= height - a - 30):
            continue
        if all(np.linalg.norm(c - o) > ball_r + a + 8.0 for o in objects):
            break
    bgr = np.clip(PINK * rng.uniform(0.85, 1.0) + rng.normal(0.0, 8.0, 3), 0, 255)
    return Patch((float(c[0]), float(c[1])), axes, float(rng.uniform(0, 180)), tuple(float(v) for v in bgr))


def corrupt(look: Look, ball_r: float, gain: float, noise: float, blur: float, quality: int | None,
            seed: int) -> np.ndarray:
    image = look.image.copy()
    if look.patch is not None:
        p = look.patch
        r = math.ceil(max(p.axes)) + 2
        x0, y0 = max(0, round(p.centre[0]) - r), max(0, round(p.centre[1]) - r)
        box = image[y0 : y0 + 2 * r + 1, x0 : x0 + 2 * r + 1]
        mask = np.zeros(box.shape[:2], np.uint8)
        cv2.ellipse(mask, (round(p.centre[0]) - x0, round(p.centre[1]) - y0), (round(p.axes[0]), round(p.axes[1])),
                    p.angle, 0, 360, 255, -1, cv2.LINE_AA)
        mask[box.min(axis=2) < 200] = 0  # only over bare (white) table: the arm hides it
        alpha = (mask.astype(np.float32) / 255.0)[..., None]
        box[...] = (box * (1 - alpha) + np.array(p.bgr, np.float32) * alpha).astype(np.uint8)
    if look.dropout:
        cv2.circle(image, (round(look.obj[0]), round(look.obj[1])), round(ball_r + 4), ARM_GREY, -1, cv2.LINE_AA)
    if blur > 0:
        image = cv2.GaussianBlur(image, (0, 0), blur)
    if gain != 1.0:  # exposure: the white table below saturation, so the noise is not clipped there
        image = cv2.convertScaleAbs(image, alpha=gain)
    if noise > 0:
        cv2.setRNGSeed(seed % (2**31 - 1))
        n = np.empty(image.shape, np.int16)
        cv2.randn(n, (0.0, 0.0, 0.0), (noise, noise, noise))  # a scalar would noise channel 0 only
        image = cv2.add(image.astype(np.int16), n, dtype=cv2.CV_8U)
    if quality is not None:
        image = cv2.imdecode(cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])[1], cv2.IMREAD_COLOR)
    return image


# --- the methods -----------------------------------------------------------------------------


def _centre(blob: Blob | None) -> Px | None:
    return None if blob is None else blob.centre


class SingleFrame:
    name = "single-frame"

    def __init__(self, params: VisionParams) -> None:
        self.params = params

    def reset(self) -> None:
        pass

    def __call__(self, image: np.ndarray) -> tuple[Px | None, Px | None, tuple[bool, bool]]:
        d = detect(image, self.params)
        return _centre(d.hand), _centre(d.object), (False, False)


class Kalman:
    def __init__(self, params: VisionParams, name: str = "kalman") -> None:
        self.name = name
        self.vision = Vision(params)

    def reset(self) -> None:
        self.vision.reset()

    def __call__(self, image: np.ndarray) -> tuple[Px | None, Px | None, tuple[bool, bool]]:
        p = self.vision.observe(image)
        return p.hand_px, p.object_px, (bool(p.hand and p.hand.started), bool(p.object and p.object.started))


class SearchRegion:
    """Benchmark-only: choose among all regions by a predicted position, then (optionally) filter."""

    def __init__(self, params: VisionParams, filtered: bool) -> None:
        self.name = "kalman+search" if filtered else "last-pos search"
        self.params = params
        self.filtered = filtered
        self.segmenter = Segmenter(params)
        self.tracks = {n: BlobTrack(params.gate_px, params.process_noise_px, params.measurement_noise_px,
                                    params.coast_frames) for n in ("hand", "object")}
        self.last: dict[str, Estimate | Px | None] = {"hand": None, "object": None}
        self.unseen = {"hand": 0, "object": 0}

    def reset(self) -> None:
        for track in self.tracks.values():
            track.reset()
        self.last = {"hand": None, "object": None}
        self.unseen = {"hand": 0, "object": 0}

    def _guess(self, name: str) -> Px | None:
        last = self.last[name]
        if isinstance(last, Estimate):  # constant-velocity prediction, F with dt = 1
            return (last.position[0] + last.velocity[0], last.position[1] + last.velocity[1])
        return last

    def _pick(self, found: list[Blob], guess: Px | None) -> Blob | None:
        if not found:
            return None
        if guess is not None:
            near = min(found, key=lambda b: math.dist(b.centre, guess))
            if math.dist(near.centre, guess) <= self.params.gate_px:
                return near
        return found[0]  # largest

    def __call__(self, image: np.ndarray) -> tuple[Px | None, Px | None, tuple[bool, bool]]:
        masks = self.segmenter.masks(image)
        out, started = [], []
        for name, mask in (("hand", masks.hand), ("object", masks.object)):
            blob = self._pick(regions(mask, self.params.min_area_px), self._guess(name))
            if self.filtered:
                est = self.tracks[name].update(_centre(blob))
                self.last[name] = est
                out.append(None if est is None else est.position)
                started.append(bool(est and est.started))
            else:
                self.unseen[name] = 0 if blob is not None else self.unseen[name] + 1
                if blob is not None:
                    self.last[name] = blob.centre
                held = self.last[name] if self.unseen[name] <= self.params.coast_frames else None
                out.append(blob.centre if blob is not None else held)
                started.append(False)
        return out[0], out[1], (started[0], started[1])


def methods(params: VisionParams) -> list:
    smooth = dataclasses.replace(params, measurement_noise_px=3.0, process_noise_px=1.0)
    return [SingleFrame(params), Kalman(params), Kalman(smooth, "kalman smooth"),
            SearchRegion(params, filtered=True), SearchRegion(params, filtered=False)]


# --- scoring ---------------------------------------------------------------------------------


def cover(before_obj: Px | None, hand: Px | None, obj: Px | None, ball_r: float, threshold: float) -> bool:
    """`vision.check_cover` on positions: captured (the object vanished and the hand is within
    the ball's radius + delta_cover of where it was) or close (hand within delta_cover)."""
    if obj is None:
        return before_obj is not None and hand is not None and math.dist(hand, before_obj) <= ball_r + threshold
    return hand is not None and math.dist(hand, obj) < threshold


@dataclass
class Tally:
    errors: list[float] = field(default_factory=list)
    n: int = 0
    missed: int = 0
    wrong: int = 0
    patch_frames: int = 0
    distracted: int = 0
    restarts: int = 0

    def add(self, err: float | None, threshold: float, distracted: bool | None, restarted: bool) -> None:
        self.n += 1
        self.restarts += restarted
        if err is None:
            self.missed += 1
        else:
            self.errors.append(err)
            self.wrong += err > threshold
        if distracted is not None:
            self.patch_frames += 1
            self.distracted += distracted

    def row(self) -> str:
        e = np.array(self.errors) if self.errors else np.array([np.nan])
        pct = lambda k, n: f"{100.0 * k / n:6.1f}" if n else "     -"  # noqa: E731
        return (f"{self.n:5d} {pct(self.missed, self.n)} {np.mean(e):7.2f} {np.percentile(e, 95):7.2f} "
                f"{pct(self.wrong, self.n)} {pct(self.distracted, self.patch_frames)} {pct(self.restarts, self.n)}")


HEADER = f"{'n':>5} {'miss%':>6} {'mean':>7} {'p95':>7} {'>dc%':>6} {'distr%':>6} {'rst%':>6}"


def motion_table(streams: dict[str, list[Look]], gate: float) -> None:
    print("\nFrame-to-frame motion of the TRUE fingertip between consecutive looks (px), and how well a\n"
          "constant-velocity (CV) or a zero-velocity (ZV, 'it stays put') guess predicts the next look:")
    print(f"{'stream':<9} {'looks':>5} {'med':>6} {'p95':>6} {'max':>6} {'>gate%':>7} {'>0.5px%':>7} "
          f"{'CV med':>7} {'CV p95':>7} {'ZV med':>7} {'ZV p95':>7} {'obj jumps%':>10}")
    for name, looks in streams.items():
        hand = np.array([lk.hand for lk in looks])
        step = np.linalg.norm(np.diff(hand, axis=0), axis=1)
        cv = np.linalg.norm(hand[2:] - (2 * hand[1:-1] - hand[:-2]), axis=1)
        zv = step[1:]
        jumps = [lk.obj is not None and prev.obj is not None and np.linalg.norm(lk.obj - prev.obj) > 0.5
                 for prev, lk in itertools.pairwise(looks)]
        print(f"{name:<9} {len(looks):5d} {np.median(step):6.1f} {np.percentile(step, 95):6.1f} {step.max():6.1f} "
              f"{100 * np.mean(step > gate):7.1f} {100 * np.mean(step > 0.5):7.1f} {np.median(cv):7.1f} "
              f"{np.percentile(cv, 95):7.1f} {np.median(zv):7.1f} {np.percentile(zv, 95):7.1f} "
              f"{100 * np.mean(jumps):10.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=2014)
    ap.add_argument("--episodes", type=int, default=16, help="attempt episodes (12 steps each)")
    ap.add_argument("--placements", type=int, default=100, help="reach placements")
    ap.add_argument("--video-frames", type=int, default=300)
    ap.add_argument("--no-reset", action="store_true",
                    help="do not reset the stateful methods when the demonstrator places the object")
    args = ap.parse_args()
    t0 = time.perf_counter()

    cfg = load(None)
    spec = robot_spec(cfg)
    params = vision_params(cfg)
    options = cfg.backend_options
    robot = open_robot("sim", spec, options)
    try:
        robot.arm.configure()
        robot.arm.activate()
        robot.camera.configure()
        world = robot.extras["world"]
        sim = Sim(robot, spec, world, params, np.random.default_rng([args.seed, 1]), np.array(spec.rest_pose))
        ball_r = options.object_radius_m * world.view.pixels_per_metre(options.object_radius_m)
        recorded = {
            "attempts": attempts_stream(sim, args.episodes, 12),
            "reaches": reaches_stream(sim, args.placements),
            "video": video_stream(sim, args.video_frames),
        }
    finally:
        robot.close()
    t_render = time.perf_counter() - t0
    width, height = spec.camera.width, spec.camera.height
    fault_rng = np.random.default_rng([args.seed, 2])
    for looks, segments in recorded.values():
        draw_faults(looks, segments, ball_r, fault_rng, width, height)
    streams = {name: looks for name, (looks, _) in recorded.items()}

    threshold = params.cover_threshold_px
    # keys: (stream, condition, method, target, class), class = seen/kind breakdowns
    tallies: dict[tuple, Tally] = defaultdict(Tally)
    times: dict[str, list[float]] = defaultdict(list)
    hidden: dict[tuple, list] = defaultdict(list)  # (stream, method) -> [reported?, err, took patch?]
    covers: dict[str, list[tuple[bool, bool, bool]]] = defaultdict(list)  # method -> (reference, decided, patch?)
    before_obj: dict[str, Px | None] = {}
    names: list[str] = []
    for ci, (cond, gain, noise, blur, quality) in enumerate(CONDITIONS):
        for si, (sname, looks) in enumerate(streams.items()):
            ms = methods(params)
            names = [m.name for m in ms]
            for fi, lk in enumerate(looks):
                image = corrupt(lk, ball_r, gain, noise, blur, quality,
                                seed=(args.seed * 7919 + ci) * 100_003 + si * 10_007 + fi)
                if lk.placed and not args.no_reset:
                    for m in ms:
                        m.reset()
                if lk.role == "before":
                    before_clean, before_patch = lk.obj_clean, lk.patch is not None
                for m in ms[fi % len(ms):] + ms[: fi % len(ms)]:  # rotated: no method always runs first
                    start = time.perf_counter_ns()
                    hand, obj, (h_started, o_started) = m(image)
                    elapsed = (time.perf_counter_ns() - start) / 1e6
                    if ci > 0:
                        times[m.name].append(elapsed)
                    if lk.role == "before":
                        before_obj[m.name] = obj
                    elif lk.role == "after" and ci > 0:
                        reference = cover(before_clean, lk.hand_clean, lk.obj_clean, ball_r, threshold)
                        decided = cover(before_obj[m.name], hand, obj, ball_r, threshold)
                        covers[m.name].append((reference, decided, before_patch or lk.patch is not None))
                    h_err = None if hand is None else math.dist(hand, lk.hand)
                    tallies[(sname, cond, m.name, "hand", "all")].add(h_err, threshold, None, h_started)
                    if lk.seen != "none" and lk.scored_obj in ("visible", "none") and lk.patch is None:
                        tallies[(sname, cond, m.name, "hand", "nopatch")].add(h_err, threshold, None, h_started)
                    if lk.obj is None:
                        continue
                    o_err = None if obj is None else math.dist(obj, lk.obj)
                    took = None
                    if lk.patch is not None:
                        took = obj is not None and math.dist(obj, lk.patch.centre) < math.dist(obj, lk.obj)
                    if lk.scored_obj == "visible":
                        for cls in ("all", f"kind={lk.kind}") + (("nopatch",) if lk.patch is None else ()):
                            tallies[(sname, cond, m.name, "object", cls)].add(o_err, threshold, took, o_started)
                    elif ci > 0:
                        hidden[(sname, m.name, lk.scored_obj)].append((obj is not None, o_err, bool(took)))
    t_total = time.perf_counter() - t0

    def pooled(stream: str | None, method: str, target: str, cls: str, conds: list[str]) -> Tally:
        out = Tally()
        for (s, c, m, t, k), tally in tallies.items():
            if (stream is None or s == stream) and c in conds and m == method and t == target and k == cls:
                out.errors += tally.errors
                for attr in ("n", "missed", "wrong", "patch_frames", "distracted", "restarts"):
                    setattr(out, attr, getattr(out, attr) + getattr(tally, attr))
        return out

    noisy = [c[0] for c in CONDITIONS[1:]]
    print(f"bench_tracking: seed {args.seed}, {sum(map(len, streams.values()))} looks per condition "
          f"({', '.join(f'{k} {len(v)}' for k, v in streams.items())}), object ball radius {ball_r:.1f} px, "
          f"delta_cover {threshold:g} px, gate {params.gate_px:g} px")
    motion_table(streams, params.gate_px)
    for target, title in (("object", "OBJECT (visible looks)"), ("hand", "FINGERTIP (all looks)")):
        print(f"\n{title}, pooled over the {len(noisy)} noisy conditions; error vs truth, px; rst% = looks where the\n"
              "track (re)started: first sight, after the reset at a placement, or a jump past the gate")
        print(f"{'stream':<9} {'method':<16} {HEADER} {'ms':>6}")
        for sname in streams:
            for name in names:
                t = pooled(sname, name, target, "all", noisy)
                print(f"{sname:<9} {name:<16} {t.row()} {np.median(times[name]):6.2f}")
            print()

    print("OBJECT >dc% (error > delta_cover, or distractor-taken share in brackets) by noise level, all streams:")
    print(f"{'method':<16} " + " ".join(f"{c[0]:>16}" for c in CONDITIONS))
    for name in names:
        cells = []
        for c in CONDITIONS:
            t = pooled(None, name, "object", "all", [c[0]])
            cells.append(f"{100 * t.wrong / t.n:6.1f} [{100 * t.distracted / max(1, t.patch_frames):5.1f}]")
        print(f"{name:<16} " + " ".join(f"{c:>16}" for c in cells))

    print("\nNOISE ALONE: mean error (px) on visible looks with no patch in view, all streams; object | fingertip")
    print(f"{'method':<16} " + " ".join(f"{c[0]:>16}" for c in CONDITIONS))
    for name in names:
        cells = []
        for c in CONDITIONS:
            o, h = (pooled(None, name, t, "nopatch", [c[0]]) for t in ("object", "hand"))
            cells.append(f"{np.mean(o.errors):6.2f} |{np.mean(h.errors):6.2f}")
        print(f"{name:<16} " + " ".join(f"{c:>16}" for c in cells))

    print("\nOBJECT >dc% by distractor kind of the segment, noisy conditions, per stream:")
    print(f"{'method':<16} " + " ".join(f"{s[:3]}:{k:<6}" for s in streams for k in KINDS))
    for name in names:
        cells = [pooled(s, name, "object", f"kind={k}", noisy) for s in streams for k in KINDS]
        print(f"{name:<16} " + " ".join(f"{100 * t.wrong / t.n if t.n else float('nan'):10.1f}" for t in cells))

    print("\nOBJECT not (wholly) visible, noisy conditions. partly: the arm over part of it (clean centroid > 2 px\n"
          "off); hidden: the arm (mostly the fingertip after a good reach) hides it all; dropout: painted over.\n"
          "rep% = a position is reported (after a capture the run's check_cover WANTS none: the object\n"
          "vanishing under the hand is how a capture is seen); err = distance of the report to the true centre;\n"
          "distr% = share of these looks where the patch was reported")
    print(f"{'stream':<9} {'method':<16} {'class':<7} {'n':>5} {'rep%':>6} {'mean':>7} {'>dc%':>6} {'distr%':>6}")
    for (sname, name, cls), rows in sorted(hidden.items(), key=lambda kv: (kv[0][0], kv[0][2], names.index(kv[0][1]))):
        rep = [r for r in rows if r[0]]
        errs = [r[1] for r in rep]
        print(f"{sname:<9} {name:<16} {cls:<7} {len(rows):5d} {100 * len(rep) / len(rows):6.1f} "
              f"{np.mean(errs) if errs else float('nan'):7.2f} "
              f"{100 * np.mean([e > threshold for e in errs]) if errs else float('nan'):6.1f} "
              f"{100 * np.mean([r[2] for r in rows]):6.1f}")
    print("\nCOVER DECISION of each reach (check_cover on the before/after looks, as Experiment._reach), noisy\n"
          "conditions, against the decision the run makes on the pristine frames (no faults, no patch):")
    print("(false cov% of the reference's non-covers, lost cov% of its covers; 'no patch' = pairs without a patch)")
    print(f"{'method':<16} {'pairs':>5} {'ref cov%':>8} {'agree%':>7} {'false cov%':>10} {'lost cov%':>9} "
          f"{'| no patch:':>11} {'pairs':>5} {'agree%':>7} {'false cov%':>10} {'lost cov%':>9}")
    for name in names:
        cells = []
        for pairs in (covers[name], [c for c in covers[name] if not c[2]]):
            ref = sum(r for r, _, _ in pairs)
            false = sum(d and not r for r, d, _ in pairs)
            lost = sum(r and not d for r, d, _ in pairs)
            cells.append((len(pairs), 100 * ref / len(pairs), 100 * np.mean([r == d for r, d, _ in pairs]),
                          100 * false / max(1, len(pairs) - ref), 100 * lost / max(1, ref)))
        (n, rc, ag, fc, lc), (n2, _, ag2, fc2, lc2) = cells
        print(f"{name:<16} {n:5d} {rc:8.1f} {ag:7.1f} {fc:10.1f} {lc:9.1f} {'|':>11} {n2:5d} {ag2:7.1f} "
              f"{fc2:10.1f} {lc2:9.1f}")
    print(f"\nrendering {t_render:.1f} s, total {t_total:.1f} s")


if __name__ == "__main__":
    main()
