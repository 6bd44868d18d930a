"""Rotation conventions, spelled out once.

Joint and root angles are intrinsic ZXY Euler angles ``theta = (z, x, y)``:
``R = Rz(z) @ Rx(x) @ Ry(y)``, rotations about the moving axes in that order,
the same as ``scipy.spatial.transform.Rotation.from_euler("ZXY", [z, x, y])``.
Radians everywhere in this module.

Every function takes arrays of any leading shape (``(..., 3)`` angles,
``(..., 3, 3)`` matrices): the batch version *is* the scalar version.

The singularity is at ``x = +-pi/2``, where only ``z + y`` (at +90 degrees) or
``z - y`` (at -90 degrees) is defined; :func:`euler_zxy_from_matrix` takes a
``reference`` so that a sequence of conversions stays continuous through it.
"""

from __future__ import annotations

import numpy as np

TAU = 2.0 * np.pi


def rot_x(a):
    """Rotation matrices about X by angles ``a`` (any shape) -> ``a.shape + (3, 3)``."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, i = np.zeros_like(a), np.ones_like(a)
    return np.stack([i, o, o, o, c, -s, o, s, c], axis=-1).reshape(a.shape + (3, 3))


def rot_y(a):
    """Rotation matrices about Y by angles ``a`` (any shape)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, i = np.zeros_like(a), np.ones_like(a)
    return np.stack([c, o, s, o, i, o, -s, o, c], axis=-1).reshape(a.shape + (3, 3))


def rot_z(a):
    """Rotation matrices about Z by angles ``a`` (any shape)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, i = np.zeros_like(a), np.ones_like(a)
    return np.stack([c, -s, o, s, c, o, o, o, i], axis=-1).reshape(a.shape + (3, 3))


_AXIS_ROT = {"x": rot_x, "y": rot_y, "z": rot_z}


def rot_axis(axis: str, a):
    """Rotation about the named principal axis ``"x"``, ``"y"`` or ``"z"``."""
    return _AXIS_ROT[axis](a)


def matrix_from_euler_zxy(theta):
    """``(..., 3)`` ZXY angles ``(z, x, y)`` -> ``(..., 3, 3)`` matrices ``Rz Rx Ry``.

    Written out in closed form (not three matrix products): this is the hot
    path of batched forward kinematics.
    """
    theta = np.asarray(theta, dtype=float)
    cz, sz = np.cos(theta[..., 0]), np.sin(theta[..., 0])
    cx, sx = np.cos(theta[..., 1]), np.sin(theta[..., 1])
    cy, sy = np.cos(theta[..., 2]), np.sin(theta[..., 2])
    r = np.empty(theta.shape[:-1] + (3, 3))
    r[..., 0, 0] = cz * cy - sz * sx * sy
    r[..., 0, 1] = -sz * cx
    r[..., 0, 2] = cz * sy + sz * sx * cy
    r[..., 1, 0] = sz * cy + cz * sx * sy
    r[..., 1, 1] = cz * cx
    r[..., 1, 2] = sz * sy - cz * sx * cy
    r[..., 2, 0] = -cx * sy
    r[..., 2, 1] = sx
    r[..., 2, 2] = cx * cy
    return r


def wrap_angle(a):
    """Angles wrapped into ``[-pi, pi)``."""
    return (np.asarray(a, dtype=float) + np.pi) % TAU - np.pi


def _nearest_turn(a, ref):
    """``a`` shifted by whole turns to lie within pi of ``ref``."""
    return ref + wrap_angle(a - ref)


def euler_zxy_from_matrix(r, reference=None, *, lock_tol: float = 1e-9):
    """``(..., 3, 3)`` rotation matrices -> ``(..., 3)`` ZXY angles ``(z, x, y)``.

    Without ``reference``: the principal solution, ``x`` in ``[-pi/2, pi/2]``,
    ``z`` and ``y`` in ``[-pi, pi)``; at gimbal lock ``z`` is set to 0.

    With ``reference`` (angles of the same shape, e.g. the previous sample or
    the current servo angles): of the two Euler solutions, each shifted by
    whole turns, the one nearest ``reference``; at (or near) gimbal lock the
    free combination keeps ``z`` from the reference. The result is then
    continuous along any continuous path of rotations.
    """
    r = np.asarray(r, dtype=float)
    sx = np.clip(r[..., 2, 1], -1.0, 1.0)
    cx = np.hypot(r[..., 0, 1], r[..., 1, 1])
    x = np.arctan2(sx, cx)
    locked = cx < lock_tol
    z = np.where(locked, 0.0, np.arctan2(-r[..., 0, 1], r[..., 1, 1]))
    y = np.where(locked, 0.0, np.arctan2(-r[..., 2, 0], r[..., 2, 2]))
    if reference is None:
        # At the lock, R00 = cos(z +- y) and R10 = sin(z +- y) with z = 0.
        y_lock = np.sign(sx) * np.arctan2(r[..., 1, 0], r[..., 0, 0])
        return np.stack([z, x, np.where(locked, y_lock, y)], axis=-1)

    ref = np.broadcast_to(np.asarray(reference, dtype=float), x.shape + (3,))
    # The second solution of the same rotation: (z + pi, pi - x, y + pi).
    cands = np.stack(
        [np.stack([z, x, y], -1), np.stack([z + np.pi, np.pi - x, y + np.pi], -1)], 0
    )
    cands = _nearest_turn(cands, ref[None])
    cost = np.sum((cands - ref[None]) ** 2, axis=-1)
    best = np.where((cost[1] < cost[0])[..., None], cands[1], cands[0])

    # Near the lock z and y are ill-conditioned separately; keep the reference's
    # z and solve y from the well-defined combination.
    near = cx < 1e-6
    if np.any(near):
        zr = ref[..., 0]
        s = np.sign(sx)
        phi = np.arctan2(r[..., 1, 0], r[..., 0, 0])  # z + s*y
        y_l = _nearest_turn(s * (phi - zr), ref[..., 2])
        x_l = _nearest_turn(np.where(sx >= 0, np.pi / 2, -np.pi / 2), ref[..., 1])
        lock_sol = np.stack([zr, x_l, y_l], -1)
        best = np.where(near[..., None], lock_sol, best)
    return best


def euler_zxy_axes(parent_rotation, theta):
    """World directions of the three joint axes, in the order z, x, y.

    For ``R = R_parent Rz(z) Rx(x) Ry(y)``: ``a_z`` is the parent's Z, ``a_x``
    is X after the Z turn, ``a_y`` is Y after both turns. These are the axes
    of the generalized torques (docs/DESIGN.md). Returns ``(..., 3, 3)`` with the
    axes as rows ``[a_z, a_x, a_y]``.
    """
    theta = np.asarray(theta, dtype=float)
    pz = np.asarray(parent_rotation, dtype=float)
    rz = pz @ rot_z(theta[..., 0])
    rzx = rz @ rot_x(theta[..., 1])
    return np.stack([pz[..., :, 2], rz[..., :, 0], rzx[..., :, 1]], axis=-2)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis, broadcasting (faster than np.cross for the statics' small arrays)."""
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )
