"""Servo angles to the paper's ZXY joint angles, and back.

A joint's servos form a chain about distinct joint-frame axes, in mechanical
order from the parent body outwards (doll.py), so the joint's rotation is
``R = R_a1(q1) @ R_a2(q2) @ R_a3(q3)`` (moving axes). The model's joint angles
are ZXY Euler angles of that same rotation (rotation.py, docs/DESIGN.md).

Back from ZXY to servo angles:
- three servos (a full gimbal, Tait-Bryan in the chain's order): closed form,
  by relabelling the axes so the chain reads Z, X, Y and reusing
  :func:`dessin.model.rotation.euler_zxy_from_matrix`, which is continuous through
  gimbal lock given a reference;
- one or two servos: the nearest reachable rotation (least Frobenius
  distance; one axis in closed form, two by exact alternating one-axis
  steps from a closed-form start);
- every angle is shifted by whole turns to the reference (the present servo
  angles), so a conversion never asks a servo to travel a whole turn.

Radians throughout; arrays batch over any leading shape: servo angles
``(..., n_servos)`` in the doll's bus order, joint angles ``(..., 18, 3)``.
"""

from __future__ import annotations

import numpy as np

from dessin.doll.description import Doll
from dessin.model.rotation import euler_zxy_from_matrix, matrix_from_euler_zxy, rot_axis, wrap_angle

_INDEX = {"x": 0, "y": 1, "z": 2}
_ZXY = (2, 0, 1)  # the chain order euler_zxy_from_matrix decomposes


def chain_rotation(axes: str, q) -> np.ndarray:
    """``(..., k)`` angles about ``axes`` (e.g. ``"yxz"``) -> ``(..., 3, 3)`` product."""
    q = np.asarray(q, dtype=float)
    r = np.broadcast_to(np.eye(3), q.shape[:-1] + (3, 3)).copy()
    for k, ax in enumerate(axes):
        r = r @ rot_axis(ax, q[..., k])
    return r


def _relabel(axes: str) -> tuple[np.ndarray, np.ndarray]:
    """A proper rotation ``P`` and signs ``s`` with ``P R_ai(q) P^T = R_(z,x,y)_i(s_i q)``."""
    p = np.zeros((3, 3))
    s = np.ones(3)
    for k, ax in enumerate(axes):
        p[_ZXY[k], _INDEX[ax]] = 1.0
    if np.linalg.det(p) < 0:
        p[_ZXY[2]] *= -1.0
        s[2] = -1.0
    return p, s


def _near_turn(a, ref):
    return ref + wrap_angle(a - ref)


def _gimbal_angles(axes: str, r, reference, limits) -> np.ndarray:
    """Closed form for three distinct axes: of the two solutions, the one inside
    the limits (when only one is) nearest the reference."""
    p, s = _relabel(axes)
    m = p @ r @ p.T
    ref = reference * s
    first = euler_zxy_from_matrix(m, reference=ref) * s
    # Every Tait-Bryan rotation has a second solution (a + pi, pi - b, c + pi).
    second = np.stack([first[..., 0] + np.pi, np.pi - first[..., 1], first[..., 2] + np.pi], -1)
    second = _near_turn(second, reference)
    cands = np.stack([first, second], 0)
    outside = np.sum(np.maximum(limits[..., 0] - cands, 0) + np.maximum(cands - limits[..., 1], 0), -1)
    cost = 100.0 * outside + np.sum((cands - reference) ** 2, -1)
    return np.where((cost[1] < cost[0] - 1e-12)[..., None], cands[1], cands[0])


def _one_axis(axis: str, m) -> np.ndarray:
    """The angle about ``axis`` whose rotation is nearest ``m`` (max trace(R^T m))."""
    a = _INDEX[axis]
    b, c = (a + 1) % 3, (a + 2) % 3
    return np.arctan2(m[..., c, b] - m[..., b, c], m[..., b, b] + m[..., c, c])


