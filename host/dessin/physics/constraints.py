"""A pose's constraints constraints compiled into arrays for batched kernels.

From a :class:`~dessin.model.pose.Pose` (its contacts C, targets P and loads) and
the body model, :func:`compile_constraints` fixes everything that does not change
while candidate poses are searched:

- each contact's body, unit normal ``n`` (out of the surface, towards the
  body), weight ``a_j`` and friction coefficient;
- each contact's *points*: the body's candidate points (``body.toml``
  ``[points]``; the ``grasp`` point is for loads only; a body without points
  uses its centre of mass) that touch the surface in the input pose, i.e.
  lie within ``contact_tolerance`` of the lowest one along ``n``;
- the contact plane ``n . x = d``, through that lowest point as it is in the
  input pose (docs/DESIGN.md), and each touching point's own height ``n . x_p``
  in the input pose (points within the tolerance keep their offsets, so the
  input pose itself has no displacement);
- each target's body, axes mask, weight and the body's input COM;
- each load's body, mass and hanging point (the body's ``grasp`` point, or
  its centre of mass).

All points are in their body's frame (metres, origin at the joint centre);
world quantities (normals, planes, target positions) in the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dessin.model.body import GRASP, BodyModel, default_model
from dessin.model.kinematics import Frames, forward
from dessin.model.pose import Pose

DEFAULT_FRICTION = 0.6
DEFAULT_CONTACT_TOLERANCE = 0.02  # m: points this close to the surface in the input pose touch it


@dataclass(frozen=True)
class Constraints:
    """Compiled contacts, targets and loads. C contacts, K contact points, P targets, L loads."""

    # contacts (C)
    contact_body: np.ndarray  # (C,) int body index
    contact_normal: np.ndarray  # (C, 3) unit, world
    contact_offset: np.ndarray  # (C,) d of the plane n . x = d (m)
    contact_weight: np.ndarray  # (C,) the paper's a_j
    contact_friction: np.ndarray  # (C,) coefficient
    # contact points (K), grouped by contact
    point_contact: np.ndarray  # (K,) int index of the point's contact
    point_body: np.ndarray  # (K,) int body index
    point_local: np.ndarray  # (K, 3) position in its body's frame (m)
    point_name: tuple[str, ...]  # (K,) body.toml point name, or "com"
    point_offset: np.ndarray  # (K,) n . x of the point in the input pose: its own plane, parallel to the contact's
    point_input: np.ndarray  # (K, 3) world position of the point in the input pose (for the in-plane slide)
    # targets (P)
    target_body: np.ndarray  # (P,) int
    target_axes: np.ndarray  # (P, 3) 0/1 world axes held
    target_weight: np.ndarray  # (P,)
    target_position: np.ndarray  # (P, 3) the body's COM in the input pose (world)
    # loads (L)
    load_body: np.ndarray  # (L,) int
    load_mass: np.ndarray  # (L,) kg
    load_local: np.ndarray  # (L, 3) hanging point in the body's frame

    @property
    def n_contacts(self) -> int:
        return len(self.contact_body)

    @property
    def n_points(self) -> int:
        return len(self.point_body)

    @property
    def contact_local(self) -> np.ndarray:
        """(C, 3) each contact's reference point in its body frame: the centroid of its points."""
        out = np.zeros((self.n_contacts, 3))
        np.add.at(out, self.point_contact, self.point_local)
        return out / np.bincount(self.point_contact, minlength=self.n_contacts)[:, None]

    def points_world(self, frames: Frames) -> np.ndarray:
        """(B, K, 3) world positions of the contact points."""
        return _world(frames, self.point_body, self.point_local)

    def contact_points_world(self, frames: Frames) -> np.ndarray:
        """(B, C, 3) world positions of each contact's reference point."""
        return _world(frames, self.contact_body, self.contact_local)

    def loads_world(self, frames: Frames) -> np.ndarray:
        """(B, L, 3) world positions where the loads hang."""
        return _world(frames, self.load_body, self.load_local)


