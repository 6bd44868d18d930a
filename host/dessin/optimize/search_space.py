"""The optimizer's decision vector: what is searched, within which bounds.

A candidate is one flat vector ``x`` (length N):

    x = [root position (3, metres, world frame)]   -- if the root is free
      + [free joint angles (radians)]               -- joint order of the model,
                                                      axes (z, x, y) within a joint

An axis is free when it has a range of motion (the model locks the axes whose
range is [0, 0], e.g. the elbow's x) and the caller's ``free_axes`` mask lets
it move (the doll engineer restricts the search to the doll's own servos).
Every other angle, and the root rotation, stays at the base pose's value.

Units are the scaling. Angles are radians and the root is in metres, unscaled:
the paper's sigma0 = 0.3 is then 0.3 rad (17 degrees) per joint axis, as the
paper meant, and 0.3 m for the root. We keep the root in plain metres because
the paper's p_0 is a position in the SI units of its simulator (Springhead),
so its sigma0 = 0.3 applied to metres too: a faithful reproduction keeps that.
(0.3 m is wide for the pelvis, but the D term pulls the root straight back.)

Bounds: each angle within the model's range of motion; the root within
``root_box_m`` (default 0.5 m) of the base pose's root in each coordinate --
a body whose pelvis moves half a metre has left its contacts far behind.

Any other decision vector (a restricted or reparametrised space, e.g. the
doll's servo angles, :mod:`dessin.doll.search`) is searched by passing an
object with the interface of :class:`Space` as ``optimize(search_space=...)``.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from dessin.model.body import BodyModel
from dessin.model.pose import Pose

ROOT_BOX_M = 0.5


class JointChain(NamedTuple):
    """A joint turned by a chain of rotations about its own frame's axes, one angle each:
    R = R_axes[0](a[variables[0]]) R_axes[1](a[variables[1]]) ..., the first nearest the
    parent, ``a`` the decision vector's angles (after the root). The doll's joints are
    chains of servos (:mod:`dessin.doll.search`)."""

    joint: int  # the model's joint index
    axes: str  # "x", "y", "z" letters, one per rotation
    variables: tuple[int, ...]  # each rotation's angle: its index among the angles


class Space(Protocol):
    """What the optimizer's methods need of a decision vector (length ``size``).

    ``lower``/``upper`` (size,) bounds; the first ``n_root`` entries are metres
    (the local solver scales them), the rest radians. ``chains``: how the angles
    turn the joints: None when they are the model's own ZXY angles (each joint's
    that is searched), else one :class:`JointChain` per joint they turn (every
    other joint at 0). ``decode`` maps (B, size) to root positions (B, 3) and
    ZXY joint angles (B, 18, 3); ``encode_pose`` a pose to a vector inside the
    bounds; ``pose`` a vector to a copy of ``like``; ``describe`` a vector to
    what the report says of it (JSON-able).
    """

    lower: np.ndarray
    upper: np.ndarray
    n_root: int
    chains: tuple[JointChain, ...] | None

    @property
    def size(self) -> int: ...

    def clip(self, x) -> np.ndarray: ...

    def decode(self, x) -> tuple[np.ndarray, np.ndarray]: ...

    def encode_pose(self, pose: Pose) -> np.ndarray: ...

    def pose(self, x, like: Pose) -> Pose: ...

    def describe(self, x) -> dict: ...


class SearchSpace:
    """The model's joint angles (those with a range of motion, optionally masked) and the root position."""

    chains = None  # the angles are the model's own

    def __init__(
        self,
        base: Pose,
        model: BodyModel,
        *,
        free_axes=None,
        free_root: bool = True,
        root_box_m: float = ROOT_BOX_M,
    ):
        self.model = model
        rng = model.joint_range
        mask = ~model.locked
        if free_axes is not None:
            free_axes = np.asarray(free_axes, dtype=bool)
            if free_axes.shape != mask.shape:
                raise ValueError(f"free_axes must be {mask.shape} booleans (joints x (z, x, y)), got {free_axes.shape}")
            mask = mask & free_axes
        self.free_axes = mask
        self.free_root = bool(free_root)
        self.angle_index = np.flatnonzero(mask.ravel())
        # Angles that are not searched keep the base's values, but inside the range of motion.
        self.base_joints = np.clip(base.joints, rng[..., 0], rng[..., 1])
        self.base_root = np.array(base.root_position, dtype=float)
        self.root_rotation = np.array(base.root_rotation, dtype=float)
        lo_a = rng[..., 0].ravel()[self.angle_index]
        hi_a = rng[..., 1].ravel()[self.angle_index]
        if self.free_root:
            lo_a = np.concatenate([self.base_root - root_box_m, lo_a])
            hi_a = np.concatenate([self.base_root + root_box_m, hi_a])
        self.lower, self.upper = lo_a, hi_a
        self.n_root = 3 if self.free_root else 0

    @property
    def size(self) -> int:
        return self.lower.size

    def encode(self, root_position, joints) -> np.ndarray:
        """The vector of a pose's root position and angles, clipped into the bounds."""
        angles = np.asarray(joints, dtype=float).ravel()[self.angle_index]
        parts = [np.asarray(root_position, dtype=float)] if self.free_root else []
        return self.clip(np.concatenate(parts + [angles]))

    def encode_pose(self, pose: Pose) -> np.ndarray:
        return self.encode(pose.root_position, pose.joints)

    def clip(self, x) -> np.ndarray:
        return np.clip(x, self.lower, self.upper)

    def decode(self, x) -> tuple[np.ndarray, np.ndarray]:
        """``x`` (N,) or (B, N) -> root positions (B, 3) m, joints (B, 18, 3) rad."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        b = x.shape[0]
        if self.free_root:
            root = x[:, :3].copy()
        else:
            root = np.broadcast_to(self.base_root, (b, 3)).copy()
        joints = np.broadcast_to(self.base_joints.ravel(), (b, self.base_joints.size)).copy()
        joints[:, self.angle_index] = x[:, self.n_root :]
        return root, joints.reshape(b, *self.base_joints.shape)

    def pose(self, x, like: Pose) -> Pose:
        """``like`` (its constraints constraints and root rotation) with the candidate's root and angles."""
        root, joints = self.decode(x)
        return like.with_angles(root_position=root[0], joints=joints[0])

    def describe(self, x) -> dict:
        return {"search_space": "joints"}


def axes_mask(spec: dict[str, str], model: BodyModel) -> np.ndarray:
    """A ``free_axes`` mask from ``{"joint name": "axes"}``, e.g. ``{"elbow_l": "y", "shoulder_l": "zxy"}``.

    Joints left out are held. Raises ``ValueError`` naming an unknown joint or axis letter.
    """
    mask = np.zeros((model.n_joints, 3), dtype=bool)
    for joint, axes in spec.items():
        if joint not in model.joint_names:
            raise ValueError(f"unknown joint {joint!r}; joints are {', '.join(model.joint_names)}")
        for a in axes:
            if a not in "zxy":
                raise ValueError(f"joint {joint!r}: axis {a!r} is not one of z, x, y")
            mask[model.joint_index(joint), "zxy".index(a)] = True
    return mask
