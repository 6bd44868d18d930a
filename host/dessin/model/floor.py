"""Which bodies stand on the floor: each body's lowest contact point, and the bodies near the lowest.

One rule for every pose that arrives without contacts (a doll's reading, an imported BVH
frame, a scene left to detection): a body whose lowest contact point lies within
``FLOOR_TOLERANCE_M`` of the lowest of all touches a floor under it.
"""

from __future__ import annotations

import numpy as np

from dessin.model.body import GRASP, BodyModel
from dessin.model.kinematics import Frames
from dessin.model.pose import Contact

# m: a body whose lowest contact point is this close to the lowest of all stands on the floor
# (a doll's reading and an imported pose are a few centimetres off at the feet)
FLOOR_TOLERANCE_M = 0.03
FLOOR = np.array([0.0, 0.0, 1.0])


def lowest_heights(model: BodyModel, frames: Frames) -> dict[str, float]:
    """The height (world z, first pose of ``frames``) of each body's lowest contact point, for the
    bodies that have contact points, in body order."""
    heights = {}
    for body in model.body_names:
        local = [p for name, p in model.points.get(body, {}).items() if name != GRASP]
        if local:
            heights[body] = float(frames.point(model.body_index(body), np.array(local))[0, :, 2].min())
    return heights


def floor_contacts(model: BodyModel, frames: Frames, tolerance_m: float = FLOOR_TOLERANCE_M) -> list[Contact]:
    """A floor contact on every body whose lowest contact point is within ``tolerance_m`` of the lowest of all."""
    heights = lowest_heights(model, frames)
    floor = min(heights.values())
    return [Contact(body=b, normal=FLOOR.copy()) for b, z in heights.items() if z <= floor + tolerance_m]
