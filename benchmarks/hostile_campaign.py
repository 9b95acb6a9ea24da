"""The hostile campaign's slow families, as a script: a stop at any moment of a run, a memory
or file-size limit at any size, and what must hold after each.

A script, not a test (each case is a whole run, its resume and its replay):

    .venv/bin/python benchmarks/hostile_campaign.py [--cases N] [--seed S] [--episodes E]

The suite tries each family at chosen moments (tests/pointing/test_stops_outside_the_loop.py,
test_signals_and_writers.py, test_file_size_limit.py, test_recording_corruption.py); this
script tries them at random moments and sizes, where a race would show. For every case:

* the command ends with a documented exit code (0, 1, 2, or 128 + the signal; -9 for a kill)
  and, unless killed, with one `pointing:` line and no traceback or internal error;
* the run directory is then a run that resumes (or is finished), or one a new run may use;
* the resumed (or re-made) run's metrics equal the uninterrupted run's, wall time aside, and
  `pointing replay` of it says identical.

Prints one row per case and a summary; exits 1 if any case broke a property.
"""

from __future__ import annotations

import argparse
import json
import random
import resource
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tests.pointing.run_helpers import comparable

STOPS = {"SIGINT": [signal.SIGINT], "SIGTERM": [signal.SIGTERM], "SIGHUP": [signal.SIGHUP],
         "SIGKILL": [signal.SIGKILL], "SIGINT x2": [signal.SIGINT, signal.SIGINT]}
DOCUMENTED = {0, 1, 2, 129, 130, 143, -9}


def _command(*args: str) -> list[str]:
    return [sys.executable, "-m", "pointing.cli", *args]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(_command(*args), capture_output=True, text=True, stdin=subprocess.DEVNULL, check=False)


@dataclass
class Case:
    family: str
    what: str
    code: int = 0
    broken: str = ""


def _said_properly(code: int, stderr: str) -> str:
    """'' when the ending is one documented line, else what is wrong."""
    if code not in DOCUMENTED:
        return f"exit code {code} is not documented"
    if "Traceback" in stderr or "internal error" in stderr:
        return "a traceback or an internal error: " + stderr.strip().splitlines()[-1][:160]
    if code not in (0, -9):
        last = stderr.strip().splitlines()[-1] if stderr.strip() else ""
        if not last.startswith("pointing: "):
            return f"ended without its one line (last: {last[:120]!r})"
    return ""


def _completes(out: Path, baseline: dict[str, Any], config: Path) -> str:
    """'' when the directory resumes (or is re-made) to the uninterrupted end and replays identical."""
    if (out / "config.toml").exists():
        done = _run("run", "--resume", str(out))
        if done.returncode != 0 and "no checkpoint" in done.stderr:
            done = _run("run", "--config", str(config), "--out", str(out))
    else:
        done = _run("run", "--config", str(config), "--out", str(out))
    if done.returncode != 0:
        return f"resume/re-run failed ({done.returncode}): {done.stderr.strip().splitlines()[-1][:160]}"
    got = comparable(json.loads((out / "metrics.json").read_text()))
    if got != baseline:
        differ = sorted(k for k in set(got) | set(baseline) if got.get(k) != baseline.get(k))
        return f"metrics differ from the uninterrupted run in {differ}"
    replay = _run("replay", str(out))
    if replay.returncode != 0:
        return f"replay says {replay.returncode}: {replay.stderr.strip().splitlines()[-1][:160]}"
    return ""


def _stopped(config: Path, out: Path, stop: list[int], after_s: float) -> tuple[int, str]:
    process = subprocess.Popen(_command("run", "--config", str(config), "--out", str(out)),
                               stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(after_s)  # a script, not a test: the moment is the variable under study
    for i, signum in enumerate(stop):
        if i:
            time.sleep(0.01)
        if process.poll() is None:
            process.send_signal(signum)
    _, err = process.communicate()
    return process.returncode, err


def _limited(config: Path, out: Path, which: int, size: int) -> tuple[int, str]:
    def limit() -> None:
        resource.setrlimit(which, (size, size))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a file-size limit is an error, as on a full disk

    done = subprocess.run(_command("run", "--config", str(config), "--out", str(out)), capture_output=True,
                          text=True, stdin=subprocess.DEVNULL, preexec_fn=limit, check=False)
    return done.returncode, done.stderr


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=5, help="cases per family (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="the campaign's own random moments and sizes")
    parser.add_argument("--episodes", type=int, default=3, help="episodes of each run (default 3)")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    root = Path(tempfile.mkdtemp(prefix="pointing-campaign-"))
    config = root / "pointing.toml"
    config.write_text(f"[learner]\nepisodes = {args.episodes}\n")
    started = time.monotonic()
    first = _run("run", "--config", str(config), "--out", str(root / "uninterrupted"))
    if first.returncode != 0:
        print(first.stderr)
        return 1
    wall = time.monotonic() - started
    baseline = comparable(json.loads((root / "uninterrupted" / "metrics.json").read_text()))
    print(f"uninterrupted run: {wall:.1f} s; cases in {root}")

    def signal_case(out: Path) -> tuple[str, int, str]:
        name = rng.choice(sorted(STOPS))
        at = rng.uniform(0.0, wall * 1.05)
        code, err = _stopped(config, out, STOPS[name], at)
        return f"{name} at {at:.2f} s", code, err

    def memory_case(out: Path) -> tuple[str, int, str]:
        size = rng.randrange(300, 1500) << 20
        code, err = _limited(config, out, resource.RLIMIT_AS, size)
        return f"RLIMIT_AS {size >> 20} MiB", code, err

    def file_size_case(out: Path) -> tuple[str, int, str]:
        size = rng.randrange(1, 400) << 10
        code, err = _limited(config, out, resource.RLIMIT_FSIZE, size)
        return f"RLIMIT_FSIZE {size >> 10} KiB", code, err

    families: dict[str, Callable[[Path], tuple[str, int, str]]] = {
        "signal": signal_case, "memory": memory_case, "file size": file_size_case}
    cases: list[Case] = []
    for family, make in families.items():
        for i in range(args.cases):
            out = root / f"{family.replace(' ', '-')}-{i}"
            what, code, err = make(out)
            case = Case(family, what, code, _said_properly(code, err))
            if not case.broken:
                case.broken = _completes(out, baseline, config)
            cases.append(case)
            print(f"{family:<10} {what:<24} exit {code:>4}  {case.broken or 'ok'}", flush=True)
    broken = [c for c in cases if c.broken]
    print(f"\n{len(cases) - len(broken)} of {len(cases)} cases kept every property")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
