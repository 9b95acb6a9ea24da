"""Minimal resource allocating network (MRAN) trained online by an extended Kalman filter.

Paper (Chao et al. 2014, section 3.2.6, after Lu, Sundararajan and Saratchandran):
f(x) = a0 + sum_k a_k exp(-|x - mu_k|^2 / s_k^2), starting with no hidden units. A unit is
added when all three growth tests hold -- Eq. (6) ||e|| > e1, Eq. (7) the RMS of ||e|| over
the last M samples > e2, Eq. (8) the distance to the nearest centre > e3, with
e3 = max(0.4 * 0.999^n, 0.07) -- otherwise one EKF step adjusts the parameters. The paper
gives e1, e2 and the e3 schedule; everything else here is our reading (docs/ARCHITECTURE.md,
"How we read the paper"):

* a0 starts at 0 (not at the first sample's output), so the first sample always grows the
  first unit, whose weight is then that sample's target.
* The first unit has no nearest centre; its width is kappa * e3 (Platt's RAN uses the
  current distance threshold there, and e3 is ours).
* n, the e3 counter: with `e3_clock="every"` (the run's default, the paper's "i being the
  learning step") every sample advances it, grown or not, replayed or not; with "growth"
  (this class's own default) only the samples put to the growth tests do, and a sample that
  may not grow (`grow=False`) leaves it. Sample number n (0-based) is tested against e3(n).
  Which samples may grow is the caller's to say (docs/ARCHITECTURE.md, departure 8).
* The RMS window holds the current sample's error and up to M - 1 before it; while fewer
  than M samples have been seen it averages over those seen.
* A grown unit's parameters get P0 * I in P, block-diagonally; a growth sample gets no EKF
  step and no process noise.
* The EKF runs over all parameters: bias, weights, centres and widths, with measurement
  noise R * I and a random-walk process noise Q0 * I added after every step.
* Pruning (off by default, as in the paper): a unit whose contribution |a_kj phi_k(x)|,
  normalised by the largest unit's on the same output, stays below `prune_threshold` on
  every output for `prune_window` consecutive samples is removed with its rows and
  columns of P. The test runs after the sample's growth or EKF step, on that sample's
  input; an output on which every contribution underflows to 0 gives no evidence.
* `winner_only=True` is EMRAN (Li, Sundararajan, Saratchandran 2000): the EKF updates the
  bias and the nearest unit only; the gain is the optimal one for that block and its
  covariance, cross terms included, is updated in Joseph form so P stays positive definite.

Parameter vector layout (the order of `theta_` and of the rows/columns of `P_`):
[a0 (m), then for each unit k: a_k (m), mu_k (d), s_k (1)], d inputs and m outputs.

The module is numpy, with pydantic declaring the hyper-parameters and the saved file
(`MranParams`, `MranFile`); its only I/O is `save` / `load`, an .npz written and read
without pickle.
"""

from __future__ import annotations

import functools
import math
import os
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any, Literal, TypedDict

import numpy as np
from pydantic import Field, model_validator

from pointing.learner.npz import nested, read_npz, write_npz
from pointing.learner.schema import (
    AS_INT,
    AS_TEXT,
    Bool,
    Document,
    FieldProblem,
    Float,
    Header,
    Int,
    IntVector,
    Matrix,
    Vector,
    validate,
)

FORMAT = "pointing.mran"
FORMAT_VERSION = 1


class NotFittedError(RuntimeError):
    """`predict` before the first `partial_fit`: input and output sizes are still unknown."""


class FitOptions(TypedDict, total=False):
    """The keyword options of `MRAN.partial_fit`, for callers that pass them on."""

    grow: bool


@dataclass(frozen=True)
class FitResult:
    """What one `partial_fit` did. `pruned` lists unit indices as they were before removal."""

    grew: bool
    pruned: tuple[int, ...]
    error_norm: float
    rms_window: float
    n_units: int
    nearest_distance: float
    e3: float


NonNegative = Annotated[Float, Field(ge=0.0)]
Positive = Annotated[Float, Field(gt=0.0)]
AtLeastOne = Annotated[Int, Field(ge=1)]