def _two_axes(axes: str, r, iterations: int = 40) -> np.ndarray:
    """Nearest ``R_a1(q1) R_a2(q2)`` to ``r``: start from the full-gimbal
    solution with the missing axis last, then exact alternating steps (each
    step solves one angle in closed form, so the distance never grows)."""
    missing = next(ax for ax in "xyz" if ax not in axes)
    full = _gimbal_angles(axes + missing, r, np.zeros(r.shape[:-2] + (3,)), np.full(r.shape[:-2] + (3, 2), [-np.pi, np.pi]))
    q1, q2 = full[..., 0], full[..., 1]
    for _ in range(iterations):
        q2 = _one_axis(axes[1], np.swapaxes(rot_axis(axes[0], q1), -1, -2) @ r)
        q1 = _one_axis(axes[0], r @ np.swapaxes(rot_axis(axes[1], q2), -1, -2))
    return np.stack([q1, q2], -1)


def chain_angles(axes: str, r, reference=None, limits=None) -> np.ndarray:
    """Rotation(s) ``(..., 3, 3)`` -> the chain's ``(..., k)`` angles, nearest
    reachable, each within half a turn of ``reference`` (default: the middle
    of ``limits``, or 0)."""
    r = np.asarray(r, dtype=float)
    k = len(axes)
    shape = r.shape[:-2] + (k,)
    lim = np.broadcast_to(np.asarray(limits, dtype=float), shape + (2,)) if limits is not None else np.broadcast_to([-np.pi, np.pi], shape + (2,))
    ref = np.broadcast_to(np.asarray(reference, dtype=float), shape) if reference is not None else lim.mean(-1)
    if k == 3:
        return _gimbal_angles(axes, r, ref, lim)
    if k == 2:
        return _near_turn(_two_axes(axes, r), ref)
    if k == 1:
        return _near_turn(_one_axis(axes, r)[..., None], ref)
    raise ValueError(f"a chain of {k} servos: at most 3")


class ServoMap:
    """The doll's servo angles <-> the body model's joint angles (batched).

    ``joints_from_servos(q)``: ``(..., n)`` servo angles -> ``(..., 18, 3)`` ZXY.
    ``servos_from_joints(theta, reference)``: the inverse, nearest reachable.
    ``project(theta)``: the nearest joint angles the doll can take (within its
    servo limits): what the optimizer searches in when a doll is attached.
    """

    def __init__(self, doll: Doll):
        self.doll = doll
        model = doll.model
        self.n = len(doll.servos)
        self.limits = doll.limits  # (n, 2)
        self.chains = []  # (joint index, axes string, servo indices)
        for joint, idx in doll.chains.items():
            axes = "".join(doll.servos[i].axis for i in idx)
            self.chains.append((model.joint_index(joint), axes, np.array(idx)))
        # The ZXY reference without history: the middle of the model's ranges,
        # so e.g. an abducted shoulder reads x > 90 degrees as the model expects.
        self.joint_mid = model.joint_range.mean(-1)
        self.n_joints = model.n_joints

    def joints_from_servos(self, q, reference=None) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        out = np.zeros(q.shape[:-1] + (self.n_joints, 3))
        ref = self.joint_mid if reference is None else np.asarray(reference, dtype=float)
        ref = np.broadcast_to(ref, out.shape)
        for j, axes, idx in self.chains:
            r = chain_rotation(axes, q[..., idx])
            out[..., j, :] = euler_zxy_from_matrix(r, reference=ref[..., j, :])
        return out

    def servos_from_joints(self, theta, reference=None, *, clamp: bool = True) -> np.ndarray:
        """ZXY ``(..., 18, 3)`` -> servo angles ``(..., n)``; ``reference`` is the
        present servo angles (continuity, no whole turns); ``clamp`` keeps the
        result within each servo's limits."""
        theta = np.asarray(theta, dtype=float)
        q = np.zeros(theta.shape[:-2] + (self.n,))
        for j, axes, idx in self.chains:
            r = matrix_from_euler_zxy(theta[..., j, :])
            ref = None if reference is None else np.asarray(reference, dtype=float)[..., idx]
            q[..., idx] = chain_angles(axes, r, ref, self.limits[idx])
        if clamp:
            q = np.clip(q, self.limits[:, 0], self.limits[:, 1])
        return q

    def project(self, theta, reference=None) -> np.ndarray:
        """The doll-reachable joint angles nearest ``theta`` (same shape).

        Joints without servos come back at 0; the ZXY representation follows
        ``theta`` itself, so an already reachable pose is returned unchanged.
        """
        theta = np.asarray(theta, dtype=float)
        q = self.servos_from_joints(theta, reference)
        return self.joints_from_servos(q, reference=theta)
