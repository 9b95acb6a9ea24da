"""Global excitation G by habituation, and the saturation test that lifts a constraint.

Paper (section 3.3): Eq. (10) G(t+1) = G(t) + alpha/tau (G0 - G(t)) - S/tau with tau = 5,
alpha = 0.9, G0 = 1; Eq. (9) Sat(t) is true when |G(t) - G(t - phi)| < epsilon and
G(t) < psi, t = phi ... n, with phi = 5, psi = 0.1, epsilon = 0.02.

Our reading (docs/ARCHITECTURE.md, "How we read the paper"):

* The equation wins over the sentence beside it: S = 1 (a repeated, familiar stimulus)
  makes G fall, S = 0 (a novel one) lets it recover toward G0.
* G is clipped to [0, G0] after every step. With S = 1 for ever, Eq. (10)'s fixed point is
  G0 - 1/alpha = -0.11, so without the clip G would go negative; with it G rests at 0.
* t counts stimuli: G(0) = G0 before the first, G(t) after the t-th.
* With S = 1 on every stimulus G runs 0.8, 0.636, 0.50152, ..., hits 0 at stimulus 12 and
  Sat first holds at stimulus 16 (|G(16) - G(11)| = 0.0141 < 0.02), the paper's number;
  the paper's "G about 0.19" there cannot hold with psi = 0.1.
* Lifting a constraint resets G to G0 and clears the history, so t restarts at 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Annotated, Any

from pydantic import Field, ValidationInfo, model_validator

from pointing.learner.schema import Document, FieldProblem, Float, Int, validate


class HabituationState(Document):
    """What `Habituation.state_dict` writes: G(0), ..., G(t), each in [0, G0] (G0 is the
    reader's, given as the validation context "g0"); t and G, when present, agree with it."""

    G: Float | None = None
    t: Annotated[Int, Field(ge=0)] | None = None
    history: Annotated[list[Annotated[Float, Field(ge=0.0)]], Field(min_length=1)]

    @model_validator(mode="after")
    def _consistent(self, info: ValidationInfo) -> HabituationState:
        g0 = (info.context or {}).get("g0")
        if g0 is not None and any(g > g0 for g in self.history):
            raise FieldProblem("history", f"holds values outside [0, {g0}]")
        if self.t is not None and self.t != len(self.history) - 1:
            raise FieldProblem("t", f"is {self.t} but history holds {len(self.history) - 1} stimuli")
        if self.G is not None and self.history[-1] != self.G:
            raise FieldProblem("G", "differs from the last entry of history")
        return self


class Habituation:
    """G(t) under Eq. (10), one `step(S)` per stimulus."""

    def __init__(self, tau: float = 5.0, alpha: float = 0.9, g0: float = 1.0) -> None:
        for name, value in (("tau", tau), ("alpha", alpha), ("g0", g0)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        self.tau, self.alpha, self.g0 = float(tau), float(alpha), float(g0)
        self._history: list[float] = [self.g0]

    @property
    def G(self) -> float:
        return self._history[-1]

    @property
    def t(self) -> int:
        """Stimuli seen since the start or the last reset."""
        return len(self._history) - 1

    @property
    def history(self) -> tuple[float, ...]:
        """G(0), G(1), ..., G(t)."""
        return tuple(self._history)

    def step(self, S: float) -> float:
        """Apply one stimulus S (1 familiar, 0 novel) and return the new G.

        Raises ValueError for an S that is not finite."""
        s = float(S)
        if not math.isfinite(s):
            raise ValueError(f"stimulus S must be finite, got {S}")
        g = self.G
        g = g + (self.alpha * (self.g0 - g) - s) / self.tau
        self._history.append(min(max(g, 0.0), self.g0))
        return self.G

    def reset(self) -> None:
        """G back to G0, history cleared (a constraint was lifted). Raises nothing."""
        self._history = [self.g0]

    def state_dict(self) -> dict[str, Any]:
        """Plain floats and lists, for a JSON checkpoint. Raises nothing."""
        return {"G": self.G, "t": self.t, "history": list(self._history)}

    def load_state_dict(self, state: Mapping[str, Any], source: str = "habituation state",
                        prefix: str = "") -> None:
        """Restore `state_dict` output.

        Raises ConfigError naming `source` and the field (after `prefix`) if it is not a
        `HabituationState` within this G0."""
        saved = validate(HabituationState, state, source, prefix, context={"g0": self.g0})
        self._history = list(saved.history)


class Saturation:
    """Eq. (9) on a G history: Sat(t) = t >= phi and |G(t) - G(t-phi)| < epsilon and G(t) < psi."""

    def __init__(self, phi: int = 5, psi: float = 0.1, epsilon: float = 0.02) -> None:
        if int(phi) != phi or phi < 1:
            raise ValueError(f"phi must be a positive integer, got {phi}")
        for name, value in (("psi", psi), ("epsilon", epsilon)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        self.phi, self.psi, self.epsilon = int(phi), float(psi), float(epsilon)

    def check(self, history: Sequence[float], t: int | None = None) -> bool:
        """Sat(t) for history = (G(0), ..., G(n)); t defaults to the latest, n."""
        if t is None:
            t = len(history) - 1
        if not 0 <= t < len(history):
            raise IndexError(f"t = {t} outside the history of {len(history)} values")
        if t < self.phi:
            return False
        g = history[t]
        return abs(g - history[t - self.phi]) < self.epsilon and g < self.psi

    __call__ = check
