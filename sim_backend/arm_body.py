"""The arm as loaded into one PyBullet client: joints by name, table convention both ways.

Table convention (hal/geometry.py): J1 = urdf q1; J2 is the interior elbow angle and urdf
q2 = pi - J2. Everything above this module speaks the table convention only.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pybullet

from hal.spec import ArmSpec
from sim_backend import urdf

FINGERTIP_LINK = "fingertip"


def to_urdf(joints: np.ndarray) -> np.ndarray:
    return np.array(urdf_of(np.asarray(joints, dtype=float).tolist()))


def urdf_of(j: list[float]) -> tuple[float, float]:
    """`to_urdf` in Python floats (the same values; rad), for the motors' set-points. Raises nothing."""
    return j[0], math.pi - j[1]


def to_table(q: np.ndarray | list[float]) -> np.ndarray:
    return np.array([q[0], math.pi - q[1]])


_CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)


class ArmBody:
    """Position motors on every joint: the two active ones follow set-points, the wrist holds.

    The gains are class attributes so a test can try others. With kd = 1 PyBullet's position
    motor asks for a joint velocity of kp * error / dt, capped at `max_velocity`: kp = 0.5
    halves the error every physics step, so the arm trails the safety layer's 90 deg/s ramp
    by well under a degree and settles within 0.5 deg a few steps after the ramp ends.
    """

    position_gain = 0.5
    velocity_gain = 1.0
    max_velocity = math.radians(360.0)  # the servos' own top speed, above any sane rate limit

    def __init__(
        self,
        client: int,
        spec: ArmSpec,
        fingertip_radius: float,
        start: tuple[float, float],
        motor_force: float,
    ) -> None:
        self.client = client
        self.spec = spec
        self.motor_force = motor_force
        with tempfile.TemporaryDirectory(prefix="pointing-arm-") as directory:
            path = urdf.write(spec, fingertip_radius, Path(directory))
            # PyBullet reads the whole file at load time and the geometry is primitive,
            # so the rendered URDF need not outlive this block.
            self.body = pybullet.loadURDF(
                str(path),
                basePosition=[0.0, 0.0, spec.plane_height],
                useFixedBase=True,
                physicsClientId=client,
            )
        joints, links = {}, {}
        for index in range(pybullet.getNumJoints(self.body, physicsClientId=client)):
            info = pybullet.getJointInfo(self.body, index, physicsClientId=client)
            joints[info[1].decode()] = index
            links[info[12].decode()] = index
        self.active = [joints[name] for name in spec.joint_names]
        wrist = urdf.wrist_names(spec)
        self.held_names = tuple(spec.held)
        self.held = [joints[name] for name in self.held_names]
        # Spare wrist slots are held at zero and not reported: the spec does not know them.
        self.hold_targets = {joints[name]: spec.held.get(name, 0.0) for name in wrist}
        self.fingertip_link = links[FINGERTIP_LINK]
        self._read_order = self.active + self.held
        self.joint_indices = {name: joints[name] for name in (*spec.joint_names, *wrist)}
        self.targets = np.asarray(start, dtype=float)  # the active motors' set-points
        self.reset(self.targets)

    def reset(self, joints: np.ndarray) -> None:
        """Put the arm at `joints` at once, motors holding there. For creation and tests only:
        afterwards the arm moves through its motors."""
        for index, q in zip(self.active, to_urdf(joints)):
            pybullet.resetJointState(self.body, index, q, 0.0, physicsClientId=self.client)
        for index, q in self.hold_targets.items():
            pybullet.resetJointState(self.body, index, q, 0.0, physicsClientId=self.client)
            self._motor(index, q)
        self.drive(joints)

    def read(self) -> tuple[np.ndarray, dict[str, float]]:
        """Active joints in table convention, and the held joints by name."""
        states = pybullet.getJointStates(self.body, self._read_order, physicsClientId=self.client)
        q = [s[0] for s in states]
        held = dict(zip(self.held_names, q[2:]))
        return to_table(q), held

    def drive(self, joints: np.ndarray) -> None:
        """Send the active joints' motors to `joints` (table convention); does not step."""
        self.targets = np.array(joints, dtype=float)
        for index, q in zip(self.active, urdf_of(self.targets.tolist())):
            self._motor(index, q)

    def joint_states(self) -> dict[str, tuple[float, float]]:
        """Every joint's urdf position and velocity by name, for snapshots."""
        names = list(self.joint_indices)
        states = pybullet.getJointStates(
            self.body, [self.joint_indices[n] for n in names], physicsClientId=self.client
        )
        return {name: (float(s[0]), float(s[1])) for name, s in zip(names, states)}

    def set_joint_states(self, states: dict[str, tuple[float, float]], targets: np.ndarray) -> None:
        """Put every joint back as `joint_states` gave it, motors on `targets` (table convention)."""
        missing = set(self.joint_indices) ^ set(states)
        if missing:
            raise ValueError(f"snapshot joints do not match this arm: {sorted(missing)}")
        for name, (q, v) in states.items():
            pybullet.resetJointState(self.body, self.joint_indices[name], q, v, physicsClientId=self.client)
        self.drive(targets)

    def visual_corners(self) -> np.ndarray:
        """The world corners (n, 8, 3) of the box around each of the arm's visual shapes, as
        they stand now: what the camera can see of the arm lies inside them."""
        corners = []
        for shape in pybullet.getVisualShapeData(self.body, physicsClientId=self.client):
            link, kind, dims, local_pos, local_orn = shape[1], shape[2], shape[3], shape[5], shape[6]
            if link == -1:
                pos, orn = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
            else:
                state = pybullet.getLinkState(self.body, link, computeForwardKinematics=True,
                                              physicsClientId=self.client)
                pos, orn = state[4], state[5]
            centre, turn = pybullet.multiplyTransforms(pos, orn, local_pos, local_orn)
            if kind == pybullet.GEOM_BOX:
                half = np.asarray(dims[:3], dtype=float) / 2
            elif kind == pybullet.GEOM_SPHERE:
                half = np.full(3, float(dims[0]))
            else:  # the template draws boxes and a ball; anything else would need its own bounds
                raise ValueError(f"arm visual shape of pybullet geometry type {kind} has no bounds here")
            rotation = np.array(pybullet.getMatrixFromQuaternion(turn)).reshape(3, 3)
            corners.append(np.asarray(centre) + (_CUBE * half) @ rotation.T)
        return np.array(corners)

    def fingertip(self) -> np.ndarray:
        """World position of the fingertip ball's centre."""
        state = pybullet.getLinkState(
            self.body, self.fingertip_link, computeForwardKinematics=True, physicsClientId=self.client
        )
        return np.array(state[4])

    def _motor(self, index: int, target: float) -> None:
        pybullet.setJointMotorControl2(
            self.body,
            index,
            pybullet.POSITION_CONTROL,
            targetPosition=target,
            targetVelocity=0.0,
            force=self.motor_force,
            positionGain=self.position_gain,
            velocityGain=self.velocity_gain,
            maxVelocity=self.max_velocity,
            physicsClientId=self.client,
        )
