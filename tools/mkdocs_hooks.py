"""MkDocs hooks: the reference pages' generated parts, made when the site is built.

`<!-- config-reference -->` becomes the tables `pointing config --defaults` is made from
(pointing.setup.defaults), `<!-- cli-reference -->` every command's `--help`
(pointing.cli.reference): generated, never pasted, so they cannot drift from the code.
"""

from __future__ import annotations

from typing import Any

MARKERS = {
    "<!-- config-reference -->": ("pointing.setup.defaults", "render_reference"),
    "<!-- cli-reference -->": ("pointing.cli.reference", "render_cli_reference"),
}


def on_page_markdown(markdown: str, **_: Any) -> str:
    import importlib

    for marker, (module, function) in MARKERS.items():
        if marker in markdown:
            markdown = markdown.replace(marker, getattr(importlib.import_module(module), function)())
    return markdown
