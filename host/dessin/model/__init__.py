"""The body and its pose: the 19-body model, rotations (ZXY Euler), forward
kinematics, passive resistance, strengths, and the pose file."""
