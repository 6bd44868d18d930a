"""What ``dessin serve`` serves: a pose source with a way back.

A doll (``doll.live_link.LiveLink``: ``--sim``, ``--port``) or a pose file
(:class:`PoseFile`); both have ``read_pose()``, ``send(pose)``, ``moving``,
``error`` and ``close()``. :class:`Changes` numbers the poses a source gives,
so a client redraws only when the pose changed.
"""

from __future__ import annotations

import threading

import numpy as np

from dessin.model.pose import Pose

# A reading that moved less than this is the same pose (a real servo's reading jitters by a
# tick, 0.09 degrees): a client's edits are not overwritten by noise.
SAME_ANGLE_RAD = np.deg2rad(0.2)
SAME_POSITION_M = 0.0005


class PoseFile:
    """A pose file's pose; ``send`` replaces it (the file itself is not written)."""

    def __init__(self, pose: Pose):
        self._pose = pose
        self.moving, self.error = False, None

    def read_pose(self) -> Pose:
        return self._pose

    def send(self, pose: Pose) -> None:
        self._pose = pose

    def close(self) -> None:
        pass


def same(a: Pose, b: Pose) -> bool:
    return bool(np.abs(a.joints - b.joints).max() <= SAME_ANGLE_RAD
                and np.abs(a.root_rotation - b.root_rotation).max() <= SAME_ANGLE_RAD
                and np.abs(a.root_position - b.root_position).max() <= SAME_POSITION_M)


class Changes:
    """The source's latest pose and its number ``seq``, which grows when the pose changes."""

    def __init__(self, source):
        self.source = source
        self.lock = threading.Lock()
        self.seq, self.pose = 0, source.read_pose()

    def latest(self) -> tuple[int, Pose]:
        pose = self.source.read_pose()
        with self.lock:
            if pose is not self.pose and not same(pose, self.pose):
                self.seq, self.pose = self.seq + 1, pose
            return self.seq, self.pose
