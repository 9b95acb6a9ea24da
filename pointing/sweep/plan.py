"""The sweep's grid: which configs, which seeds, and where each (config, seed) run lives."""

from __future__ import annotations

import argparse
import re
from dataclasses import dataclass, field
from pathlib import Path

import tomli_w

from hal.config_schema import ConfigError, read_toml
from hal.files import atomic_write_text
from pointing.setup.config import Config, as_dict, config_hash, derive, load
from pointing.setup.flags import int_of

DEFAULTS = "defaults"  # `--config defaults`: the built-in defaults, as `pointing run` without --config
FIXED = "config.toml"  # DIR/<label>/config.toml: the config every run of that label is started with
STOP = ".stop"  # DIR/.stop: a stopped sweep's word to its runs on other machines (the Dask engine)
_HEADER = "# The resolved configuration this sweep's runs are started with, as the sweep read it when it started.\n"
MAX_SEEDS = 10_000  # far past any study; a typo such as 0-4000000000 is refused, not started
_PART = re.compile(r"^([0-9]+)(?:-([0-9]+))?$")
_seed = int_of(lambda: Config, "seed")  # the bounds `--seed` and `seed = ...` allow, from the schema


def parse_seeds(text: str) -> list[int]:
    """`0-31`, `7` or `0,3,5-7`: seeds in the order given, each once, each a valid run seed."""
    allowed = "comma-separated seeds or ranges A-B with A <= B, e.g. 0-31 or 0,3,5-7"
    seeds: list[int] = []
    seen: set[int] = set()
    for part in text.split(","):
        match = _PART.match(part.strip())
        if match is None:
            raise ConfigError("--seeds", repr(text), f"{part.strip()!r} is not a seed or a range ({allowed})")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) is not None else first
        if first > last:
            raise ConfigError("--seeds", repr(text), f"range {part.strip()} runs backwards ({allowed})")
        for end in (first, last):
            try:
                _seed(str(end))
            except argparse.ArgumentTypeError as exc:
                raise ConfigError("--seeds", repr(text), f"seed {exc}") from None
        if last - first + 1 + len(seeds) > MAX_SEEDS:
            raise ConfigError("--seeds", repr(text), f"more than {MAX_SEEDS} seeds")
        for seed in range(first, last + 1):
            if seed in seen:
                raise ConfigError("--seeds", repr(text), f"seed {seed} is given twice")
            seen.add(seed)
            seeds.append(seed)
    return seeds


@dataclass(frozen=True)
class SweptConfig:
    """One config of the sweep: its file (None: the defaults), the overlay laid over it
    (`--with`), and the name of its folder."""

    path: Path | None
    label: str  # stem plus a short hash: two files both called pointing.toml do not share runs
    config_hash: str
    # The TOML the runs get, resolved from the one reading of the file that the hash is of.
    resolved: str = field(compare=False, repr=False)
    overlay: Path | None = None

    @property
    def shown(self) -> str:
        base = DEFAULTS if self.path is None else str(self.path)
        return base if self.overlay is None else f"{base} + {self.overlay}"


@dataclass(frozen=True)
class Task:
    """One run of the sweep; plain values only, so it travels to a process or a cluster."""

    label: str
    config: str  # the sweep's fixed copy (FIXED), never the file the user may be editing
    seed: int
    run_dir: str
    log: str
    stop_file: str


def swept_configs(paths: list[Path] | None, overlay: Path | None = None) -> list[SweptConfig]:
    """Each config read and resolved once here, so a bad file is refused before any run starts,
    and what is hashed is what the runs get (`fix`), whatever happens to the file later.
    `overlay` (`--with`), when given, is laid over each of them key by key (`derive`): one
    reading of the paper swept on several arms without a file per pair.

    Raises ConfigError naming the file (and its field) that cannot be a config, the overlay
    when it cannot be laid over one of them, or the second of two that are the same
    configuration."""
    chosen: list[Path | None] = [None if str(p) == DEFAULTS else p for p in paths] if paths else [None]
    changes = None if overlay is None else read_toml(overlay)
    configs: list[SweptConfig] = []
    for path in chosen:
        config = load(path)
        if changes is not None:
            config = derive(config, changes, f"{overlay} (--with, over {path or DEFAULTS})")
        digest = config_hash(config)
        stem = DEFAULTS if path is None else (path.stem or "config")
        if overlay is not None:
            stem = f"{stem}+{overlay.stem or 'with'}"
        twin = next((c for c in configs if c.config_hash == digest), None)
        if twin is not None:
            # The same config twice would only make copies of the same runs.
            raise ConfigError("--config", str(path or DEFAULTS), f"is the same configuration as {twin.shown}; "
                                                                  "give each configuration once")
        configs.append(SweptConfig(path, f"{stem}-{digest[:8]}", digest, _HEADER + tomli_w.dumps(as_dict(config)),
                                   overlay))
    return configs


def fix(configs: list[SweptConfig], out: Path) -> None:
    """Write each config as the sweep read it to DIR/<label>/config.toml (atomically), the file
    its runs are started with: a file edited while the sweep runs cannot give one label runs
    of two configs. The defaults too, which an edited or upgraded build could move. Written
    anew by every sweep on DIR (under its lock): the runs it finds made are judged against
    it, and a run resumes with the config.toml of its own directory.

    Raises OSError when DIR cannot be written."""
    for c in configs:
        atomic_write_text(out / c.label / FIXED, c.resolved)


def tasks(configs: list[SweptConfig], seeds: list[int], out: Path) -> list[Task]:
    """Config by config, seed by seed: the order the runs are handed out and listed. Absolute
    paths: a cluster's workers do not start where the sweep was started."""
    root = out.resolve()
    return [
        Task(label=c.label, config=str(root / c.label / FIXED), seed=seed, run_dir=str(root / c.label / f"seed-{seed}"),
             log=str(root / c.label / f"seed-{seed}.log"), stop_file=str(root / STOP))
        for c in configs for seed in seeds
    ]
