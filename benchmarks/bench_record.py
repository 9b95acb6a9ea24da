"""What recording costs: the default run with [record] on and off, in one process.

A script, not a test:  .venv/bin/python benchmarks/bench_record.py [--episodes N] [--seed N] [--rounds N]

Each round runs `Runner(config, RunDirectory(tmp), evaluate=None).start()` (what `pointing
run` does minus the progress bar, the evaluation and the figures) once with recording off
and once on, alternating which goes first, so a machine shared with other work loads both
alike. It prints each wall time, the recording's size, and the ratio of the medians; the
issue's budget is 1.10. CPU time (this process, all threads) is shown too: wall time on a
loaded machine says more about the neighbours than about us.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from bench_result import Result, Row, add_json_option, write

from pointing.run.directory import RunDirectory
from pointing.run.runner import Runner
from pointing.setup.config import Config, derive, load


def _config(episodes: int | None, seed: int, record: bool) -> Config:
    changes: dict[str, Any] = {"record": {"enabled": record}}
    if episodes is not None:
        changes["learner"] = {"episodes": episodes}
    return derive(load(None, {"seed": seed}), changes, "bench_record")


def _once(config: Config) -> tuple[float, float, int]:
    with tempfile.TemporaryDirectory() as tmp:
        directory = RunDirectory(Path(tmp) / "run")
        wall, cpu = time.perf_counter(), time.process_time()
        Runner(config, directory, evaluate=None).start()
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        size = sum(p.stat().st_size for p in directory.path.glob("session*.mcap"))
    return wall, cpu, size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, help="pointing episodes (default: the config's, 30)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=1)
    add_json_option(parser)
    args = parser.parse_args()
    times: dict[bool, list[tuple[float, float, int]]] = {False: [], True: []}
    for round_ in range(args.rounds):
        for record in ((False, True) if round_ % 2 == 0 else (True, False)):
            wall, cpu, size = _once(_config(args.episodes, args.seed, record))
            times[record].append((wall, cpu, size))
            print(f"round {round_ + 1} recording {'on ' if record else 'off'}: wall {wall:7.2f} s, "
                  f"cpu {cpu:7.2f} s, session.mcap {size / 1e6:6.1f} MB", flush=True)
    off, on = (statistics.median(t[0] for t in times[r]) for r in (False, True))
    cpu_off, cpu_on = (statistics.median(t[1] for t in times[r]) for r in (False, True))
    print(f"median wall: off {off:.2f} s, on {on:.2f} s, ratio {on / off:.3f} (budget 1.10)")
    print(f"median cpu:  off {cpu_off:.2f} s, on {cpu_on:.2f} s, ratio {cpu_on / cpu_off:.3f}")
    size = statistics.median(t[2] for t in times[True])
    compared = f"the default run, recording on vs off, median of {args.rounds}"
    write(args.json, Result("bench_record", (
        Row(f"{compared}, wall s", f"off {off:.2f} s", f"on {on:.2f} s, session.mcap {size / 1e6:.1f} MB", on / off),
        Row(f"{compared}, CPU s", f"off {cpu_off:.2f} s", f"on {cpu_on:.2f} s", cpu_on / cpu_off),
    ), {"wall_off_s": off, "wall_on_s": on, "cpu_off_s": cpu_off, "cpu_on_s": cpu_on, "session_mcap_bytes": size}))


if __name__ == "__main__":
    main()
