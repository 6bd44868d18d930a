"""Gravity on the doll: the torque each servo must hold in a pose.

The doll stands on its stand at the pelvis (upright, docs/DESIGN.md's world frame,
Z up), so every joint carries the weight of the bodies beyond it (its child
subtree) and nothing else: no floor contact. Its mass is laid out like the
body model's (``data/body.toml``) scaled to the doll's own total,
``mass_kg`` in the doll file, and its lengths are the body model's times the
doll's ``scale``. A servo holds the component of its joint's gravity moment
about its own axis, which in a chain of servos (mechanical order, moving
axes) is the parent body's frame turned by the servos before it.

Sign: the returned torque is what the servo must exert, positive in the
direction of growing Present Position (the simulator's ``set_load_torque``
convention), so the servo's ``direction`` applies.
"""

from __future__ import annotations

import numpy as np

from dessin.doll.description import Doll
from dessin.model.kinematics import forward, subtree_mask
from dessin.doll.servo_angles import ServoMap, chain_rotation

_AXIS = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


class DollGravity:
    """``hold_torques(q)``: (n,) N m each servo holds at servo angles ``q`` (rad, bus order)."""

    def __init__(self, doll: Doll, servo_map: ServoMap | None = None):
        self.doll = doll
        self.map = servo_map or ServoMap(doll)
        model = doll.model
        self.model = model
        self.inside = subtree_mask(model)  # (18, 19)
        mass = model.mass * (doll.mass_kg / model.total_mass)
        self.weight = mass[:, None] * model.gravity[None, :]  # (19, 3) N on each body
        self.direction = np.array([s.direction for s in doll.servos], dtype=float)
        # (servo index, joint index, parent body, axes and indices of the servos before it, own axis)
        self.servos = []
        for j, axes, idx in self.map.chains:
            for k, i in enumerate(idx):
                self.servos.append((int(i), j, int(model.parent[j + 1]), axes[:k], idx[:k], _AXIS[axes[k]]))

    def hold_torques(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        joints = self.map.joints_from_servos(q)
        frames = forward(self.model, np.zeros(3), np.zeros(3), joints)
        com, origin, rot = frames.com[0], frames.origin[0], frames.rotation[0]
        # Moment of the subtree's weight about each joint centre (full-size lengths, doll masses).
        lever = com[None, :, :] - origin[1:, None, :]  # (18, 19, 3)
        moment = np.einsum("jn,jni->ji", self.inside.astype(float), np.cross(lever, self.weight[None]))
        out = np.zeros(len(self.doll.servos))
        for i, j, parent, before, before_idx, own in self.servos:
            axis = rot[parent] @ chain_rotation(before, q[before_idx]) @ own
            out[i] = -axis @ moment[j]
        return out * self.doll.scale * self.direction
