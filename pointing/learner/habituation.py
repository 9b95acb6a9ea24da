"""Global excitation G by habituation, and the saturation test that lifts a constraint.

Paper (section 3.3): Eq. (10) G(t+1) = G(t) + alpha/tau (G0 - G(t)) - S/tau with tau = 5,
alpha = 0.9, G0 = 1; Eq. (9) Sat(t) is true when |G(t) - G(t - phi)| < epsilon and
G(t) < psi, t = phi ... n, with phi = 5, psi = 0.1, epsilon = 0.02.

Our reading (DESIGN.md section 4):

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
from typing import Any


class Habituation:
    """G(t) under Eq. (10), one `step(S)` per stimulus."""

    def __init__(self, tau: float = 5.0, alpha: float = 0.9, g0: float = 1.0) -> None:
        for name, value in (("tau", tau), ("alpha", alpha), ("g0", g0)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        self.tau, self.alpha, self.g0 = float(tau), float(alpha), float(g0)
        self._history: list[float] = [self.g0]

    @property
    def G(self) -> float:  # noqa: N802 - the paper's symbol
        return self._history[-1]

    @property
    def t(self) -> int:
        """Stimuli seen since the start or the last reset."""
        return len(self._history) - 1

    @property
    def history(self) -> tuple[float, ...]:
        """G(0), G(1), ..., G(t)."""
        return tuple(self._history)

    def step(self, S: float) -> float:  # noqa: N803 - the paper's symbol
        """Apply one stimulus S (1 familiar, 0 novel) and return the new G."""
        s = float(S)
        if not math.isfinite(s):
            raise ValueError(f"stimulus S must be finite, got {S}")
        g = self.G
        g = g + (self.alpha * (self.g0 - g) - s) / self.tau
        self._history.append(min(max(g, 0.0), self.g0))
        return self.G

    def reset(self) -> None:
        """G back to G0, history cleared (a constraint was lifted)."""
        self._history = [self.g0]

    def state_dict(self) -> dict[str, Any]:
        """Plain floats and lists, for a JSON checkpoint."""
        return {"G": self.G, "t": self.t, "history": list(self._history)}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore `state_dict` output; ValueError naming the field if it does not fit."""
        try:
            history = [float(v) for v in state["history"]]
        except KeyError:
            raise ValueError("habituation state: field 'history' is missing") from None
        except (TypeError, ValueError):
            raise ValueError("habituation state: field 'history' must be a list of numbers") from None
        if not history:
            raise ValueError("habituation state: field 'history' is empty; it starts with G(0)")
        if any(not (math.isfinite(g) and 0.0 <= g <= self.g0) for g in history):
            raise ValueError(f"habituation state: field 'history' holds values outside [0, {self.g0}]")
        if "t" in state and state["t"] != len(history) - 1:
            raise ValueError(
                f"habituation state: field 't' = {state['t']} but history holds {len(history) - 1} stimuli"
            )
        if "G" in state and float(state["G"]) != history[-1]:
            raise ValueError("habituation state: field 'G' differs from the last entry of 'history'")
        self._history = history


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
