"""The pictures judged as an illustrator would: line art without fills, the support polygon flat on
the floor, the targets marked, the figure's facing readable, the view that hides the least, the
furniture's edges unbroken, the figure filling the frame. Real EGL renders, inspected pixel by pixel."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
from scipy.ndimage import binary_erosion, binary_fill_holes

from dessin.model.body import default_model
from dessin.model.pose import load_pose, scenario_names
from dessin.view import camera as cameras
from dessin.view.drawables import TARGET_RGBA, Layer
from dessin.view.framing import camera_for
from dessin.view.picture import picture, scene_for

from .conftest import bbox, figure_mask, standing

SIZE = (640, 360)


def _ink_of(scene, changed, camera, size=SIZE, style="shaded"):
    """Pixels that differ between ``scene`` and ``changed`` seen by ``camera``."""
    from dessin.view.picture import shared_renderer

    r = shared_renderer()
    a = r.image(scene, camera, size, style, grid=False).astype(int)
    b = r.image(changed, camera, size, style, grid=False).astype(int)
    return np.abs(a - b).max(axis=2) > 20


def _project(camera, points, size=SIZE):
    h = np.c_[points, np.ones(len(points))] @ camera.matrix(size[0] / size[1]).T
    ndc = h[:, :2] / h[:, 3:4]
    return np.c_[(ndc[:, 0] + 1) / 2 * size[0], (1 - ndc[:, 1]) / 2 * size[1]]


def _without(scene, body: str):
    """A copy of ``scene`` with one body of the solid figure moved far away."""
    away = copy.deepcopy(scene)
    mine = scene.figure_body == default_model().body_index(body)
    away.solid.positions[: len(mine)][mine] += [0.0, 0.0, 50.0]
    return away


def test_line_art_draws_the_centre_of_mass_and_the_arrows_as_outlines():
    size = (1280, 720)
    scene = scene_for(load_pose("pose4"))
    bare = copy.deepcopy(scene)
    bare.marks, bare.com_radius = Layer.empty(), 0.0
    cam = camera_for(scene, "three-quarter", size)
    from dessin.view.picture import shared_renderer

    img = shared_renderer().image(scene, cam, size, "outline")
    assert (img[..., 0] == img[..., 1]).all() and (img[..., 1] == img[..., 2]).all(), "no colour"
    ink = _ink_of(scene, bare, cam, size, "outline")
    assert ink.sum() > 300, "the marks are drawn"
    # Outlines, not fills: nothing of the marks' ink survives thinning by two pixels.
    assert binary_erosion(ink, iterations=2).sum() < 0.02 * ink.sum()
    # The centre of mass: an open circle with a cross (ink at its centre, paper between cross and rim).
    cx, cy = np.round(_project(cam, scene.com[None], size)[0]).astype(int)
    r = np.linalg.norm(_project(cam, (scene.com + [0, 0, scene.com_radius])[None], size)[0] - [cx, cy])
    assert ink[cy - 1 : cy + 2, cx - 1 : cx + 2].any(), "the cross"
    d = int(round(0.45 * r))
    assert not any(ink[cy + sy * d, cx + sx * d] for sx in (-1, 1) for sy in (-1, 1)), "open between the cross's arms"


def test_the_support_polygon_fades_as_the_camera_comes_down_to_the_floor():
    """The support polygon's outline and patch: a region of the floor from above, all but gone
    edge on (where its near and far edges and its fill read as a slab under the feet, a drum)."""
    scene = scene_for(load_pose("pose2"))
    bare = dataclasses.replace(scene, overlay=Layer.empty(), lines=np.zeros((0, 2, 3)), line_colors=np.zeros((0, 4)))

    def ink(view):  # how much the support polygon changes the picture
        a, b = (scene_pixels(s, view) for s in (scene, bare))
        return np.abs(a - b).max(axis=2).sum()

    top, side = ink("top"), ink("side")
    assert top > 20000 and side < top / 20, (top, side)


def scene_pixels(scene, view, style="shaded"):
    from dessin.view.picture import shared_renderer

    return shared_renderer().image(scene, camera_for(scene, view, SIZE), SIZE, style, grid=False).astype(int)


@pytest.mark.parametrize("style", ["shaded", "outline"])
def test_targets_are_marked_with_a_legend_entry(style):
    pose = load_pose("pose3")  # the right hand held in z
    free = copy.deepcopy(pose)
    free.targets = []
    scene, plain = scene_for(pose), scene_for(free)
    assert len(scene.target_lines) and not len(plain.target_lines)
    cam = camera_for(scene, "three-quarter", SIZE)
    ink = _ink_of(scene, dataclasses.replace(scene, target_lines=np.zeros((0, 2, 3))), cam, style=style)
    at = _project(cam, scene_held(pose)[None])[0]
    ys, xs = np.nonzero(ink)
    assert len(xs) > 30 and np.hypot(xs - at[0], ys - at[1]).min() < 4, "a mark at the held position"
    # ... with a line along the held axis (z): ink well above and below the held position.
    up = _project(cam, (scene_held(pose) + [0, 0, 0.08])[None])[0]
    assert np.hypot(xs - up[0], ys - up[1]).min() < 3
    img = picture(pose, style=style, size=SIZE).astype(int)
    if style == "shaded":
        mark = np.abs(img - np.asarray(TARGET_RGBA[:3]) * 255).max(axis=2) < 40
        assert mark.sum() > 20
    else:
        assert (img[..., 0] == img[..., 2]).all(), "line art stays grey"
    corner = (slice(SIZE[1] - 90, SIZE[1]), slice(0, 120))
    legend = np.abs(img[corner] - picture(free, style=style, size=SIZE).astype(int)[corner]).max(axis=2) > 60
    assert legend.sum() > 40, "the legend's target entry"


def scene_held(pose):
    from dessin.model.kinematics import forward

    model = default_model()
    frames = forward(model, pose.root_position, pose.root_rotation, pose.joints)
    return frames.com[0, model.body_index(pose.targets[0].body)]


def _head_camera(scene, view):
    head = scene.figure_points[scene.figure_body == default_model().body_index("head")]
    return cameras.fit(np.stack([head.min(0), head.max(0)]), view, SIZE[0] / SIZE[1], points=head)


def test_the_face_shows_which_way_the_head_faces():
    """Line art of the head alone: lines inside its outline from the front (brow, nose), none from behind."""
    from dessin.view.picture import shared_renderer

    scene = _alone(scene_for(standing(), statics=False), "head")

    def features(view):
        img = shared_renderer().image(scene, _head_camera(scene, view), SIZE, "outline")
        ink = img[..., 0] < 160
        inside = binary_erosion(binary_fill_holes(ink), iterations=4)
        rows = np.nonzero(inside.any(axis=1))[0]
        inside[rows[0] + int(0.65 * (rows[-1] - rows[0])) :] = False  # above the head's joint ball, whose rim crosses the outline
        return (ink & inside).sum()

    front, back = features("front"), features("back")
    assert front > 60 and back < front / 4, (front, back)


def _alone(scene, body: str):
    """A copy of ``scene`` with every body of the solid figure but one moved far away."""
    alone = copy.deepcopy(scene)
    n = len(scene.figure_body)
    alone.solid.positions[:n][scene.figure_body != default_model().body_index(body)] += [0.0, 0.0, 50.0]
    return alone


def test_the_toes_are_wider_than_the_heel():
    """The foot alone seen from above: wider across the toes than across the heel (a toe box)."""
    scene = scene_for(standing(), statics=False)
    alone = _alone(scene, "foot_r")
    pts = scene.figure_points[scene.figure_body == default_model().body_index("foot_r")]
    cam = cameras.fit(np.stack([pts.min(0), pts.max(0)]), "top", SIZE[0] / SIZE[1], points=pts)
    mask = _ink_of(alone, _without(alone, "foot_r"), cam)
    rows = np.nonzero(mask.any(axis=1))[0]  # the top view has the figure's front up: toes first
    toe, heel = (rows[0] + f * (rows[-1] - rows[0]) for f in (0.25, 0.75))
    width = lambda y: mask[int(y)].sum()  # noqa: E731
    assert width(toe) > 1.15 * width(heel), (width(toe), width(heel))


def test_pose1_three_quarter_view_shows_both_forearms():
    """The desk in front sent the fixed rule's camera behind the figure on its right, where the
    torso hides a forearm (the left one: 201 pixels against the right's 698); the chosen view shows
    both (each forearm's visible pixels)."""
    scene = scene_for(load_pose("pose1"), statics=False)
    fixed = cameras.fit(scene.scene_bounds, "three-quarter", SIZE[0] / SIZE[1], direction=(-0.78, -0.62, 0.42), points=scene.frame_points)
    chosen = camera_for(scene, "three-quarter", SIZE)
    seen = {cam: [_ink_of(scene, _without(scene, f), c).sum() for f in ("forearm_r", "forearm_l")] for cam, c in (("fixed", fixed), ("chosen", chosen))}
    assert min(seen["chosen"]) > 2 * min(seen["fixed"]), seen
    assert min(seen["chosen"]) > 0.6 * max(seen["chosen"]), "both shown, neither hidden"


@pytest.mark.parametrize("view", ["three-quarter", "front", "side", "back"])
def test_the_walls_edges_are_unbroken(view):
    """Each edge of the wall is drawn along its whole length where nothing stands in front of it,
    or not at all (hidden behind the wall's own faces): never in dashes or pieces."""
    scene = scene_for(load_pose("pose4"), statics=False)
    cam = camera_for(scene, view, SIZE)
    bare = dataclasses.replace(scene, prop_lines=np.zeros((0, 2, 3)))
    ink = _ink_of(scene, bare, cam)
    near = np.zeros_like(ink)  # within a pixel of the edge's ink
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near |= np.roll(ink, (dy, dx), axis=(0, 1))
    clear = binary_erosion(~figure_mask(scene_pixels(bare, view)), iterations=3)  # not behind the figure
    drawn = []
    for edge in scene.prop_lines:
        x, y = np.round(_project(cam, edge[0] + np.linspace(0.05, 0.95, 200)[:, None] * (edge[1] - edge[0]))).astype(int).T
        inside = (x >= 0) & (x < SIZE[0]) & (y >= 0) & (y < SIZE[1])
        x, y = x[inside], y[inside]
        if len(x) and np.ptp(x) + np.ptp(y) > 30 and clear[y, x].sum() > 50:  # an edge long enough to judge
            drawn.append(near[y, x][clear[y, x]].mean())
    assert len(drawn) >= 4
    broken = [round(float(c), 2) for c in drawn if 0.3 < c < 0.97]
    assert not broken, broken


@pytest.mark.parametrize("name", scenario_names())
def test_the_figure_fills_the_frame(name):
    """The default view: the figure's pixels span at least 60 % of the picture's height."""
    img = picture(load_pose(name), size=SIZE, legend=False)
    x0, y0, x1, y1 = bbox(figure_mask(img))
    assert (y1 - y0 + 1) / SIZE[1] >= 0.6, (y1 - y0 + 1) / SIZE[1]
