"""Flag types that refuse bad values at the command line, naming the flag (argparse adds it).

Bounds come from the config schema's own fields, so `--seed` and `seed = ...` in a file
allow exactly the same values.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pydantic


def _bound(model: type[pydantic.BaseModel], field: str, bound: object) -> float:
    """A schema bound as a number; TypeError names the field when it is something else."""
    if isinstance(bound, bool) or not isinstance(bound, (int, float)):
        raise TypeError(f"{model.__name__}.{field}: bound {bound!r} is not a number")
    return bound


def _bounds(model: type[pydantic.BaseModel], field: str) -> tuple[float | None, float | None, bool, bool]:
    import annotated_types  # with the schema, when a flag is parsed: `--help` stays quick

    low: float | None = None
    high: float | None = None
    low_open = high_open = False
    for rule in model.model_fields[field].metadata:
        if isinstance(rule, annotated_types.Ge):
            low = _bound(model, field, rule.ge)
        elif isinstance(rule, annotated_types.Gt):
            low, low_open = _bound(model, field, rule.gt), True
        elif isinstance(rule, annotated_types.Le):
            high = _bound(model, field, rule.le)
        elif isinstance(rule, annotated_types.Lt):
            high, high_open = _bound(model, field, rule.lt), True
    return low, high, low_open, high_open


def _number(value: float | None, infinity: str) -> str:
    if value is None:
        return infinity
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


def _allowed(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    left = "(" if low_open else "["
    right = ")" if high_open else "]"
    return f"{left}{_number(low, '-inf')}, {_number(high, 'inf')}{right}"


def int_of(model: Callable[[], type[pydantic.BaseModel]], field: str) -> Callable[[str], int]:
    """An integer within the bounds the schema gives `model().field`; the model is looked up
    only when a value is parsed."""

    def parse(text: str) -> int:
        low, high, low_open, high_open = _bounds(model(), field)
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
        too_low = low is not None and (value <= low if low_open else value < low)
        too_high = high is not None and (value >= high if high_open else value > high)
        if too_low or too_high:
            raise argparse.ArgumentTypeError(
                f"must lie in {_allowed(low, high, low_open, high_open)}, got {value}")
        return value

    return parse


def finite_float(text: str) -> float:
    """A finite number: nan and inf are never a position or a length."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value
