"""Choosing a camera for a scene: a named view, framing everything, turned where the scene needs it.

:func:`camera_for` fits a named view (camera.py) to the whole scene (the
figures, the props, the floor marks: their points, not their box, so the
figure fills the frame) and turns it where the named direction would hide
what the pose is about (:func:`view_direction`): the three-quarter view is
chosen among the directions round the figure by how much of its limbs the
rest of it hides (docs/pictures.md).
"""

from __future__ import annotations

import numpy as np

from dessin.model.body import default_model
from dessin.model.sides import SIDES
from dessin.view import camera as cameras
from dessin.view.drawables import Drawing


MARGIN = 0.06  # of the picture's half height (or width) left free around the framed points


def camera_for(scene: Drawing, view: str, size, *, look_around: bool = True) -> cameras.Camera:
    """A named view framing the whole scene: the figures, the props and the floor marks
    (``look_around``: as :func:`view_direction`)."""
    points = scene.frame_points if len(scene.frame_points) else None
    direction = view_direction(scene, view, look_around=look_around)
    return cameras.fit(scene.scene_bounds, view, size[0] / size[1], margin=MARGIN, direction=direction, points=points)


TURNS_DEG = (0.0, 20.0, -20.0, 35.0, -35.0, 50.0, -50.0)  # a front, back or side view turns this far about Z ...
HIDDEN = 0.35  # ... until no more than this fraction of the target bodies is behind the rest
COVER_M = 0.03  # a vertex nearer the camera within this distance across the view hides one behind it


def view_direction(scene: Drawing, view: str, *, look_around: bool = True) -> np.ndarray:
    """The named view's direction, turned where the scene needs it: the three-quarter view goes
    round the figure to where the fewest of its limbs hide behind the rest of it (and no desk or
    wall stands between it and the camera); the front, back and side views turn a little when the
    bodies the pose holds in place (its targets: pose5's lifted foot) would hide behind the rest of
    the figure. Without ``look_around`` (the live window, where the user orbits the camera at will
    and a fit should not take a second) the three-quarter view only moves behind the figure when
    furniture stands in the way."""
    direction = np.asarray(cameras.VIEWS[view][0], dtype=float)
    if view == "three-quarter" and not look_around:
        return direction * [-1.0, 1.0, 1.0] if _in_the_way(scene, direction) else direction
    if view == "three-quarter" and len(scene.figure_body):
        return _least_hidden(scene, direction)
    if view in ("front", "back", "side") and scene.focus.any():
        tried = []
        for turn in TURNS_DEG:
            d = _turned(direction, turn)
            tried.append((_hidden_fraction(scene.figure_points, scene.focus, scene.focus_limb, d), d))
            if tried[-1][0] <= HIDDEN:
                break
        direction = min(tried, key=lambda t: t[0])[1]
    return direction


ROUND_STEP_DEG = 30.0  # the three-quarter view tries the directions round the figure this far apart ...
OFF_DIAGONAL = 0.75  # ... each costing this per 45 degrees away from the named view or its mirror images (front-left, back-right, back-left)
BEHIND = 0.5  # ... and this from behind the figure, where its face does not show
LIMBS = ("upper_arm", "forearm", "hand", "thigh", "shank", "foot")


def _limb_hidden(scene: Drawing, direction) -> float:
    """How much of the limbs (both sides) a camera looking from ``direction`` loses: per limb, 1 -
    (the fraction of it the rest of the figure leaves uncovered) x (the sine between its length
    and the line of sight: a limb pointing at the camera shows little, however uncovered), summed."""
    model = default_model()
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    seen = _projected(scene.figure_points, d)
    total = 0.0
    for name in (f"{limb}_{side}" for limb in LIMBS for side in SIDES):
        b = model.body_index(name)
        mine = scene.figure_body == b
        shown = 1.0 - _hidden_fraction(scene.figure_points, mine, np.isin(scene.figure_body, [b, model.parent[b]]), d, seen)
        total += 1.0 - shown * float(np.linalg.norm(np.cross(_length_axis(scene.figure_points[mine]), d)))
    return total


def _length_axis(points: np.ndarray) -> np.ndarray:
    """The unit direction along which ``points`` spread the most (a limb's length)."""
    return np.linalg.svd(points - points.mean(0), full_matrices=False)[2][0]


def _least_hidden(scene: Drawing, named) -> np.ndarray:
    """The direction at the named one's height round the figure that hides the least of its limbs,
    near the named one or a mirror image of it, from the front rather than from behind, with no
    furniture in the way (the named one if every direction has some)."""
    a0 = np.rad2deg(np.arctan2(named[1], named[0]))
    mirrors = np.array([a0, -a0, 180.0 - a0, a0 - 180.0])
    best, best_cost = named, np.inf
    for turn in np.arange(0.0, 360.0, ROUND_STEP_DEG):
        d = _turned(named, turn)
        if _in_the_way(scene, d):
            continue
        off = np.abs((a0 + turn - mirrors + 180.0) % 360.0 - 180.0).min()  # degrees from the nearest mirror image
        cost = _limb_hidden(scene, d) + OFF_DIAGONAL * off / 45.0 + BEHIND * float(d[:2] @ scene.facing[:2] < 0)
        if cost < best_cost - 1e-9:
            best, best_cost = d, cost
    return best


def _turned(direction, degrees: float) -> np.ndarray:
    a = np.deg2rad(degrees)
    c, s = np.cos(a), np.sin(a)
    return np.array([c * direction[0] - s * direction[1], s * direction[0] + c * direction[1], direction[2]])


def _projected(points: np.ndarray, direction) -> tuple[np.ndarray, np.ndarray]:
    """Points seen from ``direction``: their picture-plane coordinates ``(N, 2)`` and depth (larger: nearer)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    u = np.cross(d, [0.0, 0.0, 1.0])
    u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-9 else np.array([0.0, 1.0, 0.0])
    v = np.cross(u, d)
    return points @ np.stack([u, v]).T, points @ d


def _hidden_fraction(points: np.ndarray, focus: np.ndarray, limb: np.ndarray, direction, seen=None) -> float:
    """The fraction of the focus vertices that the vertices of bodies off its limb (``limb``: the
    focus bodies and their parents, which meet them at the joint) cover seen from ``direction``
    (``seen``: :func:`_projected` of the points, when already known)."""
    plane, depth = seen if seen is not None else _projected(points, direction)
    mine, rest = np.nonzero(focus)[0][::6], np.nonzero(~limb)[0][::3]
    lo, hi = plane[mine].min(0) - COVER_M, plane[mine].max(0) + COVER_M
    rest = rest[np.all((plane[rest] > lo) & (plane[rest] < hi), axis=1)]  # only what can cover the focus
    gap2 = ((plane[mine, None, :] - plane[None, rest, :]) ** 2).sum(axis=2)
    covered = (gap2 < COVER_M**2) & (depth[None, rest] > depth[mine, None] + COVER_M)
    return float(covered.any(axis=1).mean())


IN_THE_WAY_M = 0.2  # furniture whose middle is this much nearer the camera than the figure's


def _in_the_way(scene: Drawing, direction) -> bool:
    """Whether a piece of furniture (a desk, a wall) stands between the figure and a camera looking from ``direction``."""
    d = np.array([direction[0], direction[1], 0.0])
    middle = scene.bounds.mean(0)
    return any(float((box.mean(0) - middle) @ d) / np.linalg.norm(d) > IN_THE_WAY_M for box in scene.furniture)
