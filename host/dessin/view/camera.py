"""Cameras: named views of the figure, and the matrices the renderer uses.

A :class:`Camera` looks from ``eye`` at ``target`` with ``up`` (world frame,
Z up) through a perspective of vertical field of view ``fov_deg``. Matrices
are numpy ``(4, 4)`` in the usual OpenGL convention (column vectors, camera
looking down its -Z); the renderer transposes them for GLSL's column-major
layout.

Named views (the figure faces world +X): ``front`` looks at its face from +X,
``back`` from -X, ``side`` from its right (-Y, the figure faces right in the
picture), ``three-quarter`` from front-right and a little above, ``top``
straight down with the figure's front up in the picture. :func:`fit` places
the camera so that a bounding box (or a set of points: what a scene shows)
fills the frame with a margin, centred.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Direction from the target to the eye, and the picture's up, per named view.
VIEWS = {
    "front": ((1.0, 0.0, 0.08), (0.0, 0.0, 1.0)),
    "back": ((-1.0, 0.0, 0.08), (0.0, 0.0, 1.0)),
    "side": ((0.0, -1.0, 0.08), (0.0, 0.0, 1.0)),
    "three-quarter": ((0.78, -0.62, 0.42), (0.0, 0.0, 1.0)),
    "top": ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0)),
}


@dataclass
class Camera:
    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov_deg: float = 28.0
    near: float = 0.05
    far: float = 50.0

    def view(self) -> np.ndarray:
        f = self.target - self.eye
        f = f / np.linalg.norm(f)
        s = np.cross(f, self.up)
        s /= np.linalg.norm(s)
        u = np.cross(s, f)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -f
        m[:3, 3] = -m[:3, :3] @ self.eye
        return m

    def projection(self, aspect: float) -> np.ndarray:
        t = 1.0 / np.tan(np.deg2rad(self.fov_deg) / 2.0)
        n, f = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0] = t / aspect
        m[1, 1] = t
        m[2, 2] = (f + n) / (n - f)
        m[2, 3] = 2.0 * f * n / (n - f)
        m[3, 2] = -1.0
        return m

    def matrix(self, aspect: float) -> np.ndarray:
        return self.projection(aspect) @ self.view()


def _corners(bounds: np.ndarray) -> np.ndarray:
    lo, hi = bounds
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def fit(bounds, view: str = "front", aspect: float = 1.0, *, margin: float = 0.1, fov_deg: float = 28.0, direction=None, points=None) -> Camera:
    """A camera of the named ``view`` framing the box ``bounds`` ((2, 3) min, max);
    ``direction`` (target to eye) replaces the view's own where a scene needs another.
    With ``points`` ((N, 3)) the camera frames those points, centred in the picture, instead of the
    box's corners: a box's corners seen from above reach far beyond the figure, which then fills
    only part of the frame."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}")
    own, up = (np.asarray(v, dtype=float) for v in VIEWS[view])
    direction = own if direction is None else np.array(direction, dtype=float)
    direction /= np.linalg.norm(direction)
    bounds = np.asarray(bounds, dtype=float)
    framed = _corners(bounds) if points is None else np.asarray(points, dtype=float)
    centre = bounds.mean(axis=0)
    cam = Camera(eye=centre + direction, target=centre, up=up, fov_deg=fov_deg)
    rot = cam.view()[:3, :3]
    # Centre the framed points' extent across the picture plane (the box's middle is not their picture's middle).
    local = (framed - centre) @ rot.T
    centre = centre + rot[:2].T @ ((local[:, :2].min(0) + local[:, :2].max(0)) / 2)
    cam.target = centre
    # Extents in the camera's picture plane, then the distance at which they fit.
    local = (framed - centre) @ rot.T
    half_h = np.tan(np.deg2rad(fov_deg) / 2.0)
    need = np.maximum(np.abs(local[:, 0]) / (half_h * aspect), np.abs(local[:, 1]) / half_h)
    distance = float(np.max(need / (1.0 - margin) + local[:, 2]))
    cam.eye = centre + direction * max(distance, 0.3)
    return cam


def orbit(target, yaw: float, pitch: float, distance: float, fov_deg: float = 28.0) -> Camera:
    """A camera on a sphere around ``target``: ``yaw`` about world Z from +X, ``pitch`` above the horizon (radians)."""
    d = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
    return Camera(eye=np.asarray(target, float) + distance * d, target=np.asarray(target, float), up=np.array([0.0, 0.0, 1.0]), fov_deg=fov_deg)
