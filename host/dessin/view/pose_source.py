"""Where the live view gets its poses: the pose SOURCE interface.

A *pose source* is any callable ``source() -> Pose`` returning the pose to
show now; the window calls it once per frame (so it must return within a
few milliseconds: read the latest sample, never wait for the bus). Returning
the same object again means "unchanged".

A *view link* (:class:`ViewLink`) is a source plus a way back to the doll:
``link.read_pose()`` (the source: the latest sample, never waiting for the
bus), ``link.send(pose)`` (the window's S key: move the doll to a pose,
safely) and ``link.close()`` (torque off, port closed). The view never makes
one: the command that opens the window does (``dessin.doll.live_link``) and
hands it in, so the view knows nothing of the doll.

Shipped here: :class:`StaticSource` (one pose), :class:`FileSource` (a pose
file, re-read when it changes: edit the JSON, the window follows) and
:class:`DemoSource` (a virtual user slowly bending joints, for trying the view
and for measuring it).
"""

from __future__ import annotations

import math
import time
from typing import Callable, Protocol

import numpy as np

from dessin.model.body import default_model
from dessin.errors import UserError
from dessin.model.pose import Pose

PoseSource = Callable[[], Pose]


class ViewLink(Protocol):
    def read_pose(self) -> Pose: ...

    def send(self, pose: Pose) -> None: ...

    def close(self) -> None: ...


class StaticSource:
    """Always the same pose."""

    def __init__(self, pose: Pose):
        self.pose = pose

    def __call__(self) -> Pose:
        return self.pose


class FileSource:
    """A pose file, re-read when its modification time changes (checked at most every ``period`` s).

    A file that is momentarily unreadable or invalid (half saved by an editor) keeps the last
    good pose; :attr:`error` holds the reason until the file reads again.
    """

    def __init__(self, path, *, period: float = 0.25, clock=time.monotonic):
        from pathlib import Path

        from dessin.model.pose import load_pose

        self.path = Path(path)
        self._load = load_pose
        self.period = period
        self.clock = clock
        self.pose = load_pose(self.path)  # a bad file at start is the user's error: raised
        self.error: str | None = None
        self._mtime = self._stat()
        self._checked = clock()

    def _stat(self):
        try:
            return self.path.stat().st_mtime_ns
        except OSError:
            return None

    def __call__(self) -> Pose:
        now = self.clock()
        if now - self._checked >= self.period:
            self._checked = now
            mtime = self._stat()
            if mtime != self._mtime:
                self._mtime = mtime
                try:
                    import warnings

                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        self.pose = self._load(self.path)
                    self.error = None
                except UserError as e:
                    self.error = str(e)
        return self.pose


# Joints the demo bends: (joint, axis column, amplitude deg, period s, phase).
_DEMO_MOTION = (
    ("shoulder_l", 2, 35.0, 6.0, 0.0),
    ("shoulder_l", 1, 20.0, 9.0, 1.0),
    ("elbow_l", 2, 40.0, 5.0, 0.5),
    ("shoulder_r", 2, 25.0, 7.0, 2.0),
    ("elbow_r", 2, 30.0, 4.0, 1.5),
    ("neck", 0, 15.0, 8.0, 0.0),
    ("thorax", 2, 8.0, 10.0, 0.3),
    ("hip_r", 2, 12.0, 11.0, 0.0),
    ("knee_r", 2, 18.0, 11.0, 0.0),
)


class DemoSource:
    """A virtual user bending the arms, neck and a leg of ``pose`` around its angles."""

    def __init__(self, pose: Pose, *, clock=time.monotonic, speed: float = 1.0):
        self.base = pose
        self.clock = clock
        self.speed = speed
        self.start = clock()
        model = default_model()
        self._index = [(model.joint_index(j), ax, math.radians(a), p, ph) for j, ax, a, p, ph in _DEMO_MOTION]
        rng = model.joint_range
        self._lo, self._hi = rng[..., 0], rng[..., 1]

    def __call__(self) -> Pose:
        t = (self.clock() - self.start) * self.speed
        joints = self.base.joints.copy()
        for j, ax, amp, period, phase in self._index:
            # A half-wave rectified sine: the limb returns to the input pose between moves.
            joints[j, ax] += amp * max(0.0, math.sin(2 * math.pi * t / period + phase))
        free = self._hi > self._lo
        joints = np.where(free, np.clip(joints, np.minimum(self._lo, self.base.joints), np.maximum(self._hi, self.base.joints)), joints)
        return self.base.with_angles(joints=joints)
