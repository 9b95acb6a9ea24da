"""The attempt module: tabular Q-learning over joint steps, Boltzmann action selection.

Paper (section 3.2.3): Eq. (1) Q(s, a) <- (1 - eta) Q(s, a) + eta (r + gamma max_a' Q(s', a'))
with eta = 0.9, gamma = 0.1; Eq. (2) Boltzmann selection at temperature T, raised to about
100 "after the robot has attempted several movements"; Eq. (3) reward 1 / distance(hand,
target) in pixels; s is the hand position relative to the target; each motor has a + and a
- action.

Our reading (docs/ARCHITECTURE.md, "How we read the paper"):

* State: d = hand - target in image pixels (x right, y down), binned into `sectors`
  direction sectors times len(ring_edges_px) distance rings; index = sector * n_rings + ring.
  - Sector k is centred on the direction k * 360/sectors degrees, measured from image +x
    toward image +y (clockwise on screen), and covers [centre - half, centre + half), half
    = 180/sectors degrees. With 8 sectors, sector 0 is "hand right of target", 2 "below",
    4 "left", 6 "above"; the axes lie mid-sector, so an exact pixel offset along an axis is
    never on a boundary. d = 0 has angle 0, sector 0.
  - The edges are the rings' upper bounds: ring i holds edges[i-1] <= |d| < edges[i]
    (edges[-1] read as 0), and distances at or beyond the last edge stay in the last ring.
    Default (10, 40, 80, 160, 320): ring 0 is |d| < 10 px (delta_cover, "coverable"),
    1 is [10, 40), 2 [40, 80), 3 [80, 160), 4 everything from 160 px on.
* Actions: 0 = +J1, 1 = -J1, 2 = +J2, 3 = -J2, one `step_rad` each, clamped at the joint
  limits; + increases the joint angle (the paper's "clockwise" depends on the view).
* Reward 1 / max(d, 1), so touching the target cannot divide by zero and pays at most 1.
* Boltzmann probabilities use a max-subtracted softmax, so no temperature overflows.
* Low temperature 1e-3, high 100.
* Where the paper is silent (docs/ARCHITECTURE.md, departure 6): Q starts at `q_initial`.
  The config's 1.0 is above anything a move earns (r <= 1, and a tried action settles near
  r + gamma max Q'), so at the low temperature every action of a state is tried once before
  the best is kept; with 0.0 (this class's default, the old reading) the first action tried
  in a state earns r > 0 and is chosen for ever after. With `executable_only` (the config's
  default), an action a joint limit would clamp to no motion is not "an executable action
  of the robotic arm" (the paper's a_t): it is left out of the selection and of the
  successor's max, so the arm never repeats an identical pose at a limit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Annotated, Any

import numpy as np
from pydantic import Field, ValidationInfo, model_validator

from pointing.learner.scaling import limit_arrays
from pointing.learner.schema import Document, FieldProblem, Float, validate

ACTIONS = ("+J1", "-J1", "+J2", "-J2")


class PolicyState(Document):
    """What `AttemptPolicy.state_dict` writes: the Q table, one row of finite values per
    state and one column per action (the number of rows is the reader's, given as the
    validation context "states"), and a temperature > 0."""

    q: list[list[Float]]
    temperature: Annotated[Float, Field(gt=0.0)]

    @model_validator(mode="after")
    def _shape(self, info: ValidationInfo) -> PolicyState:
        states = (info.context or {}).get("states")
        widths = {len(row) for row in self.q}
        if len(widths) > 1:
            raise FieldProblem("q", f"has rows of different lengths {sorted(widths)}")
        shape = (len(self.q), widths.pop() if widths else 0)
        expected = (len(self.q) if states is None else states, len(ACTIONS))
        if shape != expected:
            raise FieldProblem("q", f"has shape {shape}, expected {expected}")
        return self


class AttemptPolicy:
    """Q table over (sector, ring) states and the four joint-step actions."""

    n_actions = len(ACTIONS)

    def __init__(
        self,
        step_rad: float = math.radians(5.0),
        eta: float = 0.9,
        gamma: float = 0.1,
        t_low: float = 1e-3,
        t_high: float = 100.0,
        sectors: int = 8,
        ring_edges_px: Sequence[float] = (10, 40, 80, 160, 320),
        q_initial: float = 0.0,
        executable_only: bool = False,
    ) -> None:
        edges = np.asarray(ring_edges_px, dtype=float)
        if edges.ndim != 1 or edges.size == 0 or not np.all(np.isfinite(edges)) or edges[0] <= 0:
            raise ValueError(f"ring_edges_px must be positive finite distances, got {ring_edges_px}")
        if np.any(np.diff(edges) <= 0):
            raise ValueError(f"ring_edges_px must increase strictly, got {ring_edges_px}")
        if int(sectors) != sectors or sectors < 1:
            raise ValueError(f"sectors must be a positive integer, got {sectors}")
        if not math.isfinite(q_initial):
            raise ValueError(f"q_initial must be finite, got {q_initial}")
        for name, value in (("step_rad", step_rad), ("t_low", t_low), ("t_high", t_high)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not 0 < eta <= 1:
            raise ValueError(f"eta must be in (0, 1], got {eta}")
        if not 0 <= gamma < 1:
            raise ValueError(f"gamma must be in [0, 1), got {gamma}")
        self.step_rad = float(step_rad)  # the config's pointing.step_deg, in SI
        self.eta, self.gamma = float(eta), float(gamma)
        self.t_low, self.t_high = float(t_low), float(t_high)
        self.sectors = int(sectors)
        self.ring_edges_px = tuple(float(e) for e in edges)
        self.q_initial = float(q_initial)
        self.executable_only = bool(executable_only)
        self.q = np.full((self.n_states, self.n_actions), self.q_initial)
        self.temperature = self.t_low

    @property
    def n_rings(self) -> int:
        return len(self.ring_edges_px)

    @property
    def n_states(self) -> int:
        return self.sectors * self.n_rings

    # --- states and rewards -------------------------------------------------------------

    def sector_of(self, offset_px: np.ndarray) -> int:
        """The angular sector (0..sectors-1) of a hand offset from the target, px. Raises nothing."""
        dx, dy = (float(v) for v in np.asarray(offset_px, dtype=float).reshape(2))
        width = 2.0 * math.pi / self.sectors
        return math.floor((math.atan2(dy, dx) + width / 2.0) / width) % self.sectors

    def ring_of(self, distance_px: float) -> int:
        """The distance ring (0..n_rings-1) of a hand-target distance, px. Raises nothing."""
        # Only the inner edges separate rings; the last edge names the outer one's nominal end.
        return int(np.searchsorted(self.ring_edges_px[:-1], float(distance_px), side="right"))

    def state_of(self, hand_px: np.ndarray, target_px: np.ndarray) -> int:
        """State index of the hand relative to the target (both px). Raises nothing."""
        d = np.asarray(hand_px, dtype=float).reshape(2) - np.asarray(target_px, dtype=float).reshape(2)
        return self.sector_of(d) * self.n_rings + self.ring_of(float(np.hypot(d[0], d[1])))

    @staticmethod
    def reward(hand_px: np.ndarray, target_px: np.ndarray) -> float:
        """Eq. (3) with the distance floored at 1 px: 1 / max(d, 1) (positions in px). Raises nothing."""
        d = np.asarray(hand_px, dtype=float).reshape(2) - np.asarray(target_px, dtype=float).reshape(2)
        return 1.0 / max(float(np.hypot(d[0], d[1])), 1.0)

    def apply(self, joints: np.ndarray, action: int, limits: Sequence[Any]) -> np.ndarray:
        """Joints (rad) after one action, each joint clamped into its [lower, upper].

        Raises ValueError for an action outside 0..n_actions-1 or joints and limits that do
        not pair up."""
        if not 0 <= action < self.n_actions:
            raise ValueError(f"action must be in 0..{self.n_actions - 1}, got {action}")
        q = np.array(joints, dtype=float).reshape(-1)
        lower, upper = limit_arrays(limits)
        if q.size < 2 or lower.size != q.size:
            raise ValueError(f"need at least 2 joints and one limit pair each, got {q.size} and {lower.size}")
        joint, sign = divmod(action, 2)
        q[joint] += self.step_rad * (1.0 if sign == 0 else -1.0)
        return np.clip(q, lower, upper)

    def executable(self, joints: np.ndarray, limits: Sequence[Any]) -> np.ndarray:
        """Which actions may be chosen at `joints` (rad): all of them, or with
        `executable_only` those that move a joint by more than a tenth of a step (one at the
        limit it would push into cannot; a joint read a hair inside its limit moves by less
        than the arm's arrival tolerance, the same pose again). Raises ValueError as `apply`."""
        if not self.executable_only:
            return np.ones(self.n_actions, dtype=bool)
        here = np.clip(np.array(joints, dtype=float).reshape(-1), *limit_arrays(limits))
        moved = [float(np.max(np.abs(self.apply(here, a, limits) - here))) > 0.1 * self.step_rad
                 for a in range(self.n_actions)]
        return np.array(moved, dtype=bool)

    # --- Boltzmann selection and Q-learning ----------------------------------------------

    def probabilities(self, state: int, temperature: float | None = None,
                      allowed: np.ndarray | None = None) -> np.ndarray:
        """Eq. (2) for one state's row over the `allowed` actions (a boolean mask; None: all),
        zero for the others; max-subtracted, so finite for any finite row and T > 0.
        Raises ValueError for a temperature that is not finite and > 0, or no action allowed."""
        t = self.temperature if temperature is None else float(temperature)
        if not (math.isfinite(t) and t > 0):
            raise ValueError(f"temperature must be finite and > 0, got {temperature}")
        if allowed is None:
            return boltzmann(self.q[state], t)
        mask = np.asarray(allowed, dtype=bool).reshape(self.n_actions)
        if not mask.any():
            raise ValueError("no action allowed")
        p = np.zeros(self.n_actions)
        p[mask] = boltzmann(self.q[state][mask], t)
        return p

    def choose(self, state: int, temperature: float | None, rng: np.random.Generator,
               allowed: np.ndarray | None = None) -> int:
        """Draw an action by Eq. (2) among the `allowed` ones (`executable`; None: all);
        temperature None means the current `temperature`. Raises ValueError as `probabilities`."""
        return int(rng.choice(self.n_actions, p=self.probabilities(state, temperature, allowed)))

    def update(self, s: int, a: int, r: float, s_next: int, allowed_next: np.ndarray | None = None) -> float:
        """Eq. (1), the successor's max over its `allowed_next` actions (None: all); returns
        the new Q(s, a). Raises ValueError when `allowed_next` allows nothing."""
        row = self.q[s_next] if allowed_next is None else self.q[s_next][np.asarray(allowed_next, dtype=bool)]
        target = r + self.gamma * float(row.max())
        self.q[s, a] = (1.0 - self.eta) * self.q[s, a] + self.eta * target
        return float(self.q[s, a])

    def raise_temperature(self) -> None:
        """Stage (d): the robot lifts the temperature constraint itself. Raises nothing."""
        self.temperature = self.t_high

    def lower_temperature(self) -> None:
        """Back to the low temperature of attempts (stage (c)). Raises nothing."""
        self.temperature = self.t_low

    # --- checkpoints ----------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Plain lists and floats, for a JSON checkpoint. Raises nothing."""
        return {"q": self.q.tolist(), "temperature": self.temperature}

    def load_state_dict(self, state: Mapping[str, Any], source: str = "attempt state", prefix: str = "") -> None:
        """Restore `state_dict` output.

        Raises ConfigError naming `source` and the field (after `prefix`) if it is not a
        `PolicyState` for this table's states."""
        saved = validate(PolicyState, state, source, prefix, context={"states": self.n_states})
        self.q, self.temperature = np.array(saved.q, dtype=float), saved.temperature


def boltzmann(values: np.ndarray, temperature: float) -> np.ndarray:
    """softmax(values / temperature), computed as exp((v - max v) / T) / sum."""
    v = np.asarray(values, dtype=float)
    with np.errstate(over="ignore", under="ignore"):
        # v - max may overflow to -inf for rows spanning more than the float range: exp -> 0.
        z = np.exp((v - v.max()) / temperature)
    return z / z.sum()
