"""Files shipped with the package for users to take away: the Foxglove layouts for a
session and the example configs (`pointing layout`, `pointing config --example`)."""

from __future__ import annotations

from importlib import resources

LAYOUTS = {"foxglove": "foxglove-layout.json", "studio-1.48": "foxglove-layout-studio-1.48.json"}
# name -> (file, what it is)
EXAMPLE_CONFIGS = {
    "other-arm": ("other-arm.toml", "a different arm given only by config (links 0.16 / 0.22 m, other limits and eye)"),
}


def text(name: str) -> str:
    """One shipped file's text, by its file name.

    Raises:
        FileNotFoundError: the package holds no such file.
    """
    return resources.files(__name__).joinpath(name).read_text(encoding="utf-8")


def example_config(name: str) -> str:
    """An example config's TOML text.

    Raises:
        KeyError: no example of that name (`EXAMPLE_CONFIGS` lists them).
    """
    return text(EXAMPLE_CONFIGS[name][0])
