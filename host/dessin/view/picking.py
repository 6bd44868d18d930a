"""Which body is under the cursor: rays from the camera cast against the mannequin.

:func:`cursor_ray` turns a window position (pixels, origin top left, as GLFW
reports the cursor) into a world ray through the camera's perspective;
:func:`project` is its inverse, a world point's window position. :func:`pick`
intersects the ray with the triangles of the posed mannequin (the very mesh
the window draws, so what is hit is what is seen) and returns the nearest
body hit.
"""

from __future__ import annotations

import numpy as np

from dessin.model.kinematics import Frames
from dessin.view.camera import Camera
from dessin.model.mannequin import Mannequin


def cursor_ray(camera: Camera, size, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
    """(origin on the near plane, unit direction) of the ray through window pixel (x, y) of ``size`` (w, h)."""
    w, h = size
    ndc = np.array([2.0 * x / w - 1.0, 1.0 - 2.0 * y / h])
    inverse = np.linalg.inv(camera.matrix(w / h))
    near, far = (inverse @ np.array([*ndc, z, 1.0]) for z in (-1.0, 1.0))
    near, far = near[:3] / near[3], far[:3] / far[3]
    d = far - near
    return near, d / np.linalg.norm(d)


def project(camera: Camera, size, point) -> tuple[float, float]:
    """Window position (x, y) of a world point."""
    w, h = size
    clip = camera.matrix(w / h) @ np.array([*np.asarray(point, dtype=float), 1.0])
    nx, ny = clip[:2] / clip[3]
    return float((nx + 1.0) * w / 2.0), float((1.0 - ny) * h / 2.0)


def ray_plane(origin, direction, point, normal) -> np.ndarray | None:
    """Where the ray meets the plane through ``point`` with ``normal`` (None: parallel or behind)."""
    den = float(np.dot(direction, normal))
    if abs(den) < 1e-9:
        return None
    t = float(np.dot(np.asarray(point) - origin, normal)) / den
    return None if t < 0 else origin + t * direction


def pick(mannequin: Mannequin, frames: Frames, origin, direction) -> int | None:
    """The body whose drawn surface the ray meets first (None: it meets none).

    Moller-Trumbore, all triangles at once."""
    pos, _ = mannequin.posed(frames)
    tri = mannequin.local.indices
    v0 = pos[tri[:, 0]]
    e1, e2 = pos[tri[:, 1]] - v0, pos[tri[:, 2]] - v0
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - v0
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    if not hit.any():
        return None
    first = np.flatnonzero(hit)[np.argmin(t[hit])]
    return int(mannequin.body[tri[first, 0]])
