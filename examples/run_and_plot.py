"""Run the experiment and plot the MRAN's growth and error from its metrics.

    python examples/run_and_plot.py [--episodes 30] [--out runs/example]
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import pointing

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--episodes", type=int, default=30)
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--out", type=Path, default=Path("runs/example"))
parser.add_argument("--config", type=Path, help="a pointing.toml (default: the built-in defaults)")
args = parser.parse_args()

result = pointing.run(args.config, seed=args.seed, episodes=args.episodes, out=args.out)
m = result.metrics
for stage in m.stages:
    print(f"{stage.name:>18}: iterations {stage.start_iteration}-{stage.end_iteration}, {stage.stimuli} stimuli")
print(f"neurons at the end of reaching {m.neurons_at_reaching_end}, at the end {m.neurons_final}")
if m.evaluation:
    e = m.evaluation
    print(f"fresh targets: reach error {e.reach_error_px} px, covered {e.reach_success_rate}, "
          f"pointing {e.pointing_success_rate}")

fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
top.plot(m.raw["mran"]["neurons"])
top.set(ylabel="neurons")
bottom.plot(m.raw["mran"]["erms"])
bottom.set(xlabel="iteration", ylabel="windowed RMS error")
for stage in m.stages:
    for ax in (top, bottom):
        ax.axvline(stage.start_iteration, color="grey", lw=0.5)
picture = result.directory / "mran.png"
fig.savefig(picture, dpi=100)
print("wrote", picture, "and the run's own figures:", ", ".join(p.name for p in result.figures) or "none")
