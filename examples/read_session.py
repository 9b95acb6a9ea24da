"""Read a run's session.mcap with the stock MCAP reader: the topics, and the learner's last tick.

    python examples/read_session.py runs/example/session.mcap
"""

import argparse
import json
from collections import Counter

from mcap.reader import make_reader

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("session", help="a run's session.mcap")
args = parser.parse_args()

counts: Counter[str] = Counter()
last_tick = None
with open(args.session, "rb") as stream:
    for _schema, channel, message in make_reader(stream).iter_messages():
        counts[channel.topic] += 1
        if channel.topic == "/learner":  # our topics are JSON
            last_tick = json.loads(message.data)
for topic, n in sorted(counts.items()):
    print(f"{topic:>22}: {n} messages")
if last_tick:
    print("last learner tick:", {k: last_tick[k] for k in ("tick", "stage", "neurons") if k in last_tick})
