"""The `pointing` command line: one module per command, parsed in `main`."""

from pointing.cli.main import main

__all__ = ["main"]
