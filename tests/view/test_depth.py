"""Draw order and depth of the translucent layers, on real renders (EGL, llvmpipe).

Each test compares whole renders that differ in one layer, so a wrong draw
order (a plain blended draw instead of the front-most surface, the ghost over
the figure, furniture drawn before the figure without depth) changes pixels
the test looks at.
"""

from __future__ import annotations

import copy

import numpy as np
from scipy.ndimage import binary_erosion

from dessin.model.pose import load_pose
from dessin.view import camera as cameras
from dessin.model import mesh as shapes
from dessin.view.drawables import Layer, build_drawing
from dessin.model.mannequin import drawing_data

from .conftest import figure_mask, standing

SIZE = (480, 360)


def _changed(a, b, tol=3) -> np.ndarray:
    return np.abs(a.astype(int) - b).max(axis=2) > tol


def _sphere(centre, radius, rgba) -> Layer:
    m = shapes.sphere(centre, radius, around=32, along=16)
    n = m.n_vertices
    return Layer(m.positions, m.normals, np.tile(rgba, (n, 1)), np.ones(n), m.indices)


def test_a_ghost_overlapping_itself_is_one_blended_layer(renderer):
    """Two ghost spheres, the far one first in the buffer: where the near one covers it, the
    picture is the near one's single layer over the background, as if the far one were not there."""
    colors = drawing_data()["colors"]
    rgba = [*colors["ghost"], colors["ghost_alpha"]]
    near, far = _sphere([0.5, 0.6, 1.0], 0.10, rgba), _sphere([0.2, 0.65, 1.0], 0.14, rgba)
    scene = build_drawing(standing(), show_statics=False)
    cam = cameras.fit([[-0.2, -0.3, 0.0], [0.6, 0.9, 1.8]], "front", SIZE[0] / SIZE[1])

    def render(ghost):
        s = copy.copy(scene)
        s.ghost = ghost
        return renderer.image(s, cam, SIZE)

    none, only_near, only_far, both = render(None), render(near), render(far), render(Layer.join([far, near]))
    overlap = binary_erosion(_changed(only_near, none) & _changed(only_far, none), iterations=2)
    assert overlap.sum() > 500, "the spheres overlap in the picture"
    assert np.abs(both[overlap].astype(int) - only_near[overlap]).max() <= 2
    # and the far sphere still shows where the near one does not cover it
    assert (_changed(both, only_near) & ~_changed(only_near, none)).sum() > 500


def test_where_the_solid_figure_stands_the_ghost_changes_nothing(renderer):
    """The input stands 12 cm in front of its suggestion (nearer the front camera), so a ghost
    drawn with the figure's depth, or after it, would cover or tint the figure."""
    pose = standing()
    moved = standing(shoulder_l=(0, 40, 0))
    moved.root_position = moved.root_position + [-0.12, 0.0, 0.0]
    with_ghost = build_drawing(pose, moved)
    without = build_drawing(pose, moved, ghost=False)
    cam = cameras.fit(with_ghost.scene_bounds, "front", SIZE[0] / SIZE[1])
    a, b = renderer.image(with_ghost, cam, SIZE), renderer.image(without, cam, SIZE)
    solid = binary_erosion(figure_mask(b), iterations=2)
    assert solid.sum() > 3000
    assert np.abs(a[solid].astype(int) - b[solid]).max() <= 1
    assert _changed(a, b)[~figure_mask(b)].sum() > 2000, "the ghost is drawn around the figure"


def _without_props(scene):
    s = copy.copy(scene)
    s.props = Layer.empty()
    return s


def test_a_wall_in_front_tints_the_figure_and_a_wall_behind_does_not(renderer):
    """pose4's wall: seen from the front it stands between the camera and the figure (the figure
    shows through it, tinted); from the back the figure stands in front of it, untouched."""
    scene = build_drawing(load_pose("pose4"), show_statics=False)
    bare = _without_props(scene)
    for view, tinted in (("front", True), ("back", False)):
        cam = cameras.fit(scene.scene_bounds, view, SIZE[0] / SIZE[1])
        a, b = renderer.image(scene, cam, SIZE), renderer.image(bare, cam, SIZE)
        figure = binary_erosion(figure_mask(b), iterations=2)
        assert figure.sum() > 2000
        change = np.abs(a[figure].astype(int) - b[figure]).max(axis=1)
        if tinted:
            assert (change > 8).mean() > 0.9, "the wall in front tints the figure"
            wall_only = ~figure_mask(b) & _changed(a, b)
            inside = a[figure].astype(int).mean(0)
            assert np.abs(inside - a[wall_only].astype(int).mean(0)).max() > 20, "the figure stays visible through the wall"
        else:
            assert change.max() <= 1, "the wall behind the figure does not cover it"


def test_pose4_three_quarter_view_shows_the_figure_and_its_hand_in_front_of_the_wall(renderer):
    """The default view of pose4 looks from behind the figure, so the wall is the backdrop: the
    figure's pixels, the hand on the wall among them, are as if there were no wall."""
    from dessin.view.framing import camera_for

    scene = build_drawing(load_pose("pose4"), show_statics=False)
    cam = camera_for(scene, "three-quarter", SIZE)
    a, b = renderer.image(scene, cam, SIZE), renderer.image(_without_props(scene), cam, SIZE)
    figure = binary_erosion(figure_mask(b), iterations=2)
    assert figure.sum() > 1000
    assert np.abs(a[figure].astype(int) - b[figure]).max() <= 1
    assert _changed(a, b).mean() > 0.1, "and the wall is drawn behind it"


def test_furniture_lines_stop_behind_the_figure(renderer):
    """Line art of pose4 from its default view (the figure in front of the wall): the wall's edges
    run behind the legs and are hidden there, not drawn across the figure."""
    from dessin.view.framing import camera_for

    scene = build_drawing(load_pose("pose4"), show_statics=False)
    bare = _without_props(scene)
    bare.prop_lines = np.zeros((0, 2, 3))
    cam = camera_for(scene, "three-quarter", SIZE)
    lines = _changed(renderer.image(scene, cam, SIZE, "outline"), renderer.image(bare, cam, SIZE, "outline"), tol=30)
    figure = binary_erosion(figure_mask(renderer.image(bare, cam, SIZE)), iterations=2)
    assert lines.sum() > 300, "the wall is drawn"
    assert (lines & figure).sum() == 0
    # ... and does pass behind it: its bottom edge, from corner to corner, crosses the figure
    edge = scene.prop_lines[np.argmax(np.ptp(scene.prop_lines[:, :, 1], axis=1) - scene.prop_lines[:, :, 2].max(axis=1))]
    ends = _projected(cam, edge)
    t = np.linspace(0.0, 1.0, 400)[:, None]
    px = np.round(ends[0] + t * (ends[1] - ends[0])).astype(int)
    inside = (px[:, 0] >= 0) & (px[:, 0] < SIZE[0]) & (px[:, 1] >= 0) & (px[:, 1] < SIZE[1])
    assert figure[px[inside, 1], px[inside, 0]].any()


def _projected(cam, points):
    h = np.c_[points, np.ones(len(points))] @ cam.matrix(SIZE[0] / SIZE[1]).T
    ndc = h[:, :2] / h[:, 3:4]
    return np.c_[(ndc[:, 0] + 1) / 2 * SIZE[0], (1 - ndc[:, 1]) / 2 * SIZE[1]]
