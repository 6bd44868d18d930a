"""Editing a pose: set a joint, reach with a body, pin a body, mirror a side.

One implementation for ``dessin pose`` and the window. :func:`apply_edits`
runs a list of edits in order, the way the command line gives them:

- :class:`SetJoint`: a joint's ZXY angles, as given (a warning when outside
  its range of motion); later reaches leave that joint alone, so the value
  given is the value kept;
- :class:`Pin`: the body keeps its place (position and orientation) in every
  reach of the list, wherever the pin is written: a pin is a constraint, not
  a step (``--reach hand_l=P --pin foot_l --pin foot_r`` holds the feet);
- :class:`Reach`: the body's centre of mass to a world point, by inverse
  kinematics (:mod:`dessin.model.inverse_kinematics`), within the ranges of
  motion; a target out of reach ends as close as it gets;
- :class:`Mirror`: one side's joints onto the other's, the mirror image
  about the sagittal (XZ) plane: (z, x, y) becomes (-z, -x, y).

Setting and mirroring turn joints directly (pins hold reaches only, as in
drawing-figure programs where a turned joint turns its limb).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dessin.model import sides
from dessin.model.body import BodyModel, default_model
from dessin.model.inverse_kinematics import ReachResult, reach
from dessin.model.pose import Pose, pose_from_dict

MIRRORS = {"left-to-right": ("l", "r"), "right-to-left": ("r", "l")}  # direction -> (source side, destination side)


@dataclass(frozen=True)
class SetJoint:
    joint: str
    angles: tuple[float, float, float]  # ZXY radians


@dataclass(frozen=True)
class Reach:
    body: str
    target: tuple[float, float, float]  # world, m


@dataclass(frozen=True)
class Pin:
    body: str


@dataclass(frozen=True)
class Mirror:
    direction: str  # a key of MIRRORS


def set_joint(pose: Pose, joint: str, angles, model: BodyModel | None = None) -> Pose:
    model = model or default_model()
    # checked as a pose file's joint would be (a warning outside the range of motion)
    pose_from_dict({"joints": {joint: [float(v) for v in np.rad2deg(angles)]}}, where="--set", model=model)
    out = pose.copy()
    out.joints[model.joint_index(joint)] = np.asarray(angles, dtype=float)
    return out


def mirror(pose: Pose, direction: str, model: BodyModel | None = None) -> Pose:
    """``pose`` with the joints of one side replaced by the mirror image of the other's."""
    model = model or default_model()
    source, dest = MIRRORS[direction]
    out = pose.copy()
    for j, name in enumerate(model.joint_names):
        if sides.side(name) == source:
            out.joints[model.joint_index(sides.on_side(sides.stem(name), dest))] = pose.joints[j] * sides.ANGLES_ZXY
    return out


def side_of(body: str) -> str | None:
    """The mirror direction that copies ``body``'s side onto the other (None: the middle)."""
    return next((d for d, (src, _) in MIRRORS.items() if sides.side(body) == src), None)


def reach_log(edit: Reach, result: ReachResult, pins) -> dict:
    return {
        "reach": edit.body,
        "target": [float(v) for v in edit.target],
        "pins": list(pins),
        "reached": result.reached,
        "distance_m": result.distance_m,
    }


def apply_edits(pose: Pose, edits, model: BodyModel | None = None) -> tuple[Pose, list[dict]]:
    """``pose`` after ``edits`` in order, and one log entry per edit (for the output's report)."""
    model = model or default_model()
    pins = list(dict.fromkeys(e.body for e in edits if isinstance(e, Pin)))
    kept: set[str] = set()
    log = []
    for e in edits:
        if isinstance(e, SetJoint):
            pose = set_joint(pose, e.joint, e.angles, model)
            kept.add(e.joint)
            log.append({"set": e.joint, "deg": [float(v) for v in np.rad2deg(e.angles)]})
        elif isinstance(e, Pin):
            log.append({"pin": e.body})
        elif isinstance(e, Mirror):
            pose = mirror(pose, e.direction, model)
            log.append({"mirror": e.direction})
        elif isinstance(e, Reach):
            result = reach(pose, e.body, e.target, pins=pins, locked=kept, model=model)
            pose = result.pose
            log.append(reach_log(e, result, pins))
        else:
            raise TypeError(f"not an edit: {e!r}")
    return pose, log
