"""What the robot sees: the fingertip and the object found in a camera frame, and the coverable and capture checks."""