class MranParams(Document):
    """The hyper-parameters, as the constructor takes them and every saved MRAN holds them;
    in `get_params` order."""

    e1: NonNegative
    e2: NonNegative
    e3_start: Positive
    e3_decay: Annotated[Float, Field(gt=0.0, le=1.0)]
    e3_min: NonNegative
    kappa: Positive
    p0: Positive
    q0: NonNegative
    r: Positive
    prune_threshold: NonNegative
    window: AtLeastOne
    prune_window: AtLeastOne
    prune: Bool
    winner_only: Bool
    # A file written before this field existed was trained with every sample advancing n.
    e3_clock: Annotated[Literal["growth", "every"], AS_TEXT] = "every"


class MranFile(MranParams, Header):
    """What `MRAN.to_arrays` writes, key by key. Fitted or not, n_inputs and n_outputs are
    both zero or both positive; theta holds m + k (m + d + 1) parameters for k units, P is
    its (n, n) covariance, symmetric positive definite; the window holds at most `window`
    squared errors; one prune count per unit; no unit has zero width."""

    format: Annotated[Literal["pointing.mran"], AS_TEXT]
    version: Annotated[Literal[1], AS_INT]
    n_inputs: Annotated[Int, Field(ge=0)]
    n_outputs: Annotated[Int, Field(ge=0)]
    n_seen: Annotated[Int, Field(ge=0)]
    theta: Vector
    P: Matrix
    error_window: Vector
    prune_counts: IntVector

    @property
    def n_units(self) -> int:
        m, d = self.n_outputs, self.n_inputs
        return 0 if m == 0 else (self.theta.size - m) // (m + d + 1)

    # The checks across fields, in this order (pydantic runs them as declared).
    @model_validator(mode="after")
    def _sizes(self) -> MranFile:
        d, m, n = self.n_inputs, self.n_outputs, self.theta.size
        if (d == 0) != (m == 0):
            raise FieldProblem("n_inputs", f"is {d} with n_outputs {m}: both are 0 (unfitted) or both positive")
        if m == 0 and n != 0:
            raise FieldProblem("theta", f"has {n} entries; an unfitted model has none")
        if m and (n < m or (n - m) % (m + d + 1)):
            raise FieldProblem("theta", f"has {n} entries, not {m} + k * {m + d + 1} for any k")
        return self

    @model_validator(mode="after")
    def _covariance(self) -> MranFile:
        n = self.theta.size
        if self.P.shape != (n, n):
            raise FieldProblem("P", f"has shape {self.P.shape}, expected {(n, n)}")
        if not np.allclose(self.P, self.P.T, rtol=1e-9, atol=1e-12):
            raise FieldProblem("P", "is not symmetric")
        if n and not _positive_definite(self.P):
            raise FieldProblem("P", "is not positive definite")
        return self

    @model_validator(mode="after")
    def _window_and_units(self) -> MranFile:
        window, counts, m = self.error_window, self.prune_counts, self.n_outputs
        if window.size > self.window or np.any(window < 0):
            raise FieldProblem("error_window", f"must hold at most {self.window} non-negative squared errors, "
                                               f"has shape {window.shape}")
        if counts.shape != (self.n_units,) or np.any(counts < 0):
            raise FieldProblem("prune_counts", f"must hold one non-negative count per unit, {(self.n_units,)}, "
                                               f"has shape {counts.shape}")
        if self.n_units and np.any(self.theta[m:].reshape(self.n_units, -1)[:, -1] == 0.0):
            raise FieldProblem("theta", "holds a unit of zero width")
        return self


