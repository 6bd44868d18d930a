"""Forward kinematics of the body tree, batched over candidate poses.

One call evaluates a whole population: angles ``(B, 18, 3)`` in, body frames
``(B, 19, ...)`` out. The loop runs over the 19 bodies of the tree, never over
candidates.

Frames: body ``i`` has world rotation ``R_i = R_parent(i) @ E(theta_j)``,
``E = Rz Rx Ry`` of its joint's ZXY angles, and its origin (the joint centre)
at ``o_i = o_parent + R_parent @ offset_i``. The root (pelvis) has
``R_0 = E(root_rotation)`` and ``o_0 = root_position``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dessin.model.body import BodyModel
from dessin.model.rotation import euler_zxy_axes, matrix_from_euler_zxy


@dataclass(frozen=True)
class Frames:
    """World frames of every body for a batch of poses."""

    rotation: np.ndarray  # (B, 19, 3, 3) body-to-world rotations
    origin: np.ndarray  # (B, 19, 3) joint centres (the pelvis: root position)
    com: np.ndarray  # (B, 19, 3) body centres of mass

    @property
    def batch(self) -> int:
        return self.origin.shape[0]

    def point(self, body: int, local) -> np.ndarray:
        """World position(s) of point(s) ``local`` ((3,) or (K, 3)) fixed in ``body`` -> (B, 3) or (B, K, 3)."""
        local = np.asarray(local, dtype=float)
        r = self.rotation[:, body]
        o = self.origin[:, body]
        if local.ndim == 1:
            return o + r @ local
        return o[:, None, :] + np.einsum("bij,kj->bki", r, local)


def forward(model: BodyModel, root_position, root_rotation, joints) -> Frames:
    """Frames of all bodies.

    ``root_position`` ``(B, 3)`` metres; ``root_rotation`` ``(B, 3)`` ZXY radians
    or ``(B, 3, 3)`` matrices; ``joints`` ``(B, 18, 3)`` ZXY radians. Unbatched
    inputs (no leading B) are accepted and get ``B = 1``.
    """
    joints = np.asarray(joints, dtype=float)
    if joints.ndim == 2:
        joints = joints[None]
    b = joints.shape[0]
    root_position = np.broadcast_to(np.asarray(root_position, dtype=float).reshape(-1, 3), (b, 3))
    root_rotation = np.asarray(root_rotation, dtype=float)
    if root_rotation.shape[-2:] == (3, 3):
        r0 = np.broadcast_to(root_rotation.reshape(-1, 3, 3), (b, 3, 3))
    else:
        r0 = matrix_from_euler_zxy(np.broadcast_to(root_rotation.reshape(-1, 3), (b, 3)))

    local = matrix_from_euler_zxy(joints)  # (B, 18, 3, 3)
    n = model.n_bodies
    rot = np.empty((b, n, 3, 3))
    org = np.empty((b, n, 3))
    rot[:, 0] = r0
    org[:, 0] = root_position
    for i in range(1, n):
        p = model.parent[i]
        org[:, i] = org[:, p] + rot[:, p] @ model.offset[i]
        rot[:, i] = rot[:, p] @ local[:, i - 1]
    com = org + np.einsum("bnij,nj->bni", rot, model.com)
    return Frames(rotation=rot, origin=org, com=com)


def joint_axes(model: BodyModel, frames: Frames, joints) -> np.ndarray:
    """World directions of every joint's three Euler axes -> ``(B, 18, 3, 3)``, rows (a_z, a_x, a_y)."""
    joints = np.asarray(joints, dtype=float)
    if joints.ndim == 2:
        joints = joints[None]
    parent_rot = frames.rotation[:, model.parent[1:]]
    return euler_zxy_axes(parent_rot, joints)


def subtree_mask(model: BodyModel) -> np.ndarray:
    """``(18, 19)`` boolean: ``mask[j, i]`` is True when body ``i`` is moved by joint ``j``."""
    n = model.n_bodies
    inside = np.eye(n, dtype=bool)
    for i in range(n - 1, 0, -1):  # children after parents: fold each body into its parent
        inside[model.parent[i]] |= inside[i]
    return inside[1:]


def whole_body_com(model: BodyModel, frames: Frames) -> np.ndarray:
    """``(B, 3)`` centre of mass of the whole body."""
    return np.einsum("n,bni->bi", model.mass, frames.com) / model.total_mass
