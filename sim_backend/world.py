"""The simulated world: table, backplane, arm, object ball, overhead camera, and time.

Each world owns its own PyBullet client (DIRECT, no GUI), so several can coexist in one
process; every PyBullet call names that client. Table frame = PyBullet world frame: metres,
origin on the table top under the shoulder axis, z up.
"""

from __future__ import annotations

import dataclasses
import math
import random
from collections.abc import Callable
from typing import Any

import numpy as np
import pybullet

from hal.geometry import PointingCriterion, forward
from hal.registry import RobotSpec
from hal.spec import ArmSpec, JointLimits
from sim_backend import scene_colours
from sim_backend.arm_body import ArmBody
from sim_backend.options import Options
from sim_backend.render import Box, Pieces, TiledRenderer, Window
from sim_backend.targets import out_of_reach_points, reachable_points
from sim_backend.view import CameraView

GRAVITY = -9.81
TABLE_THICKNESS = 0.02
TABLE_OVERSIZE = 1.5  # the table reaches past the image edges, so no background shows
BACKPLANE_THICKNESS = 0.01
BACKPLANE_RISE = 0.05  # above the arm's plane
BACKPLANE_GAP = 0.01  # between the plane and the nearest place the fingertip ball can be
HIDDEN = (0.0, 0.0, -10.0)  # below the table and beyond the far plane: out of every image
# Pixels added around a ball's projected disc for its window: perspective stretches a
# sphere off the axis into an ellipse a few percent longer (tests/sim_backend/test_render_*).
BALL_MARGIN_PX = 3.0
BALL_STRETCH = 1.1
ARM_MARGIN_PX = 2.0  # around a shape's projected box: the pixels the rasteriser shades at its edges
# The camera, the table and the backplane are placed for the arm as built, as in a lab: a
# calibration narrows the limits and moves the eye in the spec a world is given, and a real
# camera does not move when one calibrates. So the framing shows at least the paper's joint
# ranges (no calibration of the default arm leaves them; a configured arm that goes beyond
# them is framed on its own) and the pointing targets seen from the sim robot's head, one
# arm length from the shoulder, where the default and the other-arm configs put the eye.
FRAMED_LIMITS_DEG = ((30.0, 110.0), (60.0, 180.0))


def framed_arm(arm: ArmSpec) -> tuple[ArmSpec, PointingCriterion]:
    """The arm and the eye the camera is framed for: only the arm's build (links, plane) and
    its configured range where wider than the paper's, never a calibrated value."""
    limits = tuple(JointLimits(min(lim.lower, math.radians(lo)), max(lim.upper, math.radians(hi)))
                   for lim, (lo, hi) in zip(arm.limits, FRAMED_LIMITS_DEG))
    framed = dataclasses.replace(arm, limits=limits)
    head = PointingCriterion(framed, eye_offset=float(sum(arm.link_lengths)), angle_tolerance=0.0,
                             straight_tolerance=0.0)
    return framed, head


class TickFaults:
    """Device faults staged at a run's tick (`[sim] fail_camera_at_tick`, `fail_arm_at_tick`).

    The runner tells the world each tick as it starts (`SimWorld.at_tick`). A fault fires
    from its tick on, but only in a session that started before that tick: the run it
    stopped resumes at that tick (or later) and goes on past it. `on_arm_failure` callbacks
    run once, when the arm's fault fires (an emulated line goes silent); `on_fresh_noise`
    callbacks reseed an emulated line's faults from the system's entropy."""

    def __init__(self, camera_at: int | None, arm_at: int | None) -> None:
        self.camera_at, self.arm_at = camera_at, arm_at
        self.first_tick: int | None = None
        self.tick: int | None = None
        self.on_arm_failure: list[Callable[[], None]] = []
        self.on_fresh_noise: list[Callable[[int], None]] = []
        self._arm_fired = False

    def fresh_noise(self) -> None:
        for reseed in self.on_fresh_noise:
            reseed(random.SystemRandom().getrandbits(32))

    def at_tick(self, tick: int) -> None:
        if self.first_tick is None:
            self.first_tick = tick
        self.tick = tick
        if self.arm_failed and not self._arm_fired:
            self._arm_fired = True
            for callback in self.on_arm_failure:
                callback()

    def _due(self, at: int | None) -> bool:
        return (at is not None and self.first_tick is not None and self.tick is not None
                and self.first_tick < at <= self.tick)

    @property
    def camera_failed(self) -> bool:
        return self._due(self.camera_at)

    @property
    def arm_failed(self) -> bool:
        return self._due(self.arm_at)


