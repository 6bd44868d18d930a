"""Headless renders (real OpenGL through EGL, Mesa llvmpipe): the figure is where the camera puts it."""

from __future__ import annotations

import numpy as np
import pytest

from dessin.model.pose import load_pose
from dessin.view import png
from dessin.view.picture import camera_for, scene_for
from dessin.view.picture import picture as _picture

from .conftest import bbox, figure_mask, standing

SIZE = (480, 360)


def picture(*args, **kw):
    """Pictures without the effort legend (its warm colours would join the figure's mask)."""
    return _picture(*args, legend=kw.pop("legend", False), **kw)


def project(cam, points, size):
    """Pixel coordinates (x right, y down) of world points through ``cam``."""
    m = cam.matrix(size[0] / size[1])
    h = np.c_[points, np.ones(len(points))] @ m.T
    ndc = h[:, :2] / h[:, 3:4]
    return np.c_[(ndc[:, 0] + 1) / 2 * size[0], (1 - ndc[:, 1]) / 2 * size[1]]


def test_front_view_puts_the_figure_where_the_camera_projects_it():
    pose = standing()
    img = picture(pose, camera="front", size=SIZE)
    mask = figure_mask(img)
    assert mask.mean() > 0.02, "the figure is missing"
    x0, y0, x1, y1 = bbox(mask)
    # Centred left-right, and head (top row) well above the feet (bottom row).
    assert abs((x0 + x1) / 2 - SIZE[0] / 2) < 0.06 * SIZE[0]
    assert y1 - y0 > 0.6 * SIZE[1]
    # The top of the head and the soles land on the rows the camera projects them to.
    scene = scene_for(pose)
    cam = camera_for(scene, "front", SIZE)
    hx, hy = project(cam, np.array([[0.0, 0.0, scene.bounds[1, 2]]]), SIZE)[0]
    fy = project(cam, scene.figure_points, SIZE)[:, 1].max()  # the lowest the figure reaches: the toe boxes' front, nearest the camera
    assert abs(y0 - hy) < 0.03 * SIZE[1]
    assert abs(y1 - fy) < 0.02 * SIZE[1]
    # The head is the figure's top: the topmost figure pixels sit on the centre line.
    top_xs = np.nonzero(mask[y0 + 3])[0]
    assert abs(top_xs.mean() - hx) < 0.03 * SIZE[0]


def test_side_view_shows_the_figure_facing_right():
    """Side view: the camera on the figure's right, the figure's front (+X) to the picture's right."""
    pose = standing(shoulder_r=(0, 0, -90), shoulder_l=(0, 0, -90))  # both arms straight forward
    mask = figure_mask(picture(pose, camera="side", size=SIZE))
    x0, y0, x1, y1 = bbox(mask)
    legs = np.nonzero(mask[int(y0 + 0.55 * (y1 - y0)) :])[1]  # the lower half: legs and feet
    upper = np.nonzero(mask[: int(y0 + 0.4 * (y1 - y0))])[1]  # head, chest and the arms
    body_x = np.median(legs)
    assert upper.max() > body_x + 0.15 * SIZE[0], "the arms should reach to the right of the body"
    assert upper.min() > body_x - 0.12 * SIZE[0], "nothing reaches far to the left (the back)"


def test_the_silhouette_changes_with_the_pose():
    a = figure_mask(picture(standing(), camera="front", size=SIZE))
    raised = standing(shoulder_l=(0, 170, 0), shoulder_r=(0, -170, 0))
    b = figure_mask(picture(raised, camera="front", size=SIZE))
    changed = (a ^ b).mean() / max(a.mean(), b.mean())
    assert changed > 0.1
    # Standing, the top of the picture is the head (centre); arms raised, it is two hands (sides).
    for mask, hands in ((a, False), (b, True)):
        x0, y0, x1, y1 = bbox(mask)
        xs = np.nonzero(mask[y0 + 4])[0] - SIZE[0] / 2
        off_centre = np.abs(xs).min() > 0.04 * SIZE[0]
        assert off_centre == hands
        if hands:
            assert (xs < 0).any() and (xs > 0).any()


def test_ghost_and_suggestion_are_both_drawn():
    pose = standing()
    moved = standing(hip_l=(0, 0, -60), knee_l=(0, 0, 80))
    solo = picture(pose, moved, camera="three-quarter", size=SIZE, ghost=False)
    both = picture(pose, moved, camera="three-quarter", size=SIZE)
    # Same camera (the ghost lies inside the suggestion's frame here); the ghost's straight
    # left leg adds translucent blue pixels below the raised knee, the solid figure is unchanged.
    assert (figure_mask(solo) ^ figure_mask(both)).mean() < 0.01
    diff = np.abs(both.astype(int) - solo).sum(axis=2) > 30
    bluer = (both[..., 2].astype(int) - both[..., 0]) > (solo[..., 2].astype(int) - solo[..., 0]) + 10
    assert (diff & bluer).mean() > 0.003


