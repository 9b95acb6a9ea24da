"""`pointing config --defaults`: the complete default pointing.toml, every key commented."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pydantic
import tomli_w

from pointing.setup.config import Config, section_defaults

HEADER = """\
# pointing.toml: the developmental pointing experiment (Chao et al., 2014).
# Units are in the key names (_m metres, _deg degrees, _px pixels, _s seconds).
# "(paper)" marks the paper's own constants; "(ours)" marks our reading where it is silent.
"""

# A comment above a section whose keys alone do not say what it is for.
SECTION_COMMENTS = {
    "record": "# What the run keeps of itself in DIR/session.mcap (opens in Foxglove; `pointing replay DIR`\n"
              "# re-runs the learner from it). Recording never changes the run: it is not in the config hash.\n"
              "# frame_stride 20: a kept frame is rendered whole (about 10 ms), a look's own only around the\n"
              "# balls; one in 20 keeps recording within 10 % of the run's time.",
}


def _value(key: str, value: Any) -> str:
    if isinstance(value, (list, tuple)):
        items = ", ".join(tomli_w.dumps({"v": v}).strip().removeprefix("v = ") for v in value)
        return f"{key} = [{items}]"
    return tomli_w.dumps({key: value}).strip()


Entry = tuple[str, "pydantic.fields.FieldInfo", Any]


def _sections(model: pydantic.BaseModel, name: str) -> Iterator[tuple[str, list[Entry]]]:
    """Each section of `model` as (its dotted name, its plain keys), tables after the keys that
    hold them; plain values first within a section, since after a [table] header they would
    belong to that table. The one walk both the TOML and the reference page are made from."""
    scalars, tables = [], []
    for key, field in type(model).model_fields.items():
        value = getattr(model, key)
        if isinstance(value, pydantic.BaseModel):
            tables.append((key, value))
        else:
            scalars.append((key, field, value))
    yield name, sorted(scalars, key=lambda item: isinstance(item[2], dict))
    for key, sub in tables:
        yield from _sections(sub, f"{name}.{key}" if name else key)


def _every_section() -> Iterator[tuple[str, list[Entry]]]:
    yield from _sections(Config(), "")
    for name, options in section_defaults().items():
        yield from _sections(options, name)


def _toml_section(name: str, scalars: list[Entry], lines: list[str]) -> None:
    if name and scalars:
        lines.append("")
        if name in SECTION_COMMENTS:
            lines.append(SECTION_COMMENTS[name])
        lines.append(f"[{name}]")
    for key, field, value in scalars:
        if isinstance(value, dict):
            lines.append(f"\n# {field.description}")
            lines.append(f"[{name}.{key}]" if name else f"[{key}]")
            lines.extend(_value(k, v) for k, v in value.items())
            continue
        comment = f"  # {field.description}" if field.description else ""
        if value is None:  # TOML has no null: an unset option is shown commented out
            lines.append(f"# {key} = (unset){comment}")
            continue
        lines.append(_value(key, value) + comment)


def render_defaults() -> str:
    """The default configuration as commented TOML that `load` reads back unchanged."""
    lines = [HEADER.rstrip()]
    for name, scalars in _every_section():
        _toml_section(name, scalars, lines)
    return "\n".join(lines) + "\n"


def render_reference() -> str:
    """The same keys, defaults and comments as `render_defaults`, as Markdown: one table per
    section (the docs' configuration reference is built from this at `mkdocs build`)."""
    out: list[str] = []
    for name, scalars in _every_section():
        if not scalars:
            continue
        out += [f"### `[{name}]`" if name else "### top level", ""]
        if name in SECTION_COMMENTS:
            out += [" ".join(line.lstrip("# ") for line in SECTION_COMMENTS[name].splitlines()), ""]
        out += ["| key | default | meaning |", "| --- | --- | --- |"]
        for key, field, value in scalars:
            shown = "(unset)" if value is None else _value(key, value).split(" = ", 1)[1]
            if isinstance(value, dict):
                shown = ", ".join(_value(k, v) for k, v in value.items()) or "{}"
            cell = shown.replace("|", "\\|")
            out.append(f"| `{key}` | `{cell}` | {(field.description or '').replace('|', '/')} |")
        out.append("")
    return "\n".join(out)
