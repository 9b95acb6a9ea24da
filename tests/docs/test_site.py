"""The documentation site builds with `mkdocs build --strict` (every link, anchor and API
reference resolves), its generated pages hold every command and every config key, and the
README keeps its promises: at most 150 lines, the two commands first, links that resolve."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from pointing.cli.main import _parser
from pointing.setup.defaults import render_defaults

# One build of the site for the module: its tests stay on one xdist worker (--dist loadgroup).
pytestmark = pytest.mark.xdist_group("docs-site")
ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-f", str(ROOT / "mkdocs.yml"),
                           "-d", str(out)], capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert done.returncode == 0, done.stdout + done.stderr
    assert "WARNING" not in done.stderr, done.stderr
    return out


def test_the_cli_page_holds_every_commands_help(site: Path) -> None:
    page = (site / "reference" / "cli" / "index.html").read_text(encoding="utf-8")
    commands = next(a for a in _parser()._actions if a.dest == "command").choices
    for name, sub in commands.items():
        assert f"<code>pointing {name}</code>" in page, name
        for action in sub._actions:
            for flag in action.option_strings:
                assert flag in page, (name, flag)


def test_the_config_page_holds_every_default_key(site: Path) -> None:
    page = (site / "reference" / "config" / "index.html").read_text(encoding="utf-8")
    sections = re.findall(r"^\[([a-z0-9_.-]+)\]$", render_defaults(), re.M)
    keys = re.findall(r"^#? ?([a-z0-9_]+) = ", render_defaults(), re.M)
    assert sections and keys
    for name in sections:
        # a table of free keys (`[arm.held_deg]`) is one row of its parent's table
        assert f"<code>[{name}]</code>" in page or f"<code>{name.rsplit('.', 1)[-1]}</code>" in page, name
    for key in keys:  # a free table's keys are in its row's default (`j3 = 0.0, ...`)
        assert f"<code>{key}</code>" in page or f"{key} = " in page, key


def test_the_api_page_documents_every_public_name(site: Path) -> None:
    import pointing

    page = (site / "reference" / "api" / "index.html").read_text(encoding="utf-8")
    for name in pointing.__all__:
        if name != "__version__":
            home = pointing._HOMES[name]
            assert f'id="{home}.{name}"' in page, name


def test_the_readme_is_short_and_opens_with_the_two_commands() -> None:
    assert len(README.splitlines()) <= 150
    first_block = README.split("```")[1].strip().splitlines()
    setup = ("python3 -m venv .venv && .venv/bin/pip install -q 'uv>=0.9,<1' "
             "&& .venv/bin/uv pip install -q --python .venv")
    assert first_block == [
        f"{setup} -e . && .venv/bin/pointing run",
        f"{setup} -e '.[test]' && .venv/bin/python -m pytest",
    ]
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").strip().splitlines()
    assert ci[-1] == first_block[1], "CI runs the README's test command verbatim"


def test_the_readme_says_nothing_of_commits_builds_or_issues_and_its_links_resolve() -> None:
    assert not re.search(r"\b(commit|build|issue)s?\b|\b[0-9a-f]{7,40}\b", README, re.I), "README history"
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README)
    assert links
    for link in links:
        assert (ROOT / link).exists(), link