def test_outline_style_draws_dark_edges_on_white():
    img = picture(standing(shoulder_l=(0, 60, 0)), camera="three-quarter", size=SIZE, style="outline")
    gray = img.astype(int).sum(axis=2) / 3
    dark = gray < 90
    white = gray > 245
    assert white.mean() > 0.6, "the outline style is mostly white paper"
    assert 0.003 < dark.mean() < 0.1, "edges: present, and thin"
    # Edges enclose the figure: dark pixels spread over most of the figure's height.
    ys = np.nonzero(dark.any(axis=1))[0]
    assert ys.max() - ys.min() > 0.5 * SIZE[1]


def saturated(img) -> np.ndarray:
    c = img.astype(int)
    return c.max(axis=2) - c.min(axis=2) > 30


def test_outline_style_is_monochrome_with_its_force_arrows_and_support_polygon():
    pose = standing()  # on both feet: force arrows, support polygon, centre-of-mass mark
    assert saturated(picture(pose, camera="three-quarter", size=SIZE)).mean() > 0.01, "the overlays are there"
    img = picture(pose, camera="three-quarter", size=SIZE, style="outline")
    assert saturated(img).mean() < 0.0003  # (before: 0.003, the cyan arrows and green polygon)
    assert (img.astype(int).sum(axis=2) < 600).mean() > 0.01, "the overlays are drawn (grey), not dropped"


@pytest.mark.parametrize("camera", ["front", "side", "back", "three-quarter", "top"])
def test_every_named_camera_frames_the_figure(camera):
    mask = figure_mask(picture(standing(), camera=camera, size=(240, 180)))
    assert mask.mean() > 0.005
    x0, y0, x1, y1 = bbox(mask)
    assert x0 > 0 and y0 > 0 and x1 < 239 and y1 < 179, "the figure fits inside the frame"


def test_render_command_writes_a_png(tmp_path):
    from dessin.cli import main

    pose = tmp_path / "p.json"
    standing(elbow_l=(0, 0, -90)).save(pose)
    out = tmp_path / "p.png"
    assert main(["render", str(pose), "-o", str(out), "--size", "320x200", "--camera", "front", "--style", "outline"]) == 0
    img = png.decode(out.read_bytes())
    assert img.shape == (200, 320, 3)
    # The file is the picture of that pose with the options given (camera, style, size, legend):
    # the same pixels as rendering it directly, and not the picture of the default options.
    want = _picture(load_pose(pose), camera="front", size=(320, 200), style="outline")
    assert np.abs(img.astype(int) - want.astype(int)).max() <= 2
    other = _picture(load_pose(pose), camera="three-quarter", size=(320, 200), style="outline")
    assert np.abs(img.astype(int) - other.astype(int)).mean() > 1
    ink = img.sum(axis=2) < 270
    x0, y0, x1, y1 = bbox(ink)
    assert ink.mean() > 0.005 and y1 - y0 > 0.5 * 200  # a whole figure of lines, not a stray dark pixel


def test_render_command_rejects_a_bad_size(tmp_path, capsys):
    from dessin.cli import main

    assert main(["render", "pose1", "-o", str(tmp_path / "x.png"), "--size", "big"]) == 2
    assert "--size" in capsys.readouterr().err


def test_effort_legend_appears_with_statics_only():
    pose = standing()
    with_statics = picture(pose, legend=True, camera="front", size=SIZE)
    bare = pose.copy()
    bare.contacts = []
    without = picture(bare, legend=True, camera="front", size=SIZE)
    corner = lambda im: im[int(SIZE[1] * 0.8) :, : int(SIZE[0] * 0.3)].astype(int)  # noqa: E731
    red = lambda im: ((im[..., 0] > 180) & (im[..., 1] < 90)).sum()  # noqa: E731  the ramp's red end
    assert red(corner(with_statics)) > 10
    assert red(corner(without)) == 0


def test_render_to_an_unwritable_place_is_one_clear_error(tmp_path, capsys):
    from dessin.cli import main

    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["render", "pose1", "-o", str(blocker / "out.png"), "--size", "64x48"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("dessin: error:") and "out.png" in err[-1]
