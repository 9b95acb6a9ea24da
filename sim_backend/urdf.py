"""Render the arm's URDF from the template and an ArmSpec, so a different arm is config only."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from string import Template

from hal.spec import ArmSpec
from sim_backend.scene_colours import FINGERTIP_RGBA

TEMPLATE = "arm_template.urdf"
WRIST_SLOTS = 4  # roll, pitch, yaw, roll
# The physics limits sit a little outside the calibrated ones: the safety layer is what
# keeps the arm inside, the URDF limit only stops a runaway.
URDF_LIMIT_SLACK = math.radians(5.0)
EFFORT_N_M = 1000.0
VELOCITY_RAD_S = 20.0
LINK_WIDTH = 0.008  # square rods, thin enough not to hide much of the table
# The lower rod ends this many ball radii before the fingertip's centre: far enough that,
# seen up to ~25 deg off the camera's axis, the rod's end does not overlap the ball.
ROD_GAP_RADII = 1.2


def wrist_names(spec: ArmSpec) -> tuple[str, ...]:
    """Names of the wrist joints: the held joints in their declared order, then spares."""
    held = list(spec.held)
    if len(held) > WRIST_SLOTS:
        raise ValueError(
            f"the simulated arm has {WRIST_SLOTS} wrist joints, but {len(held)} held joints "
            f"are declared: {held}"
        )
    clash = set(held) & {"base", "upper", "lower", "fingertip_mount"}
    if clash:
        raise ValueError(f"held joint names clash with the arm's own: {sorted(clash)}")
    return tuple(held) + tuple(f"wrist{i + 1}_spare" for i in range(len(held), WRIST_SLOTS))


def _rod_inertia(mass: float, length: float) -> float:
    return mass * length * length / 12.0


def render(spec: ArmSpec, fingertip_radius: float) -> str:
    """The URDF text of the arm described by `spec`."""
    if len(spec.joint_names) != 2:
        raise ValueError(f"the simulated arm has 2 active joints, spec names {spec.joint_names}")
    l1, l2 = spec.link_lengths
    j1, j2 = spec.limits
    wrist = wrist_names(spec)
    rod_end = l2 - ROD_GAP_RADII * fingertip_radius
    if rod_end <= 0:
        raise ValueError(f"fingertip ball of radius {fingertip_radius} m swallows the lower link")
    fields: dict[str, str | float] = {
        "j1_name": spec.joint_names[0],
        "j2_name": spec.joint_names[1],
        **{f"w{i + 1}_name": name for i, name in enumerate(wrist)},
        "plane_height": spec.plane_height,
        "post_centre_z": -spec.plane_height / 2,
        "l1": l1,
        "l2": l2,
        "l1_half": l1 / 2,
        "l2_half": l2 / 2,
        "l2_visual": rod_end,
        "l2_visual_half": rod_end / 2,
        "link_width": LINK_WIDTH,
        "l1_inertia": _rod_inertia(0.2, l1),
        "l2_inertia": _rod_inertia(0.15, l2),
        "q1_lower": j1.lower - URDF_LIMIT_SLACK,
        "q1_upper": j1.upper + URDF_LIMIT_SLACK,
        # urdf q2 = pi - J2: the interval flips.
        "q2_lower": math.pi - j2.upper - URDF_LIMIT_SLACK,
        "q2_upper": math.pi - j2.lower + URDF_LIMIT_SLACK,
        "effort": EFFORT_N_M,
        "velocity": VELOCITY_RAD_S,
        "fingertip_radius": fingertip_radius,
        "fingertip_rgba": " ".join(f"{c:g}" for c in FINGERTIP_RGBA),
    }
    template = resources.files("sim_backend").joinpath(TEMPLATE).read_text(encoding="utf-8")
    return Template(template).substitute({k: v if isinstance(v, str) else repr(float(v))
                                          for k, v in fields.items()})


def write(spec: ArmSpec, fingertip_radius: float, directory: Path) -> Path:
    path = Path(directory) / "arm.urdf"
    path.write_text(render(spec, fingertip_radius), encoding="utf-8")
    return path
