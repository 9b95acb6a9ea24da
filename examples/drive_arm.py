"""Drive the simulated arm: read the joints, move in degrees, see what the safety layer did.

    python examples/drive_arm.py [--backend sim]
"""

import argparse

import pointing

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--backend", default="sim", help="any registered backend (sim, serial-emu, can-emu, ...)")
args = parser.parse_args()

with pointing.open_robot(args.backend) as robot:
    print("at rest:", robot.joints())
    for j1, j2 in ((90, 180), (60, 120), (120, 150)):  # the last one lies past J1's limit of 110
        move = robot.move_to(pointing.Degrees(j1), pointing.Degrees(j2))
        print(f"asked J1 {j1}, J2 {j2} -> reached {move.reached.j1:.1f}, {move.reached.j2:.1f}"
              + (f"  (clipped: {'; '.join(move.reasons)})" if move.clipped else ""))
    try:
        robot.move_to(1.2, 2.0)  # radians by mistake: refused, the arm does not move
    except TypeError as refused:
        print("refused:", refused)
