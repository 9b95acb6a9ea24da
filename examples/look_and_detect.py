"""Look and detect: place the object, take a frame, find the fingertip and the object.

    python examples/look_and_detect.py [--out look.png]
"""

import argparse
import math

import cv2

import pointing

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", default="look.png", help="the frame with both detections circled")
args = parser.parse_args()

with pointing.open_robot("sim") as robot:
    robot.move_to(pointing.Degrees(100), pointing.Degrees(140))
    robot.place_object(0.05, 0.40)  # metres from the shoulder: along the backplane, out from it
    frame = robot.frame()
    seen = robot.detect(frame)
    truth = robot.hal.truth  # only a simulator knows where things really are
    for name, found, true in (("fingertip", seen.hand_px, truth.fingertip_px()),
                              ("object", seen.object_px, truth.object_px())):
        print(f"{name}: seen at ({found[0]:.2f}, {found[1]:.2f}), truly at ({true[0]:.2f}, {true[1]:.2f}), "
              f"off by {math.dist(found, true):.2f} px" if found else f"{name}: not seen")
    image = frame.image.copy()
    for found in (seen.hand_px, seen.object_px):
        if found:
            cv2.circle(image, (round(found[0]), round(found[1])), 14, (255, 255, 255), 2)
    cv2.imwrite(args.out, image)
    print("wrote", args.out)
