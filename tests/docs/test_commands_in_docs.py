"""What the README and the docs show works as shown: every command line uses flags its command
has, and every config they hold or show loads. A newcomer who copies one gets the command or
the config, not a refusal of a flag or key renamed or removed since."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from pointing.cli.main import _parser

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
# `pointing` (or `python -m pointing.cli`) and what follows it on its line, up to the end of
# its code span, a table cell's bar or a closing parenthesis.
COMMAND = re.compile(r"(?:^|[\s`(])(?:\.venv/bin/)?pointing(?:\.cli)?((?:[ \t]+[^\s`|)]+)*)")
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9.-]*[a-z0-9]")


def _commands(parser: argparse.ArgumentParser, words: tuple[str, ...] = ()) -> dict[tuple[str, ...], set[str]]:
    """Each command's words ((), ("run",), ("emulate", "cia402"), ...) and the flags it takes."""
    found = {words: {o for action in parser._actions for o in action.option_strings}}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found.update(_commands(sub, (*words, name)))
    return found


COMMANDS = _commands(_parser())


def _lines(text: str) -> list[tuple[int, str]]:
    """The text's lines, numbered from 1, a shell line continued by a backslash read as one."""
    lines: list[tuple[int, str]] = []
    held: tuple[int, str] | None = None
    for number, line in enumerate(text.splitlines(), 1):
        if held is not None:
            number, line = held[0], held[1] + " " + line.strip()
        held = (number, line[:-1]) if line.endswith("\\") else None
        if held is None:
            lines.append((number, line))
    return lines


def _wrong(text: str) -> list[str]:
    """Each flag of a command line in `text` that its command does not take, with its line."""
    wrong = []
    for number, line in _lines(text):
        for match in COMMAND.finditer(line):
            tokens = match.group(1).split()
            words: tuple[str, ...] = ()
            while tokens and (*words, tokens[0]) in COMMANDS:
                words = (*words, tokens.pop(0))
            if not words:
                continue  # prose: "pointing at the object"
            wrong += [f"{number}: pointing {' '.join(words)} has no {flag}"
                      for flag in FLAG.findall(" ".join(tokens))
                      if flag not in COMMANDS[words] and flag not in COMMANDS[()]]
    return wrong


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_every_flag_a_page_shows_is_its_commands(page: Path) -> None:
    wrong = _wrong(page.read_text(encoding="utf-8"))
    assert not wrong, "\n".join(f"{page.relative_to(ROOT)}:{w}" for w in wrong)


def test_the_check_names_a_flag_its_command_does_not_take() -> None:
    text = ("Run `pointing run --seed 1 --sede 2`, then\n\n```\npointing sweep --seeds 0-3 \\\n"
            "    --config a.toml --wiht b.toml --out DIR\n.venv/bin/pointing emulate cia402 --nodes 2 --ids 1\n```\n"
            "and the arm is pointing --at nothing.\n")
    assert _wrong(text) == ["1: pointing run has no --sede", "4: pointing sweep has no --wiht",
                            "6: pointing emulate cia402 has no --ids"]


CONFIGS = sorted((ROOT / "docs").glob("*.toml"))


def _toml_blocks() -> list[tuple[str, str]]:
    """Each ```toml block of the pages: where it starts (page:line) and its text."""
    blocks = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for match in re.finditer(r"```toml\n(.*?)```", text, re.S):
            line = text.count("\n", 0, match.start()) + 1
            blocks.append((f"{page.relative_to(ROOT)}:{line}", match.group(1)))
    return blocks


@pytest.mark.parametrize("config", CONFIGS, ids=[c.name for c in CONFIGS])
def test_every_config_in_the_docs_folder_loads(config: Path) -> None:
    from pointing.setup.config import load

    load(config)  # a ConfigError names the file and the field


@pytest.mark.parametrize(("where", "block"), _toml_blocks(), ids=[w for w, _ in _toml_blocks()])
def test_every_toml_block_a_page_shows_is_a_config(tmp_path: Path, where: str, block: str) -> None:
    from pointing.setup.config import load

    (tmp_path / "pointing.toml").write_text(block, encoding="utf-8")
    load(tmp_path / "pointing.toml")
