"""One error type for every file we read, with the file, the key and what is allowed."""

from __future__ import annotations

import datetime
import difflib
import json
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, TypeVar, get_args

import pydantic

from hal.config_error import MESSAGE_CHARS, ConfigError, shorten  # noqa: F401 - where most readers import them

M = TypeVar("M", bound=pydantic.BaseModel)


def _dotted(loc: tuple[Any, ...]) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, int) and parts:
            parts[-1] += f"[{item}]"
        else:
            parts.append(str(item))
    return ".".join(parts)


MAX_FILE_BYTES = 1 << 20  # a config or calibration is a few kB; anything near this is not one
MAX_DEPTH = 8  # the deepest table or array any of our schemas has is 4 levels down


def validate(model: type[M], data: Mapping[str, Any], source: str, prefix: str = "") -> M:
    """Validate `data` against `model`, turning the first problem into a ConfigError.

    Strict: a boolean or a string is never taken for a number (TOML says what type a value
    is, so a coerced one is a mistake in the file), while a whole number is a valid float and
    an array a valid tuple. A table given in part keeps the defaults of the keys it leaves out.
    """
    try:
        merged = merge_defaults(model, dict(data))
        try:
            # JSON mode is pydantic's strict mode that still takes an array for a tuple.
            text = json.dumps(merged, default=_plain)
        except TypeError:  # values of our own types (a caller's, never a file's): lax Python mode
            return model.model_validate(merged)
        return model.model_validate_json(text, strict=True)
    except RecursionError:
        raise ConfigError(source, prefix or "(top level)", f"nested deeper than {MAX_DEPTH} levels") from None
    except pydantic.ValidationError as exc:
        first = exc.errors(include_url=False)[0]
        loc = tuple(x for x in first["loc"] if not (isinstance(x, str) and x.startswith("function-")))
        key = ".".join(p for p in (prefix, _dotted(loc)) if p)
        message = first["msg"].removeprefix("Value error, ")
        # Checks across several keys name the key they blame as "dotted.key: problem".
        named = re.match(r"^([A-Za-z_][\w.]*): (.*)$", message)
        if named and "." in named.group(1):
            key = ".".join(p for p in (prefix, _dotted(loc), named.group(1)) if p)
            message = named.group(2)
        if first["type"] == "extra_forbidden":
            allowed = _allowed_keys(model, loc)
            # the likely fix first: the list of allowed keys may be shortened away
            close = difflib.get_close_matches(str(loc[-1]), allowed, n=1) if loc else []
            hint = f"; did you mean {close[0]!r}?" if close else ""
            message = f"unknown key{hint} (allowed: " + ", ".join(allowed) + ")"
        raise ConfigError(source, key or "(top level)", message) from None


def _plain(value: object) -> str:
    if isinstance(value, (datetime.date, datetime.time)):
        return value.isoformat()  # refused below as a string where a number belongs
    raise TypeError(type(value).__name__)


def merge_defaults(model: type[pydantic.BaseModel], data: dict[str, Any]) -> dict[str, Any]:
    """`data` with every sub-table a model gives a default for filled in from that default:
    `[vision.hand] saturation_min = 0.5` keeps the default hue range. Free-form tables (a
    dict field, such as the held joints) are taken as given, whole."""
    merged = dict(data)
    for name, field in model.model_fields.items():
        given = merged.get(name)
        default = field.get_default(call_default_factory=True)
        # Only a field of one model type: in a union (a USB camera or a file) the table
        # given chooses the variant, and another variant's defaults do not belong in it.
        if isinstance(given, dict) and isinstance(default, pydantic.BaseModel) and field.annotation is type(default):
            base = default.model_dump(mode="json")
            merged[name] = {**base, **merge_defaults(type(default), given)}
    return merged