class SimWorld:
    """A world built from a RobotSpec and the sim options; implements hal.truth.GroundTruth."""

    def __init__(self, spec: RobotSpec, options: Options) -> None:
        self.spec = spec
        self.options = options
        self.physics_hz = options.physics_hz
        self.client = pybullet.connect(pybullet.DIRECT)
        self._steps = 0
        self._object_present = False
        self.faults = TickFaults(options.fail_camera_at_tick, options.fail_arm_at_tick)
        # The last image rendered (the tiles it rendered), whether it was whole, and the scene it showed (`_scene`).
        self._last: tuple[tuple[float, ...], bool, Pieces, tuple[Window, ...]] | None = None
        try:
            self._build()
        except Exception:
            pybullet.disconnect(physicsClientId=self.client)
            raise

    # --- construction ----------------------------------------------------------------
    def _build(self) -> None:
        spec, opts, c = self.spec, self.options, self.client
        pybullet.setGravity(0.0, 0.0, GRAVITY, physicsClientId=c)
        pybullet.setTimeStep(1.0 / self.physics_hz, physicsClientId=c)
        arm, head = framed_arm(spec.arm)
        reach = reachable_points(arm)
        targets = out_of_reach_points(head, opts.out_of_reach_m)
        framed = [
            (reach, spec.arm.plane_height, opts.fingertip_radius_m),
            (np.zeros(2), 0.0, 0.0),  # the shoulder
            (targets, opts.object_radius_m, opts.object_radius_m),
        ]
        self.view = CameraView.fit(
            framed, opts.view_margin_m, opts.camera_height_m, spec.camera.width, spec.camera.height
        )
        half_h = self.view.height / self.view.pixels_per_metre() / 2
        half_w = self.view.width / self.view.pixels_per_metre() / 2
        cx, cy = self.view.centre
        # The table shows through the renderer's clear colour, not through its own faces.
        # TinyRenderer clears to white, and the white top lit from straight above (ambient +
        # diffuse = 1) renders pure white as well, so drawing it changes no pixel but costs
        # ~50 ms per 640x480 frame, every pixel through the software shader. Alpha 0 makes
        # TinyRenderer skip the faces (a body without any visual shape would get its collision
        # box drawn in grey). tests/sim_backend checks that bare table pixels are white.
        self.table = self._box((half_w * TABLE_OVERSIZE, half_h * TABLE_OVERSIZE, TABLE_THICKNESS / 2),
                               (cx, cy, -TABLE_THICKNESS / 2), scene_colours.TABLE_RGBA[:3] + (0.0,))
        # The backplane stands behind everything the fingertip ball can reach.
        front = min(0.0, float(reach[:, 1].min())) - opts.fingertip_radius_m - BACKPLANE_GAP
        top = arm.plane_height + BACKPLANE_RISE
        self.backplane_front_y = front
        self.backplane = self._box((half_w * TABLE_OVERSIZE, BACKPLANE_THICKNESS / 2, top / 2),
                                   (cx, front - BACKPLANE_THICKNESS / 2, top / 2), scene_colours.BACKPLANE_RGBA)
        self.renderer = TiledRenderer(c, self.view)
        self.renderer.keep_background()  # before the arm and the object exist
        self.arm = ArmBody(c, spec.arm, opts.fingertip_radius_m, spec.rest_pose, opts.motor_force_n_m)
        r = opts.object_radius_m
        # Static: nothing in the world pushes the object (the arm has no collision shapes),
        # so it stays exactly where the demonstrator put it, and costs no contact solving.
        self.object = pybullet.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=pybullet.createCollisionShape(
                pybullet.GEOM_SPHERE, radius=r, physicsClientId=c),
            baseVisualShapeIndex=pybullet.createVisualShape(
                pybullet.GEOM_SPHERE, radius=r, rgbaColor=scene_colours.OBJECT_RGBA, physicsClientId=c
            ),
            basePosition=HIDDEN,
            physicsClientId=c,
        )

    def _box(self, half: tuple[float, float, float], centre: tuple[float, float, float],
             rgba: tuple[float, ...]) -> int:
        """A static box."""
        c = self.client
        return pybullet.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=pybullet.createCollisionShape(
                pybullet.GEOM_BOX, halfExtents=half, physicsClientId=c),
            baseVisualShapeIndex=pybullet.createVisualShape(
                pybullet.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=c),
            basePosition=centre,
            physicsClientId=c,
        )

    # --- time --------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated seconds since the world was built; counted in steps, so never drifts."""
        return self._steps / self.physics_hz

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            pybullet.stepSimulation(physicsClientId=self.client)
        self._steps += n

    def at_tick(self, tick: int) -> None:
        """The run's tick as it starts (hal.truth.FaultDrills), for the staged faults."""
        self.faults.at_tick(tick)

    def fresh_noise(self) -> None:
        """The emulated lines' noise from fresh seeds (hal.truth.FaultDrills)."""
        self.faults.fresh_noise()

    # --- ground truth ----------------------------------------------------------------------
    @property
    def fingertip_height(self) -> float:
        return self.spec.arm.plane_height

    @property
    def object_height(self) -> float:
        """Height of the object ball's centre: it rests on the table."""
        return self.options.object_radius_m

    def place_object(self, xy: np.ndarray) -> None:
        x, y = (float(v) for v in np.asarray(xy, dtype=float))
        pybullet.resetBasePositionAndOrientation(
            self.object, [x, y, self.object_height], [0, 0, 0, 1], physicsClientId=self.client
        )
        self._object_present = True

    def remove_object(self) -> None:
        pybullet.resetBasePositionAndOrientation(
            self.object, HIDDEN, [0, 0, 0, 1], physicsClientId=self.client)
        self._object_present = False

    def object_xy(self) -> np.ndarray | None:
        if not self._object_present:
            return None
        position, _ = pybullet.getBasePositionAndOrientation(self.object, physicsClientId=self.client)
        return np.array(position[:2])

    def fingertip_xy(self) -> np.ndarray:
        return self.arm.fingertip()[:2]

    def fingertip_px(self) -> np.ndarray:
        return self.project(self.fingertip_xy(), self.fingertip_height)

    def object_px(self) -> np.ndarray | None:
        xy = self.object_xy()
        return None if xy is None else self.project(xy, self.object_height)

    def rest_hand_xy(self) -> np.ndarray:
        return forward(self.spec.arm, np.array(self.spec.rest_pose))

    # --- snapshots (the world's part of hal.truth.Resumable) ----------------------------
    def snapshot(self) -> dict[str, Any]:
        """Simulated time, every joint, the motors' set-points and the object: JSON-able."""
        return {
            "steps": self._steps,
            "joints": {name: list(qv) for name, qv in self.arm.joint_states().items()},
            "targets": [float(v) for v in self.arm.targets],
            "object": None if (xy := self.object_xy()) is None else [float(v) for v in xy],
        }

    def restore(self, snapshot: dict[str, Any]) -> None:
        self.arm.set_joint_states({k: (float(q), float(v)) for k, (q, v) in snapshot["joints"].items()},
                                  np.array(snapshot["targets"], dtype=float))
        self._steps = int(snapshot["steps"])
        if snapshot["object"] is None:
            self.remove_object()
        else:
            self.place_object(np.array(snapshot["object"], dtype=float))

    # --- camera ------------------------------------------------------------------------
    def project(self, xy: np.ndarray, height: float = 0.0) -> np.ndarray:
        p = np.asarray(xy, dtype=float)
        xyz = np.concatenate([p, np.full(p.shape[:-1] + (1,), float(height))], axis=-1)
        return self.view.project(xyz)

    def in_view(self, xy: np.ndarray, height: float = 0.0, radius: float = 0.0) -> bool:
        """Whether a ball of `radius` centred `height` above the table at `xy` is wholly in the
        image (for every row of `xy`)."""
        radius_px = radius * self.view.pixels_per_metre(height + radius)
        return self.view.contains(self.project(xy, height), radius_px)

    def render(self) -> np.ndarray:
        """The camera image now, BGR uint8 of the camera spec's size, every pixel as a one-piece
        render gives it: the tiles under the arm's shapes and the object are rendered, and the
        others are the background, which is all that a render shows there."""
        return self._image(whole=True)[0]

    def render_coloured(self) -> np.ndarray:
        """The camera image now wherever it is not grey (R = G = B): only the tiles under the
        fingertip and object balls are rendered, the others are the table and backplane
        without the arm. For whoever selects only coloured pixels (hal.camera, `whole`)."""
        return self._image(whole=False)[0]

    def render_marked(self, whole: bool) -> tuple[np.ndarray, tuple[Window, ...]]:
        """`render()` (`whole`) or `render_coloured()`, with the boxes outside which the
        image is grey (`hal.types.Frame.coloured`): the tiles under the coloured balls."""
        return self._image(whole)

    def _image(self, whole: bool) -> tuple[np.ndarray, tuple[Window, ...]]:
        # The renderer is deterministic: a scene that did not change since the last render
        # (the attempt's look before a move repeats the look after the last one) gives the
        # same pixels, so they are not rendered again. A whole image serves either request.
        # Kept as its rendered tiles, not as a frame: the image rendered is the caller's, and a
        # repeat is composed afresh (one frame-sized copy a look instead of two).
        scene = self._scene()
        if self._last is not None and self._last[0] == scene and (self._last[1] or not whole):
            return self.renderer.compose(self._last[2]), self._last[3]
        balls = self._ball_boxes()
        image, pieces = self.renderer.rendered_around(balls + (self._arm_boxes() if whole else []))
        # Only the balls are coloured: every other pixel, rendered or background, is grey.
        coloured = self.renderer.windows(balls)
        self._last = (scene, whole, pieces, coloured)
        return image, coloured

    def _scene(self) -> tuple[float, ...]:
        """What the image depends on: every joint's position (the arm's base is fixed) and
        the object's place; the camera, the table and the backplane never move."""
        joints = pybullet.getJointStates(self.arm.body, list(self.arm.joint_indices.values()),
                                         physicsClientId=self.client)
        position, _ = pybullet.getBasePositionAndOrientation(self.object, physicsClientId=self.client)
        return (*(float(s[0]) for s in joints), *position)

    def _ball_boxes(self) -> list[Box]:
        """Pixel boxes that hold each coloured ball's whole image."""
        balls = [(self.fingertip_xy(), self.fingertip_height, self.options.fingertip_radius_m)]
        if (xy := self.object_xy()) is not None:
            balls.append((xy, self.object_height, self.options.object_radius_m))
        boxes = []
        for centre, height, radius in balls:
            u, v = self.project(centre, height)
            r = radius * self.view.pixels_per_metre(height + radius) * BALL_STRETCH + BALL_MARGIN_PX
            boxes.append((math.floor(u - r), math.floor(v - r), math.ceil(u + r), math.ceil(v + r)))
        return boxes

    def _arm_boxes(self) -> list[Box]:
        """Pixel boxes that hold each of the arm's shapes (its rods, the post, the ball)."""
        boxes = []
        for corners in self.arm.visual_corners():
            uv = self.view.project(corners)
            (u0, v0), (u1, v1) = uv.min(axis=0) - ARM_MARGIN_PX, uv.max(axis=0) + ARM_MARGIN_PX
            boxes.append((math.floor(u0), math.floor(v0), math.ceil(u1), math.ceil(v1)))
        return boxes

    def close(self) -> None:
        if self.client is not None and pybullet.isConnected(physicsClientId=self.client):
            pybullet.disconnect(physicsClientId=self.client)
        self.client = None

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
