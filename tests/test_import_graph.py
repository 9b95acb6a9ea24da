"""The import rule of docs/ARCHITECTURE.md, checked on the imports themselves.

The document lists the layers, top first, in its `layers` block; a unit may import only
units of layers below its own (never a peer of its layer, never one above). Every import
counts: at module level, inside a function (a lazy import is still a dependency) and under
TYPE_CHECKING (a type names what it couples to).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("pointing", "hal", "firmware_iface", "sim_backend", "calibration", "segmentation")
SPLIT = {"pointing", "hal"}  # packages whose subpackages are units of their own
ROOT_NAMES = {"pointing": "pointing.base", "hal": "hal"}  # their top-level modules' unit


def layers() -> list[set[str]]:
    text = (REPO / "docs" / "ARCHITECTURE.md").read_text()
    block = re.search(r"```layers\n(.*?)```", text, re.S)
    assert block, "docs/ARCHITECTURE.md has no ```layers block"
    rows = [line.split("#")[0].split() for line in block.group(1).splitlines()]
    return [set(row) for row in rows if row]


def module_of(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_module(name: str) -> bool:
    base = REPO.joinpath(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def unit_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] not in PACKAGES:
        return None
    if parts[0] not in SPLIT:
        return parts[0]
    if len(parts) == 1:
        return "pointing.api" if parts[0] == "pointing" else "hal"  # the package itself: its public face
    if (REPO / parts[0] / parts[1]).is_dir():
        return f"{parts[0]}.{parts[1]}"
    return ROOT_NAMES[parts[0]]


def imported(path: Path) -> set[str]:
    """The modules a file imports (`from a import b` is a.b where b is a module)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            for alias in node.names:
                name = f"{node.module}.{alias.name}"
                found.add(name if is_module(name) else node.module)
    return found


def edges() -> dict[tuple[str, str], list[str]]:
    found: dict[tuple[str, str], list[str]] = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            source = unit_of(module_of(path))
            assert source is not None
            for module in imported(path):
                target = unit_of(module)
                if target is not None and target != source:
                    found.setdefault((source, target), []).append(str(path.relative_to(REPO)))
    return found


def test_every_unit_is_in_one_layer():
    rows = layers()
    named = [unit for row in rows for unit in row]
    assert len(named) == len(set(named)), "a unit is listed in two layers"
    units = {unit_of(module_of(p)) for package in PACKAGES for p in (REPO / package).rglob("*.py")}
    assert units == set(named), f"layers block: missing {units - set(named)}, unknown {set(named) - units}"


def test_no_import_points_up_or_sideways():
    rank = {unit: i for i, row in enumerate(layers()) for unit in row}
    wrong = [f"{source} -> {target} ({', '.join(files)})" for (source, target), files in sorted(edges().items())
             if rank[target] <= rank[source]]
    assert not wrong, "imports against docs/ARCHITECTURE.md's layers:\n" + "\n".join(wrong)


def test_the_rule_names_a_lazy_import_that_points_up(tmp_path):
    # The check can fail: a function of hal importing the learner lazily is an edge it sees,
    # and one its ranks refuse.
    probe = tmp_path / "probe.py"
    probe.write_text("def f():\n    from pointing.learner import mran\n    import pointing.run.runner\n")
    assert {unit_of(m) for m in imported(probe)} == {"pointing.learner", "pointing.run"}
    rank = {unit: i for i, row in enumerate(layers()) for unit in row}
    assert rank["pointing.learner"] < rank["hal"] and rank["pointing.run"] < rank["hal"]
