"""`pointing replay DIR [--config FILE] [--json]`: the learner re-run from the recording alone.

Exit 0 when the replay learned exactly what the run did (or, with --config, once it has
said where the changed settings matter); 3 when it diverged from the session's own
learning, which is a finding about the build or the recording, not a user error.
"""

from __future__ import annotations

import argparse
import json
import sys

from pointing.run.replay import replay

DIVERGED = 3


def main(args: argparse.Namespace) -> int:
    report = replay(args.run_dir, args.config)
    out = report.to_json()
    lines = [f"replayed {report.ticks} ticks, {report.calls} recorded calls, from {report.segments} segment(s)"]
    lines += [f"  {path} ended without its footer (the run was killed); read up to its last whole chunk"
              for path in report.truncated]
    if report.unjudged:
        lines.append(f"not judged by a replay (what they change is in the recording itself, or comes after "
                     f"the session): {', '.join(report.unjudged)}")
    if report.identical:
        lines.append("identical: the replay learned exactly what the run's checkpoint holds"
                     + (" (with the keys above as the session had them)" if report.unjudged else ""))
    elif args.config is not None:
        at = out.get("settings_matter_at_tick")
        if at is not None:
            lines.append(f"the changed settings first change what is learned at tick {at}")
        if report.divergence is None:
            lines.append(f"the recorded world suffices to the end, but what is learned differs: {out['channel']} "
                         f"was {out['expected']}, is now {out['got']}")
        else:
            d = report.divergence
            lines.append(f"the recorded world runs out at tick {d.tick}: on {d.channel} the session holds "
                         f"{d.expected}, the learner now asks {d.got}")
    else:
        lines.append(f"diverged at tick {out['tick']} on {out['channel']}: expected {out['expected']}, "
                     f"got {out['got']}")
    # With --json, stdout is the one JSON document and the prose goes to stderr.
    print("\n".join(lines), file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(out))
    return 0 if report.identical or args.config is not None else DIVERGED
