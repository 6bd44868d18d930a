"""The optimizer, searching only poses the doll can take.

The decision vector is the doll's own degrees of freedom:

    x = [root position (3, m, world)] + [servo angles (n, rad, bus order)]

bounded by the root box of :class:`dessin.optimize.search_space.SearchSpace` and each
servo's calibrated limits. :class:`DollSearchSpace` decodes a batch of such
vectors to (root, (B, 18, 3) ZXY joint angles) through the doll's servo
chains (servo_angles.py), ZXY taken nearest the input pose's angles so the
Q term sees one continuous representation. Joints without servos stay at 0.
Every candidate the optimizer evaluates, and so every suggestion, is then
exactly a pose the doll can take; nothing is projected afterwards.

It is a :class:`dessin.optimize.search_space.Space` whose joints are chains of
servos (its ``chains``); :func:`suggest` hands it to an
:class:`dessin.optimize.methods.Optimizer` as ``search_space``.
"""

from __future__ import annotations

import numpy as np

from dessin.optimize.methods import Optimizer, Suggestion
from dessin.model.pose import Pose
from dessin.optimize.search_space import ROOT_BOX_M, JointChain
from dessin.doll.servo_angles import ServoMap


class DollSearchSpace:
    def __init__(self, base: Pose, smap: ServoMap, reference_angles, *, free_root: bool = True,
                 root_box_m: float = ROOT_BOX_M):
        self.smap = smap
        self.chains = tuple(JointChain(int(j), axes, tuple(int(i) for i in idx)) for j, axes, idx in smap.chains)
        self.free_root = free_root
        self.n_root = 3 if free_root else 0
        self.base_root = np.array(base.root_position, dtype=float)
        self.root_rotation = np.array(base.root_rotation, dtype=float)
        self.reference_joints = np.array(base.joints, dtype=float)
        self.reference_angles = np.clip(np.asarray(reference_angles, dtype=float), smap.limits[:, 0], smap.limits[:, 1])
        lo, hi = smap.limits[:, 0], smap.limits[:, 1]
        if free_root:
            lo = np.concatenate([self.base_root - root_box_m, lo])
            hi = np.concatenate([self.base_root + root_box_m, hi])
        self.lower, self.upper = lo, hi

    @property
    def size(self) -> int:
        return self.lower.size

    def clip(self, x) -> np.ndarray:
        return np.clip(x, self.lower, self.upper)

    def encode_pose(self, pose: Pose) -> np.ndarray:
        q = self.smap.servos_from_joints(pose.joints, reference=self.reference_angles)
        parts = [np.asarray(pose.root_position, dtype=float)] if self.free_root else []
        return self.clip(np.concatenate(parts + [q]))

    def decode(self, x) -> tuple[np.ndarray, np.ndarray]:
        x = np.atleast_2d(np.asarray(x, dtype=float))
        b = x.shape[0]
        root = x[:, :3].copy() if self.free_root else np.broadcast_to(self.base_root, (b, 3)).copy()
        joints = self.smap.joints_from_servos(x[:, self.n_root:], reference=self.reference_joints)
        return root, joints

    def servo_angles(self, x) -> np.ndarray:
        return np.asarray(x, dtype=float)[self.n_root:]

    def pose(self, x, like: Pose) -> Pose:
        root, joints = self.decode(x)
        return like.with_angles(root_position=root[0], joints=joints[0])

    def describe(self, x) -> dict:
        return {"search_space": "doll", "servo_angles_rad": self.servo_angles(x).tolist()}


def suggest(optimizer: Optimizer, pose: Pose, smap: ServoMap, reference_angles, *, method: str = "fast",
            contact_model: str = "friction", seed: int = 0, warm_start: Pose | None = None) -> Suggestion:
    """``optimizer``'s suggestion for ``pose`` in the doll's own degrees of freedom.

    ``reference_angles``: the present servo angles (rad, bus order); the
    result's servo angles (its ``servo_angles``, the doll's goals) stay in their turn.
    Its report has the optimizer's fields plus ``search_space: "doll"`` and the same angles.
    """
    start = warm_start if warm_start is not None else pose
    space = DollSearchSpace(start, smap, reference_angles)
    return optimizer.suggest(pose, method, contact_model, seed, warm_start=warm_start, search_space=space,
                             model=smap.doll.model)


def alternatives_for(optimizer: Optimizer, pose: Pose, smap: ServoMap, reference_angles, k: int, *,
                     seed: int = 0, first: Suggestion | None = None, stop=None) -> list[Suggestion]:
    """Up to ``k`` distinct valid suggestions for ``pose`` in the doll's own degrees of freedom, best
    first, each with its ``servo_angles`` (:func:`dessin.optimize.alternatives.alternatives`, its
    ``first`` and ``stop``: the doll's suggestion, and whether the doll has been released)."""
    from dessin.optimize.alternatives import alternatives

    return alternatives(pose, k, seed=seed, model=smap.doll.model, optimizer=optimizer, first=first, stop=stop,
                        search_space=DollSearchSpace(pose, smap, reference_angles))


def prepare_for(optimizer: Optimizer, pose: Pose, smap: ServoMap, reference_angles) -> None:
    """Build ``optimizer``'s solvers for poses like ``pose`` in the doll's space (:meth:`Optimizer.prepare`)."""
    optimizer.prepare(pose, search_space=DollSearchSpace(pose, smap, reference_angles), model=smap.doll.model)
