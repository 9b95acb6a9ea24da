"""The command line's reference page, from the parser itself: every command's `--help`.

The docs site builds its "Command line" page from this (tools/mkdocs_hooks.py), so the page
says what the parser accepts, never what someone remembered it to.
"""

from __future__ import annotations

import argparse
import contextlib
import os
from collections.abc import Iterator

WIDTH = "100"  # argparse wraps to $COLUMNS; the page should not depend on the builder's terminal


def _commands(parser: argparse.ArgumentParser, name: str) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _commands(sub, f"{name} {sub_name}")


def render_cli_reference() -> str:
    """Markdown: one section per command and subcommand, each its `--help` text verbatim.

    Returns:
        the page's text (no trailing front matter).
    """
    from pointing.cli.main import _parser

    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = WIDTH
    try:
        out: list[str] = []
        for name, parser in _commands(_parser(), "pointing"):
            out += [f"### `{name}`", "", "```", parser.format_help().rstrip(), "```", ""]
        return "\n".join(out)
    finally:
        with contextlib.suppress(KeyError):
            del os.environ["COLUMNS"]
        if saved is not None:
            os.environ["COLUMNS"] = saved
