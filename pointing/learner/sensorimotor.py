"""The hand-eye sensorimotor map: image position (px) -> joint angles (rad), an MRAN inside.

Paper (section 3.2.4): an MRAN maps the hand's image position P_hand(x, y) to motor values
(j1, j2); trained on (P_hand, joints) while babbling and reaching, then on
(P_target, joints) pointing patterns. Our reading (docs/ARCHITECTURE.md, "How we read the paper"): the MRAN works in
scaled units, inputs being the workspace box in pixels mapped to [-1, 1]^2 and outputs each
joint's range mapped to [0, 1]; predictions are clipped to the joint limits because the
network's output is not bounded.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Annotated, Any, Literal, Unpack

import numpy as np
from pydantic import model_validator

from pointing.learner.mran import MRAN, FitOptions, FitResult, MranFile
from pointing.learner.npz import nested, read_npz, write_npz
from pointing.learner.scaling import BoxScaler, RangeScaler
from pointing.learner.schema import AS_INT, AS_TEXT, FieldProblem, Header, Vector, validate

FORMAT = "pointing.sensorimotor"
FORMAT_VERSION = 1
_MRAN_PREFIX = "mran."


class SensorimotorFile(Header):
    """What `SensorimotorMap.to_arrays` writes: the input box (x_min, y_min, x_max, y_max)
    px, a non-empty range per joint (rad) with lower < upper, and the MRAN under `mran.`,
    fitted to 2 image coordinates and one output per joint, or not fitted."""

    format: Annotated[Literal["pointing.sensorimotor"], AS_TEXT]
    version: Annotated[Literal[1], AS_INT]
    input_box: Vector
    joint_lower: Vector
    joint_upper: Vector
    mran: MranFile

    @model_validator(mode="after")
    def _consistent(self) -> SensorimotorFile:
        box, lower, upper = self.input_box, self.joint_lower, self.joint_upper
        if box.shape != (4,):
            raise FieldProblem("input_box", f"has shape {box.shape}, expected (4,)")
        if not (box[0] < box[2] and box[1] < box[3]):
            raise FieldProblem("input_box", f"needs x_min < x_max and y_min < y_max, got {box.tolist()}")
        if lower.size == 0:
            raise FieldProblem("joint_lower", "is empty; one lower limit per joint is needed")
        if upper.shape != lower.shape:
            raise FieldProblem("joint_upper", f"has shape {upper.shape}, expected {lower.shape} like joint_lower")
        if np.any(upper <= lower):
            raise FieldProblem("joint_upper", f"must exceed joint_lower joint by joint, got {upper.tolist()} "
                                              f"and {lower.tolist()}")
        m = self.mran
        if m.n_outputs and (m.n_inputs != 2 or m.n_outputs != lower.size):
            raise FieldProblem("mran.n_outputs", f"with n_inputs: {m.n_outputs} outputs from {m.n_inputs} inputs "
                                                 f"do not match 2 image coordinates and {lower.size} joints")
        return self


class SensorimotorMap:
    """`partial_fit(hand_px, joints_rad)` and `predict(target_px) -> joints_rad`.

    `input_box` is (x_min, y_min, x_max, y_max) in pixels or a BoxScaler; `joint_limits`
    is one (lower, upper) pair in radians per joint, or objects with .lower / .upper.
    """

    def __init__(
        self, mran: MRAN, input_box: BoxScaler | Sequence[float], joint_limits: Sequence[Any]
    ) -> None:
        self.mran = mran
        self.inputs = input_box if isinstance(input_box, BoxScaler) else BoxScaler(*input_box)
        self.outputs = RangeScaler(joint_limits)
        self._lower, self._upper = self.outputs.lower.tolist(), self.outputs.upper.tolist()

    @property
    def n_units(self) -> int:
        return self.mran.n_units_

    def partial_fit(self, hand_px: np.ndarray, joints_rad: np.ndarray, at_limit: float = 0.0,
                    limits: Sequence[tuple[bool, bool]] | None = None,
                    band_end: Sequence[tuple[bool, bool]] | None = None,
                    **options: Unpack[FitOptions]) -> FitResult:
        """One training pattern: where the hand was seen, and the joints that put it there.
        `options` go to `MRAN.partial_fit` (grow). Raises ValueError (a sample not finite).
        `limits`: per joint, whether its (lower, upper) limit censors; None = every limit.
        `band_end`: per joint, whether a censored (lower, upper) limit trains to the band's far
        end, the limit -/+ `at_limit`, rather than to the stored value or a guess between the
        two; None = none does.

        With `at_limit` > 0 (rad), a joint within that of one of its limits is a censored
        target: "at the limit or beyond it, by up to `at_limit` again". The demonstrator
        accepts the first elbow straight enough, so stored pointing gestures sit just inside
        the band, and a map trained on them exactly would end just outside it; an output past
        the stored value is not pulled back, since the safety layer clips it to the limit.
        Measured: without the cap, an output free to run on drags the units it shares with the
        edge of reach; with no room past the limit at all, the elbow of the pointing region
        stays short of straight on more targets (ours)."""
        q = np.asarray(joints_rad, dtype=float).reshape(-1)
        if q.size != self.outputs.lower.size:
            raise ValueError(f"expected {self.outputs.lower.size} joint values, got {q.size}")
        x = self.inputs.transform(np.asarray(hand_px, dtype=float).reshape(-1))
        y = self.outputs.transform(q)
        # Most samples have no joint in the band: y stands as it is (tested in Python floats,
        # the very comparisons of numpy's, without its per-call cost on every sample).
        if at_limit > 0.0 and self.mran.fitted_ and self._in_band(q.tolist(), at_limit):
            high, low = q >= self.outputs.upper - at_limit, q <= self.outputs.lower + at_limit
            if limits is not None:
                low, high = low & np.array([lo for lo, _ in limits]), high & np.array([hi for _, hi in limits])
            guess = self.mran.predict(x)
            room = at_limit / (self.outputs.upper - self.outputs.lower)  # the band, in output units
            y = np.where(high, np.maximum(y, np.minimum(guess, 1.0 + room)),
                         np.where(low, np.minimum(y, np.maximum(guess, -room)), y))
            if band_end is not None:
                low, high = low & np.array([lo for lo, _ in band_end]), high & np.array([hi for _, hi in band_end])
                y = np.where(high, 1.0 + room, np.where(low, -room, y))
        return self.mran.partial_fit(x, y, **options)

    def _in_band(self, q: list[float], at_limit: float) -> bool:
        """Whether a joint of `q` (rad) lies within `at_limit` of one of its limits."""
        return any(v >= hi - at_limit or v <= lo + at_limit for v, lo, hi in zip(q, self._lower, self._upper))

    def predict(self, target_px: np.ndarray) -> np.ndarray:
        """Joints (rad) for one position (2,) -> (n_joints,) or a batch (n, 2) -> (n, n_joints),
        clipped to the joint limits.

        Raises mran.NotFittedError before any training."""
        u = self.mran.predict(self.inputs.transform(target_px))
        return self.outputs.clip(self.outputs.inverse(u))

    # --- persistence ----------------------------------------------------------------------

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The scalers and the whole MRAN as plain arrays (what `save` writes). Raises nothing."""
        out = {
            "format": np.array(FORMAT),
            "version": np.array(FORMAT_VERSION),
            "input_box": np.array(self.inputs.box),
            "joint_lower": self.outputs.lower.copy(),
            "joint_upper": self.outputs.upper.copy(),
        }
        out.update({_MRAN_PREFIX + k: v for k, v in self.mran.to_arrays().items()})
        return out

    def save(self, path: str | os.PathLike[str]) -> None:
        """One .npz holding the scalers and the whole MRAN; no pickle.

        Raises OSError naming the file when it cannot be written."""
        write_npz(path, self.to_arrays())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SensorimotorMap:
        """Read a file written by `save`; ConfigError naming the file and field on anything wrong."""
        return cls.from_arrays(read_npz(path), str(path))

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], source: str = "<arrays>",
                    prefix: str = "") -> SensorimotorMap:
        """Rebuild from `to_arrays` output, the arrays whose keys start with `prefix` (e.g.
        inside a checkpoint); ConfigError naming `source` and the field (its key) if they
        are not a `SensorimotorFile`."""
        return cls.from_file(validate(SensorimotorFile, nested(arrays, source, prefix), source, prefix))

    @classmethod
    def from_file(cls, saved: SensorimotorFile) -> SensorimotorMap:
        """The map a validated `SensorimotorFile` describes."""
        return cls(MRAN.from_file(saved.mran), BoxScaler(*saved.input_box),
                   list(zip(saved.joint_lower, saved.joint_upper)))