def _world(frames: Frames, body: np.ndarray, local: np.ndarray) -> np.ndarray:
    rot = frames.rotation[:, body]  # (B, N, 3, 3)
    return frames.origin[:, body] + np.einsum("bnij,nj->bni", rot, local)


def body_points(model: BodyModel, body: str) -> tuple[list[str], np.ndarray]:
    """A body's candidate contact points (names, (N, 3) body frame); its COM if it has none."""
    pts = {k: v for k, v in model.points.get(body, {}).items() if k != GRASP}
    if not pts:
        return ["com"], model.com[model.body_index(body)][None].copy()
    return list(pts), np.array(list(pts.values()))


def load_point(model: BodyModel, body: str) -> np.ndarray:
    """Where a load hangs on ``body`` (body frame): its grasp point, else its COM."""
    grasp = model.points.get(body, {}).get(GRASP)
    return np.array(grasp, dtype=float) if grasp is not None else model.com[model.body_index(body)].copy()


def compile_constraints(
    pose: Pose,
    model: BodyModel | None = None,
    *,
    friction: float = DEFAULT_FRICTION,
    contact_tolerance: float = DEFAULT_CONTACT_TOLERANCE,
    frames: Frames | None = None,
) -> Constraints:
    """Compile ``pose``'s constraints. ``friction`` is the default for contacts that give none."""
    model = model or default_model()
    if frames is None:
        frames = forward(model, pose.root_position, pose.root_rotation, pose.joints)
    c_body, c_normal, c_offset, c_weight, c_mu = [], [], [], [], []
    p_contact, p_body, p_local, p_name, p_offset, p_input = [], [], [], [], [], []
    for ci, c in enumerate(pose.contacts):
        b = model.body_index(c.body)
        normal = np.asarray(c.normal, dtype=float)
        normal = normal / np.linalg.norm(normal)  # the file reader normalises; poses built in code may not
        names, local = body_points(model, c.body)
        world = frames.point(b, local)[0]  # (N, 3)
        height = world @ normal
        touching = height <= height.min() + contact_tolerance
        c_body.append(b)
        c_normal.append(normal)
        c_offset.append(float(height.min()))
        c_weight.append(float(c.weight))
        c_mu.append(float(friction if c.friction is None else c.friction))
        for name, loc, t, h, x in zip(names, local, touching, height, world):
            if t:
                p_input.append(x)
                p_contact.append(ci)
                p_body.append(b)
                p_local.append(loc)
                p_name.append(name)
                p_offset.append(float(h))

    t_body = [model.body_index(t.body) for t in pose.targets]
    t_pos = frames.com[0, t_body] if t_body else np.zeros((0, 3))
    return Constraints(
        contact_body=np.array(c_body, dtype=int),
        contact_normal=np.array(c_normal, dtype=float).reshape(-1, 3),
        contact_offset=np.array(c_offset, dtype=float),
        contact_weight=np.array(c_weight, dtype=float),
        contact_friction=np.array(c_mu, dtype=float),
        point_contact=np.array(p_contact, dtype=int),
        point_body=np.array(p_body, dtype=int),
        point_local=np.array(p_local, dtype=float).reshape(-1, 3),
        point_name=tuple(p_name),
        point_offset=np.array(p_offset, dtype=float),
        point_input=np.array(p_input, dtype=float).reshape(-1, 3),
        target_body=np.array(t_body, dtype=int),
        target_axes=np.array([t.axes for t in pose.targets], dtype=float).reshape(-1, 3),
        target_weight=np.array([t.weight for t in pose.targets], dtype=float),
        target_position=np.array(t_pos, dtype=float).reshape(-1, 3),
        load_body=np.array([model.body_index(ld.body) for ld in pose.loads], dtype=int),
        load_mass=np.array([ld.mass for ld in pose.loads], dtype=float),
        load_local=np.array([load_point(model, ld.body) for ld in pose.loads], dtype=float).reshape(-1, 3),
    )