def _allowed_keys(model: type[pydantic.BaseModel], loc: tuple[Any, ...]) -> list[str]:
    current: Any = model
    for part in loc[:-1]:
        field = getattr(current, "model_fields", {}).get(part)
        if field is None:
            return []
        current = _model_in(field.annotation)
    return sorted(getattr(current, "model_fields", {}))


def _model_in(annotation: Any) -> Any:
    """The model inside an optional section (`Section | None`), or the annotation itself."""
    for arg in get_args(annotation):
        if isinstance(arg, type) and issubclass(arg, pydantic.BaseModel):
            return arg
    return annotation


def interval(value: tuple[float, float], low: float, high: float, unit: str) -> tuple[float, float]:
    """A validator body for a [lower, upper] pair: both ends inside [low, high], lower < upper."""
    a, b = value
    if not (low <= a <= high and low <= b <= high):
        raise ValueError(f"both ends must lie in [{low:g}, {high:g}] {unit}, got [{a:g}, {b:g}]")
    if a >= b:
        raise ValueError(f"lower end must be below upper end, got [{a:g}, {b:g}] {unit}")
    return value


def bus_ids(value: tuple[int, ...], low: int, high: int, what: str, note: str = "") -> tuple[int, ...]:
    """A validator body for the ids of the devices on one bus: each in [low, high] (`note`
    says why, if it must), no two alike."""
    if any(not low <= i <= high for i in value):
        raise ValueError(f"{what} must be in {low}..{high}{note}, got {list(value)}")
    if len(set(value)) != len(value):
        raise ValueError(f"{what} must be distinct, got {list(value)}")
    return value


def signs(value: tuple[int, ...]) -> tuple[int, ...]:
    """A validator body for per-joint directions: +1 or -1 each."""
    if any(d not in (1, -1) for d in value):
        raise ValueError(f"each direction must be 1 or -1, got {list(value)}")
    return value


ShoulderRangeDeg = Annotated[tuple[float, float], pydantic.AfterValidator(lambda v: interval(v, -180.0, 180.0, "deg"))]
"""A J1 range [lower, upper], deg, as every file writes it."""
ElbowRangeDeg = Annotated[tuple[float, float], pydantic.AfterValidator(lambda v: interval(v, 0.0, 180.0, "deg"))]
"""A J2 (interior elbow) range [lower, upper], deg; 180 is a straight arm."""


def read_toml(path: Path) -> dict[str, Any]:
    """A TOML file's tables, or a ConfigError naming the file and what is wrong with it."""
    source = str(path)
    try:
        size = Path(path).stat().st_size
        if size > MAX_FILE_BYTES:
            raise ConfigError(source, "", f"{size} bytes is too large for this file (at most {MAX_FILE_BYTES})")
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(source, "", "file not found") from None
    except (UnicodeDecodeError, IsADirectoryError, PermissionError) as exc:
        raise ConfigError(source, "", f"cannot be read as UTF-8 text ({exc.__class__.__name__})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "", f"malformed TOML: {exc}") from None
    except ConfigError:
        raise
    except ValueError as exc:  # tomllib's int(): more digits than Python converts (4300)
        raise ConfigError(source, "", f"malformed TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(source, "", f"nested deeper than {MAX_DEPTH} levels") from None
    check_depth(data, source)
    return data


def check_depth(value: object, source: str, depth: int = 0, key: str = "") -> None:
    """Refuse tables and arrays nested deeper than any schema of ours goes."""
    if depth > MAX_DEPTH:
        raise ConfigError(source, key or "(top level)", f"nested deeper than {MAX_DEPTH} levels")
    if isinstance(value, dict):
        for k, v in value.items():
            check_depth(v, source, depth + 1, f"{key}.{k}" if key else str(k))
    elif isinstance(value, list):
        for v in value:
            check_depth(v, source, depth + 1, key)


class Strict(pydantic.BaseModel):
    """Base of every file schema: unknown keys refused, values never coerced from strings."""

    model_config = pydantic.ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