class MRAN:
    """Online RBF network: `partial_fit(x, y)` one sample at a time, `predict(x)`.

    Hyper-parameters are the constructor's arguments; learned state lives in attributes
    ending in `_`: `theta_` (all parameters, layout above), `P_`, `n_seen_`,
    `error_window_` (squared error norms), `prune_counts_`, and `bias_`, `weights_`,
    `centers_`, `widths_`, which are views into `theta_` (writable; a growth or a prune
    replaces `theta_`, so take them afresh after `partial_fit`). Defaults: e1, e2 and the
    e3 schedule are the paper's; window (M), kappa, p0, q0 and r are ours (docs/ARCHITECTURE.md
    section 4).
    """

    def __init__(
        self,
        e1: float = 0.05,
        e2: float = 0.005,
        e3_start: float = 0.4,
        e3_decay: float = 0.999,
        e3_min: float = 0.07,
        window: int = 48,
        kappa: float = 0.87,
        p0: float = 1.0,
        q0: float = 0.002,
        r: float = 0.1,
        prune: bool = False,
        prune_threshold: float = 0.01,
        prune_window: int = 48,
        winner_only: bool = False,
        e3_clock: str = "growth",
    ) -> None:
        given = {"e1": e1, "e2": e2, "e3_start": e3_start, "e3_decay": e3_decay, "e3_min": e3_min,
                 "kappa": kappa, "p0": p0, "q0": q0, "r": r, "prune_threshold": prune_threshold,
                 "window": window, "prune_window": prune_window, "prune": prune, "winner_only": winner_only,
                 "e3_clock": e3_clock}
        p = validate(MranParams, given, "MRAN")
        self.e1, self.e2 = p.e1, p.e2
        self.e3_start, self.e3_decay, self.e3_min = p.e3_start, p.e3_decay, p.e3_min
        self.window = p.window
        self.kappa, self.p0, self.q0, self.r = p.kappa, p.p0, p.q0, p.r
        self.prune, self.prune_threshold, self.prune_window = p.prune, p.prune_threshold, p.prune_window
        self.winner_only = p.winner_only
        self.e3_clock = p.e3_clock
        self._reset_state()

    # --- scikit-learn-like surface ---------------------------------------------------------

    def get_params(self) -> dict[str, Any]:
        """The hyper-parameters, by name, as given to the constructor (scikit-learn's
        convention). Raises nothing."""
        return {name: getattr(self, name) for name in MranParams.model_fields}

    def _reset_state(self) -> None:
        self.n_inputs_ = 0
        self.n_outputs_ = 0
        self.theta_ = np.zeros(0)
        self.P_ = np.zeros((0, 0))
        self.n_seen_ = 0
        self.error_window_: deque[float] = deque(maxlen=self.window)
        self.prune_counts_ = np.zeros(0, dtype=np.int64)
        self._views: tuple[np.ndarray, ...] | None = None  # `_unit_views` of the theta_ it was made from

    @property
    def fitted_(self) -> bool:
        return self.n_outputs_ > 0

    @property
    def _block(self) -> int:
        return self.n_outputs_ + self.n_inputs_ + 1

    @property
    def n_units_(self) -> int:
        if not self.fitted_:
            return 0
        return (self.theta_.size - self.n_outputs_) // self._block

    @property
    def bias_(self) -> np.ndarray:
        return self.theta_[: self.n_outputs_]

    def _unit_views(self) -> tuple[np.ndarray, ...]:
        """theta_, its units (n_units, block), weights, centres and widths: views, so writing
        to them writes theta_. Made once per theta_ array (a unit grown or pruned makes a new
        one; an EKF step writes into it): the EKF reads them a dozen times a step."""
        theta = self.theta_
        views = getattr(self, "_views", None)
        if views is not None and views[0] is theta:
            return views
        m, d = self.n_outputs_, self.n_inputs_
        units = theta[m:].reshape(self.n_units_, self._block)
        self._views = (theta, units, units[:, :m], units[:, m : m + d], units[:, self._block - 1])
        return self._views

    def _units(self) -> np.ndarray:
        return self._unit_views()[1]

    @property
    def weights_(self) -> np.ndarray:
        """(n_units, n_outputs) view into theta_."""
        return self._unit_views()[2]

    @property
    def centers_(self) -> np.ndarray:
        """(n_units, n_inputs) view into theta_."""
        return self._unit_views()[3]

    @property
    def widths_(self) -> np.ndarray:
        """(n_units,) view into theta_; only s^2 enters f, so the sign of s is immaterial."""
        return self._unit_views()[4]

    def e3_at(self, n: int) -> float:
        """The distance threshold for sample number n (0-based): max(e3_start * decay^n, e3_min),
        in the scaled input units. Raises nothing."""
        return max(self.e3_start * self.e3_decay**n, self.e3_min)

    # --- the model -------------------------------------------------------------------------

    def _start(self, d: int, m: int) -> None:
        self.n_inputs_, self.n_outputs_ = d, m
        self.theta_ = np.zeros(m)
        self.P_ = self.p0 * np.eye(m)

    def predict(self, x: np.ndarray) -> np.ndarray:
        """f(x) for one input (d,) -> (m,) or a batch (n, d) -> (n, m), in scaled units.

        Raises NotFittedError before any `partial_fit`."""
        if not self.fitted_:
            raise NotFittedError("MRAN.predict before any partial_fit")
        xa = np.asarray(x, dtype=float)
        single = xa.ndim == 1
        xb = np.atleast_2d(xa)
        if xb.ndim != 2 or xb.shape[1] != self.n_inputs_:
            d = self.n_inputs_
            raise ValueError(f"expected input of shape ({d},) or (n, {d}), got {xa.shape}")
        if self.n_units_ == 0:
            out = np.broadcast_to(self.bias_, (xb.shape[0], self.n_outputs_)).copy()
        else:
            diff = xb[:, None, :] - self.centers_[None, :, :]
            phi = np.exp(-np.einsum("nkd,nkd->nk", diff, diff) / self.widths_**2)
            out = self.bias_ + phi @ self.weights_
        return out[0] if single else out

    def _activations(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x - mu_k, |x - mu_k|^2 and phi_k(x) for every unit, for one input x."""
        diff = x - self.centers_
        r2 = np.einsum("kd,kd->k", diff, diff)
        phi = np.exp(-r2 / self.widths_**2)
        return diff, r2, phi

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """B = df/dtheta at x, shape (n_params, n_outputs), analytic, in theta_'s layout.

        Raises NotFittedError before any `partial_fit`."""
        if not self.fitted_:
            raise NotFittedError("MRAN.gradient before any partial_fit")
        x = np.asarray(x, dtype=float).reshape(-1)
        if self.n_units_ == 0:
            return np.eye(self.n_outputs_)
        return self._gradient(*self._activations(x))

    def _gradient(self, diff: np.ndarray, r2: np.ndarray, phi: np.ndarray) -> np.ndarray:
        m = self.n_outputs_
        B = np.empty((m + diff.shape[0] * self._block, m))
        B[:m] = _eye(m)
        self._gradient_rows(slice(None), diff, r2, phi, out=B[m:])
        return B

    def _gradient_rows(
        self, units: int | slice | np.ndarray, diff: np.ndarray, r2: np.ndarray, phi: np.ndarray,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Rows of B for the units selected by `units` (int, slice or index array), given their
        activations; written into `out` (n_units * block, n_outputs) when given."""
        m, d = self.n_outputs_, self.n_inputs_
        sel = slice(units, units + 1) if isinstance(units, (int, np.integer)) else units
        s = self.widths_[sel]
        n = diff.shape[0]
        rows = np.empty((n * self._block, m)) if out is None else out
        blocks = rows.reshape(n, self._block, m)  # a view: each unit's block of rows
        # d phi / d mu = phi * 2 (x - mu) / s^2 and d phi / d s = phi * 2 r^2 / s^3, both
        # times a_k; g = 2 phi / s^2 is their common factor. Each product is written into
        # its rows, not made and then concatenated.
        ga = self.weights_[sel] * (2.0 * phi / s**2)[:, None]
        np.multiply(phi[:, None, None], _eye(m), out=blocks[:, :m])  # d f / d a_k
        np.multiply(diff[:, :, None], ga[:, None, :], out=blocks[:, m:m + d])  # d f / d mu_k
        np.multiply((r2 / s)[:, None], ga, out=blocks[:, m + d])  # d f / d s_k
        return rows

    # --- learning --------------------------------------------------------------------------

    def partial_fit(self, x: np.ndarray, y: np.ndarray, *, grow: bool = True) -> FitResult:
        """Learn from one sample: grow a unit if all three tests hold, else one EKF step.

        `grow=False` never adds a unit: a replayed sample refines the map, it is not news.
        `x` and `y` are in scaled units (the sensorimotor map scales pixels and radians).

        Raises ValueError (x or y not finite, or of another size than the first sample's).
        """
        x = np.asarray(x, dtype=float).reshape(-1)
        y = np.asarray(y, dtype=float).reshape(-1)
        # Python floats: np.isfinite's test without its per-call cost (a few numbers, every sample).
        if not all(map(math.isfinite, [*x.tolist(), *y.tolist()])):
            raise ValueError("MRAN.partial_fit: x and y must be finite")
        if not self.fitted_:
            self._start(x.size, y.size)
        elif x.size != self.n_inputs_ or y.size != self.n_outputs_:
            raise ValueError(
                f"MRAN.partial_fit: expected x of size {self.n_inputs_} and y of size {self.n_outputs_}, "
                f"got {x.size} and {y.size}"
            )

        # One evaluation of the units serves the prediction, the distance test and the EKF.
        if self.n_units_:
            act = self._activations(x)
            e = y - (self.bias_ + act[2] @ self.weights_)
            nearest = int(np.argmin(act[1]))
            distance = math.sqrt(float(act[1][nearest]))
        else:
            act = None
            e = y - self.bias_
            distance, nearest = math.inf, -1
        error_norm = math.sqrt(float(e @ e))
        self.error_window_.append(error_norm * error_norm)
        rms = math.sqrt(sum(self.error_window_) / len(self.error_window_))
        e3 = self.e3_at(self.n_seen_)
        if grow or self.e3_clock == "every":
            self.n_seen_ += 1

        grew = grow and error_norm > self.e1 and rms > self.e2 and distance > e3
        if grew:
            width = self.kappa * (e3 if nearest < 0 else distance)
            self._grow(x, e, width)
        elif act is None:
            self._ekf(_eye(self.n_outputs_), e)
        elif self.winner_only:
            self._ekf_winner(act, e, nearest)
        else:
            self._ekf(self._gradient(*act), e)

        pruned = self._prune(x) if self.prune else ()
        return FitResult(grew, pruned, error_norm, rms, self.n_units_, distance, e3)

    def _grow(self, x: np.ndarray, e: np.ndarray, width: float) -> None:
        block = np.concatenate([e, x, [width]])
        n_old = self.theta_.size
        self.theta_ = np.concatenate([self.theta_, block])
        P = np.zeros((n_old + block.size, n_old + block.size))
        P[:n_old, :n_old] = self.P_
        P[n_old:, n_old:] = self.p0 * np.eye(block.size)
        self.P_ = P
        self.prune_counts_ = np.append(self.prune_counts_, 0)

    def _gain(self, B: np.ndarray, PB: np.ndarray) -> np.ndarray:
        S = B.T @ PB
        _add_to_diagonal(S, self.r)
        return np.linalg.solve(S, PB.T).T  # K = P B S^-1, S symmetric

    def _ekf(self, B: np.ndarray, e: np.ndarray) -> None:
        PB = self.P_ @ B
        K = self._gain(B, PB)
        self.theta_ += K @ e
        # (I - K B^T) P with the optimal K equals P - K S K^T = P - K (P B)^T, symmetric in
        # exact arithmetic; the symmetrisation removes round-off, Q0 I keeps it inside PD.
        P = self.P_ - K @ PB.T
        P = P + P.T
        P *= 0.5  # (P + P^T) / 2 as before, one array fewer
        _add_to_diagonal(P, self.q0)
        self.P_ = P

    def _ekf_winner(self, act: tuple[np.ndarray, np.ndarray, np.ndarray], e: np.ndarray, k: int) -> None:
        self._ekf_subset(act, e, np.array([k]), with_bias=True)

    def _ekf_subset(self, act: tuple[np.ndarray, np.ndarray, np.ndarray], e: np.ndarray,
                    units: np.ndarray, with_bias: bool) -> None:
        """One EKF step on the parameters of `units` only (and the bias if asked)."""
        m, blk = self.n_outputs_, self._block
        blocks = [np.arange(m + k * blk, m + (k + 1) * blk) for k in units]
        idx = np.concatenate(([np.arange(m)] if with_bias else []) + blocks).astype(int)
        # Only the selected units' rows of B are needed: their slices of the activations.
        rows = self._gradient_rows(units, *(a[units] for a in act))
        B = np.concatenate([np.eye(m), rows]) if with_bias else rows
        P = self.P_
        PB = P[np.ix_(idx, idx)] @ B
        K = self._gain(B, PB)
        self.theta_[idx] += K @ e
        # Joseph form with a gain that is zero outside idx: rows and columns idx of P are
        # multiplied by A = I - K B^T, the idx block becomes A Pss A^T + K R K^T; the rest
        # of P is untouched. Writing the column block as the row block's transpose keeps P
        # exactly symmetric.
        A = np.eye(idx.size) - K @ B.T
        rows_p = A @ P[idx, :]
        block = rows_p[:, idx] @ A.T + self.r * (K @ K.T)
        block = 0.5 * (block + block.T)
        block.flat[:: idx.size + 1] += self.q0
        P[idx, :] = rows_p
        P[:, idx] = rows_p.T
        P[np.ix_(idx, idx)] = block

    def _prune(self, x: np.ndarray) -> tuple[int, ...]:
        if self.n_units_ == 0:
            return ()
        _, _, phi = self._activations(x)
        contrib = np.abs(self.weights_ * phi[:, None])  # (units, outputs)
        largest = contrib.max(axis=0)
        informative = largest > 0.0
        if not informative.any():
            return ()
        # Every output informative (the usual case): the same quotients without the selection's copies.
        ratio = contrib / largest if informative.all() else contrib[:, informative] / largest[informative]
        low = (ratio < self.prune_threshold).all(axis=1)
        self.prune_counts_ = np.where(low, self.prune_counts_ + 1, 0)
        doomed = np.flatnonzero(self.prune_counts_ >= self.prune_window)
        if doomed.size:
            self._remove_units(doomed)
        return tuple(int(k) for k in doomed)

    def _remove_units(self, units: np.ndarray) -> None:
        m, blk = self.n_outputs_, self._block
        drop = np.concatenate([np.arange(m + k * blk, m + (k + 1) * blk) for k in units])
        keep = np.setdiff1d(np.arange(self.theta_.size), drop)
        self.theta_ = self.theta_[keep]
        self.P_ = self.P_[np.ix_(keep, keep)]
        self.prune_counts_ = np.delete(self.prune_counts_, units)

    # --- persistence -----------------------------------------------------------------------

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Every learned array and every hyper-parameter, as plain (non-object) arrays.
        Raises nothing."""
        out: dict[str, np.ndarray] = {
            "format": np.array(FORMAT),
            "version": np.array(FORMAT_VERSION),
            "n_inputs": np.array(self.n_inputs_),
            "n_outputs": np.array(self.n_outputs_),
            "n_seen": np.array(self.n_seen_),
            "theta": self.theta_.copy(),
            "P": self.P_.copy(),
            "error_window": np.array(self.error_window_, dtype=float),
            "prune_counts": self.prune_counts_.copy(),
        }
        for name, value in self.get_params().items():
            out[name] = np.array(value)
        return out

    @classmethod
    def from_arrays(
        cls, arrays: Mapping[str, np.ndarray], source: str = "<arrays>", prefix: str = ""
    ) -> MRAN:
        """Rebuild from `to_arrays` output, the arrays whose keys start with `prefix`;
        ConfigError naming `source` and the field (its key) if they are not an `MranFile`."""
        return cls.from_file(validate(MranFile, nested(arrays, source, prefix), source, prefix))

    @classmethod
    def from_file(cls, saved: MranFile) -> MRAN:
        """The model a validated `MranFile` describes."""
        model = cls(**saved.model_dump(include=set(MranParams.model_fields)))
        model.n_inputs_, model.n_outputs_ = saved.n_inputs, saved.n_outputs
        model.theta_ = saved.theta.astype(float).copy()
        model.P_ = saved.P.astype(float).copy()
        model.error_window_ = deque((float(v) for v in saved.error_window), maxlen=model.window)
        model.prune_counts_ = saved.prune_counts.astype(np.int64).copy()
        model.n_seen_ = saved.n_seen
        return model

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write one .npz (exactly at `path`, atomically); read back with `MRAN.load`.

        Raises OSError naming the file when it cannot be written."""
        write_npz(path, self.to_arrays())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> MRAN:
        """Read a file written by `save`; ConfigError naming the file and field on anything wrong."""
        return cls.from_arrays(read_npz(path), source=str(path))


def _add_to_diagonal(square: np.ndarray, value: float) -> None:
    """`square`'s diagonal += `value`, in place: through a strided view of a C-contiguous array
    (`.flat` with a step does the same additions through an iterator, at several times the cost)."""
    if square.flags.c_contiguous:
        square.reshape(-1)[:: square.shape[0] + 1] += value
    else:
        square.flat[:: square.shape[0] + 1] += value


@functools.lru_cache(maxsize=8)
def _eye(m: int) -> np.ndarray:
    """The m x m identity, read-only, made once: the EKF needs it on every step."""
    eye = np.eye(m)
    eye.setflags(write=False)
    return eye


def _positive_definite(P: np.ndarray) -> bool:
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return False
    return True
