"""The hand-eye sensorimotor map: image position (px) -> joint angles (rad), an MRAN inside.

Paper (section 3.2.4): an MRAN maps the hand's image position P_hand(x, y) to motor values
(j1, j2); trained on (P_hand, joints) while babbling and reaching, then on
(P_target, joints) pointing patterns. Our reading (DESIGN.md section 4): the MRAN works in
scaled units, inputs being the workspace box in pixels mapped to [-1, 1]^2 and outputs each
joint's range mapped to [0, 1]; predictions are clipped to the joint limits because the
network's output is not bounded.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from pointing.learner.mran import MRAN, FitResult, NpzFields, read_npz, write_npz
from pointing.learner.scaling import BoxScaler, RangeScaler

FORMAT = "pointing.sensorimotor"
FORMAT_VERSION = 1
_MRAN_PREFIX = "mran."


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

    @property
    def n_units(self) -> int:
        return self.mran.n_units_

    def partial_fit(self, hand_px: np.ndarray, joints_rad: np.ndarray, at_limit: float = 0.0,
                    **options: object) -> FitResult:
        """One training pattern: where the hand was seen, and the joints that put it there.
        `options` go to `MRAN.partial_fit` (grow).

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
        if at_limit > 0.0 and self.mran.fitted_:
            guess = self.mran.predict(x)
            high, low = q >= self.outputs.upper - at_limit, q <= self.outputs.lower + at_limit
            room = at_limit / (self.outputs.upper - self.outputs.lower)  # the band, in output units
            y = np.where(high, np.maximum(y, np.minimum(guess, 1.0 + room)),
                         np.where(low, np.minimum(y, np.maximum(guess, -room)), y))
        return self.mran.partial_fit(x, y, **options)

    def predict(self, target_px: np.ndarray) -> np.ndarray:
        """Joints (rad) for one position (2,) -> (n_joints,) or a batch (n, 2) -> (n, n_joints),
        clipped to the joint limits. Before any training it raises mran.NotFittedError."""
        u = self.mran.predict(self.inputs.transform(target_px))
        return self.outputs.clip(self.outputs.inverse(u))

    # --- persistence ----------------------------------------------------------------------

    def to_arrays(self) -> dict[str, np.ndarray]:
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
        """One .npz holding the scalers and the whole MRAN; no pickle."""
        write_npz(path, self.to_arrays())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SensorimotorMap:
        """Read a file written by `save`; ValueError naming the file and field on anything wrong."""
        return cls.from_arrays(read_npz(path), str(path))

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], source: str = "<arrays>") -> SensorimotorMap:
        """Rebuild from `to_arrays` output (e.g. inside a checkpoint); ValueError naming
        `source` and the field if anything is missing, mis-shaped or extra."""
        own = {k: v for k, v in arrays.items() if not k.startswith(_MRAN_PREFIX)}
        f = NpzFields(own, source)
        if str(f.get("format", "U", ())) != FORMAT:
            raise ValueError(f"{source}: field 'format' is not {FORMAT!r}")
        if int(f.get("version", "i", ())) != FORMAT_VERSION:
            raise ValueError(f"{source}: field 'version' is not {FORMAT_VERSION}")
        box = f.get("input_box", "f", (4,))
        lower = f.get("joint_lower", "f", None)
        if lower.ndim != 1 or lower.size == 0:
            raise ValueError(
                f"{source}: field 'joint_lower' must be a non-empty 1-D array, has shape {lower.shape}"
            )
        upper = f.get("joint_upper", "f", lower.shape)
        f.no_extras()
        mran = MRAN.from_arrays(arrays, source=source, prefix=_MRAN_PREFIX)
        if mran.fitted_ and (mran.n_inputs_ != 2 or mran.n_outputs_ != lower.size):
            raise ValueError(
                f"{source}: field '{_MRAN_PREFIX}n_outputs' / '{_MRAN_PREFIX}n_inputs' do not match "
                f"2 image coordinates and {lower.size} joints"
            )
        try:
            inputs = BoxScaler(*box)
        except ValueError as exc:
            raise ValueError(f"{source}: field 'input_box': {exc}") from None
        try:
            return cls(mran, inputs, list(zip(lower, upper)))
        except ValueError as exc:
            raise ValueError(f"{source}: fields 'joint_lower' / 'joint_upper': {exc}") from None
