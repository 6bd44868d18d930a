"""The physical doll: its description and calibration, the Dynamixel bus,
ticks and servo angles, safe motion, the press-suggest-move loop, history."""
