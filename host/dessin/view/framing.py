"""Choosing a camera for a scene: a named view, framing everything, turned where the scene needs it.

:func:`camera_for` fits a named view (camera.py) to the whole scene (the
figures, the props, the floor marks) and turns it where the named direction
would hide what the pose is about (:func:`view_direction`).
"""

from __future__ import annotations

import numpy as np

from dessin.view import camera as cameras
from dessin.view.drawables import Drawing


def camera_for(scene: Drawing, view: str, size) -> cameras.Camera:
    """A named view framing the whole scene: the figures, the props and the floor marks."""
    return cameras.fit(scene.scene_bounds, view, size[0] / size[1], direction=view_direction(scene, view))


TURNS_DEG = (0.0, 20.0, -20.0, 35.0, -35.0, 50.0, -50.0)  # a front, back or side view turns this far about Z ...
HIDDEN = 0.35  # ... until no more than this fraction of the target bodies is behind the rest
COVER_M = 0.03  # a vertex nearer the camera within this distance across the view hides one behind it


def view_direction(scene: Drawing, view: str) -> np.ndarray:
    """The named view's direction, turned where the scene needs it: the three-quarter view looks
    from behind when a desk or wall in front of the figure would stand between it and the camera; the
    front, back and side views turn a little when the bodies the pose holds in place (its
    targets: pose5's lifted foot) would hide behind the rest of the figure."""
    direction = np.asarray(cameras.VIEWS[view][0], dtype=float)
    if view == "three-quarter" and _in_the_way(scene, direction):
        direction = direction * [-1.0, 1.0, 1.0]
    if view in ("front", "back", "side") and scene.focus.any():
        tried = []
        for turn in TURNS_DEG:
            d = _turned(direction, turn)
            tried.append((_hidden_fraction(scene.figure_points, scene.focus, scene.focus_limb, d), d))
            if tried[-1][0] <= HIDDEN:
                break
        direction = min(tried, key=lambda t: t[0])[1]
    return direction


def _turned(direction, degrees: float) -> np.ndarray:
    a = np.deg2rad(degrees)
    c, s = np.cos(a), np.sin(a)
    return np.array([c * direction[0] - s * direction[1], s * direction[0] + c * direction[1], direction[2]])


def _hidden_fraction(points: np.ndarray, focus: np.ndarray, limb: np.ndarray, direction) -> float:
    """The fraction of the focus vertices that the vertices of bodies off its limb (``limb``: the
    focus bodies and their parents, which meet them at the joint) cover seen from ``direction``."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    u = np.cross(d, [0.0, 0.0, 1.0])
    u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-9 else np.array([0.0, 1.0, 0.0])
    v = np.cross(u, d)
    plane = points @ np.stack([u, v]).T
    depth = points @ d  # larger: nearer the camera
    mine, rest = np.nonzero(focus)[0][::6], np.nonzero(~limb)[0][::3]
    lo, hi = plane[mine].min(0) - COVER_M, plane[mine].max(0) + COVER_M
    rest = rest[np.all((plane[rest] > lo) & (plane[rest] < hi), axis=1)]  # only what can cover the focus
    gap = np.linalg.norm(plane[mine, None, :] - plane[None, rest, :], axis=2)
    covered = (gap < COVER_M) & (depth[None, rest] > depth[mine, None] + COVER_M)
    return float(covered.any(axis=1).mean())


IN_THE_WAY_M = 0.2  # furniture whose middle is this much nearer the camera than the figure's


def _in_the_way(scene: Drawing, direction) -> bool:
    """Whether a piece of furniture (a desk, a wall) stands between the figure and a camera looking from ``direction``."""
    d = np.array([direction[0], direction[1], 0.0])
    middle = scene.bounds.mean(0)
    return any(float((box.mean(0) - middle) @ d) / np.linalg.norm(d) > IN_THE_WAY_M for box in scene.furniture)
