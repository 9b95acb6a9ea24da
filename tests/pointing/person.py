"""A person at the keyboard, played through a pseudo-terminal (pexpect) for a whole session.

It knows what a person at the lab's table knows and nothing of the simulator: it reads the
terminal, looks at the camera's latest frame the terminal names (its own colour thresholds,
plain OpenCV, not our vision), and judges pointing with its own geometry from the calibration
file the wizard wrote (the workspace fit and the eye) and the lens height it measured with a
tape. It types `p` when its judgement says the arm points, Enter otherwise, and Enter to
every placement, as a person who did what they were asked would.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pexpect

# The balls as a person's own threshold would pick them out (OpenCV hue 0-180).
ORANGE = ((8, 120, 90), (22, 255, 255))
PINK = ((150, 90, 90), (176, 255, 255))

PROMPTS = [
    re.compile(rb"The arm stopped at J1 (-?[\d.]+)\xc2\xb0, J2 (-?[\d.]+)\xc2\xb0\. Is it pointing"),
    re.compile(rb"Move the object under the robot's hand now"),
    re.compile(rb"latest frame is kept in (\S+) \("),
    re.compile(rb"then press Enter\."),
    pexpect.EOF,
]
ATTEMPT, HANDOVER, VIEW, ENTER, END = range(len(PROMPTS))


@dataclass(frozen=True)
class Eyesight:
    """What the person knows of the set-up: the calibration's fit and eye, the lens they measured."""

    plane_to_image: np.ndarray
    eye_offset_m: float
    lens_height_m: float
    plane_height_m: float
    object_height_m: float
    image_px: tuple[int, int]
    j2_upper_deg: float = 180.0
    straight_deg: float = 5.0
    angle_deg: float = 3.0

    @classmethod
    def of(cls, calibration: Path, **kwargs: float) -> Eyesight:
        cal = tomllib.loads(calibration.read_text())
        return cls(np.array(cal["workspace"]["plane_to_image"], dtype=float), float(cal["eye"]["offset_m"]),
                   image_px=(int(cal["camera"]["width_px"]), int(cal["camera"]["height_px"])), **kwargs)

    def table(self, px: np.ndarray, height_m: float) -> np.ndarray:
        """The table point (m) under a thing seen at `px` that is `height_m` above the table."""
        inverse = np.linalg.inv(self.plane_to_image)
        crossing = cv2.perspectiveTransform(np.asarray(px, float).reshape(1, 1, 2), inverse).ravel()
        centre = np.array(self.image_px, float) / 2
        under = cv2.perspectiveTransform(centre.reshape(1, 1, 2), inverse).ravel()
        k = (self.lens_height_m - self.plane_height_m) / (self.lens_height_m - height_m)
        return under + (crossing - under) / k

    def points(self, frame: np.ndarray, j2_deg: float) -> bool:
        hand, obj = (_blob(frame, colours) for colours in (ORANGE, PINK))
        if hand is None or obj is None or j2_deg < self.j2_upper_deg - self.straight_deg:
            return False
        eye = np.array([-self.eye_offset_m, 0.0])
        to_hand = self.table(hand, self.plane_height_m) - eye
        to_obj = self.table(obj, self.object_height_m) - eye
        cos = float(to_hand @ to_obj) / (np.linalg.norm(to_hand) * np.linalg.norm(to_obj))
        angle = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
        return angle <= self.angle_deg and np.linalg.norm(to_hand) < np.linalg.norm(to_obj)


def _blob(frame: np.ndarray, colours: tuple[tuple[int, int, int], tuple[int, int, int]]) -> np.ndarray | None:
    mask = cv2.inRange(cv2.cvtColor(frame, cv2.COLOR_BGR2HSV), *(np.array(c, np.uint8) for c in colours))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    m = cv2.moments(max(contours, key=cv2.contourArea))
    return None if m["m00"] == 0 else np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])


@dataclass
class Session:
    """What the person did, and everything the terminal said."""

    said: bytearray = field(default_factory=bytearray)
    enters: int = 0
    attempts: int = 0
    pointed: int = 0
    view: Path | None = None


def play(child: pexpect.spawn, eyes: Eyesight) -> Session:
    """Answer the terminal until the run ends; returns what happened (the run's exit status is
    the child's once this returns). A prompt the person does not know ends in the child's
    own timeout, which the caller sets as a backstop."""
    session = Session()
    while True:
        found = child.expect(PROMPTS)
        session.said += child.before + (child.after if isinstance(child.after, bytes) else b"")
        if found == END:
            return session
        if found == VIEW:
            session.view = Path(child.match.group(1).decode())
        elif found == ATTEMPT:
            session.attempts += 1
            assert session.view is not None, "the terminal never named the camera's view"
            frame = cv2.imread(str(session.view))
            if eyes.points(frame, float(child.match.group(2))):
                session.pointed += 1
                child.sendline("p")
            else:
                child.sendline("")
        else:  # a placement, a handover, an evaluation spot, an object to put in view
            session.enters += 1
            child.sendline("")
