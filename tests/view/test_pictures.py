"""The pictures an illustrator works from: line art, the options, the sheet, the framing, the gallery."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from scipy.ndimage import binary_erosion, label

from dessin.model.pose import load_pose
from dessin.view import camera as cameras
from dessin.view import png
from dessin.view.drawables import build_drawing
from dessin.view.framing import camera_for, view_direction
from dessin.view.picture import SHEET_VIEWS, picture, scene_for, sheet

from .conftest import figure_mask

SIZE = (480, 270)


@pytest.fixture(scope="module")
def pose4_suggestion():
    from dessin.optimize.methods import optimize

    return optimize(load_pose("pose4"))


def test_outline_of_pose4_with_its_suggestion_is_black_and_grey_on_white(pose4_suggestion):
    img = picture(load_pose("pose4"), pose4_suggestion, style="outline", size=SIZE).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    assert (r == g).all() and (g == b).all(), "no coloured pixel"
    white = r >= 250
    assert white.mean() > 0.85, "white paper: no fills, no shading"
    assert (r < 60).mean() > 0.004, "black lines: the figure"
    # the ghost as dashed grey, and the wall as thin grey lines: grey ink, not black
    grey = (r > 90) & (r < 200)
    assert grey.mean() > 0.003


def test_outline_ghost_is_dashed(pose4_suggestion):
    pose = load_pose("pose4")
    both = picture(pose, pose4_suggestion, style="outline", size=SIZE, statics=False).astype(int)
    solo = picture(pose, pose4_suggestion, style="outline", size=SIZE, statics=False, ghost=False).astype(int)
    ghost = np.abs(both - solo).max(axis=2) > 20
    assert ghost.sum() > 200
    # Dashes: the ghost's ink falls apart into many short pieces (drawn through, the same
    # lines make a third as many pieces, three times as long: 16 pixels each, against 5).
    pieces = label(ghost, structure=np.ones((3, 3)))[1]
    assert ghost.sum() / pieces < 9, "short pieces: dashed, not drawn through"


def test_no_grid_no_ghost_no_statics_each_leave_out_only_their_part(pose4_suggestion):
    pose = load_pose("pose4")
    full = build_drawing(pose, pose4_suggestion)
    no_statics = build_drawing(pose, pose4_suggestion, show_statics=False)
    no_ghost = build_drawing(pose, pose4_suggestion, ghost=False)
    assert len(full.lines) > 0 and len(full.grid) > 20
    assert len(no_statics.marks.positions) == 0 and len(no_statics.overlay.positions) == 0 and len(no_statics.support) == 0
    assert len(no_statics.lines) == 0 and np.array_equal(no_statics.grid, full.grid), "the grid stays"
    assert len(no_statics.solid.positions) < len(full.solid.positions), "no contact points, no drop line"
    assert np.array_equal(no_statics.ghost.positions, full.ghost.positions)
    assert np.array_equal(no_statics.props.positions, full.props.positions), "the wall stays"
    assert no_ghost.ghost is None and np.array_equal(no_ghost.solid.positions, full.solid.positions)
    assert np.array_equal(no_ghost.scene_bounds, full.scene_bounds), "the same framing"
    # The grid is the renderer's to leave out: only floor pixels change, not the figure's.
    from dessin.view.picture import shared_renderer

    cam = camera_for(full, "three-quarter", SIZE)
    with_grid, without = (shared_renderer().image(full, cam, SIZE, grid=g) for g in (True, False))
    changed = np.abs(with_grid.astype(int) - without).max(axis=2) > 10
    assert changed.mean() > 0.02 and not (changed & binary_erosion(figure_mask(without), iterations=2)).any()


def test_render_options_on_the_command_line(tmp_path):
    from dessin.cli import main

    def render(*extra):
        out = tmp_path / "p.png"
        assert main(["render", "pose2", "-o", str(out), "--size", "320x180", "--no-legend", *extra]) == 0
        return png.decode(out.read_bytes()).astype(int)

    base = render("--style", "outline")
    gridded = render("--style", "outline", "--grid")
    assert (np.abs(gridded - base).max(axis=2) > 30).mean() > 0.02, "--grid adds the grid to line art"
    shaded = render()
    assert (np.abs(render("--no-grid") - shaded).max(axis=2) > 10).mean() > 0.02
    bare = render("--no-statics")
    cyan = lambda im: ((im[..., 2] - im[..., 0] > 60) & (im[..., 1] - im[..., 0] > 40)).sum()  # noqa: E731  the force arrows
    assert cyan(shaded) > 30 and cyan(bare) == 0
    whole = render("--sheet")
    assert whole.shape == shaded.shape and (np.abs(whole - shaded).max(axis=2) > 30).mean() > 0.1
    assert main(["render", "pose2", "--gallery", str(tmp_path)]) == 2, "the gallery makes its own file names"


def test_sheet_has_the_five_views_of_the_scene():
    pose = load_pose("pose6")
    img = sheet(pose, size=(960, 540), legend=False)
    assert img.shape == (540, 960, 3)
    w, h = 320, 270
    tiles = {"front": img[:h, :w], "side": img[:h, w : 2 * w], "back": img[:h, 2 * w :], "three-quarter": img[h:, : 2 * w], "top": img[h:, 2 * w :]}
    assert tuple(tiles) == SHEET_VIEWS
    masks = {k: figure_mask(t) for k, t in tiles.items()}
    for k, m in masks.items():
        assert m.mean() > 0.01, f"the figure is in the {k} tile"
    scene = scene_for(pose)
    for k in ("front", "side", "top"):  # each tile is that view, as `render --camera` draws it
        alone = figure_mask(scene_pixels(scene, k, (w, h)))
        assert (alone ^ masks[k]).mean() < 0.01, k
    assert (masks["front"] ^ masks["side"]).mean() > 0.02


def scene_pixels(scene, view, size):
    from dessin.view.picture import shared_renderer

    return shared_renderer().image(scene, camera_for(scene, view, size), size)


def _projected(cam, points, size):
    h = np.c_[points, np.ones(len(points))] @ cam.matrix(size[0] / size[1]).T
    ndc = h[:, :2] / h[:, 3:4]
    return np.c_[(ndc[:, 0] + 1) / 2 * size[0], (1 - ndc[:, 1]) / 2 * size[1]]


@pytest.mark.parametrize("view", SHEET_VIEWS)
def test_every_view_frames_the_whole_scene_props_included(view):
    for name in ("pose1", "pose4", "pose6"):
        scene = scene_for(load_pose(name))
        px = _projected(camera_for(scene, view, SIZE), scene.props.positions, SIZE)
        assert (px >= 0).all() and (px[:, 0] <= SIZE[0]).all() and (px[:, 1] <= SIZE[1]).all(), (name, view)


def test_pose5_front_view_shows_the_lifted_foot():
    """The foot drawn or moved away: its pixels in the chosen front view, against the plain front view."""
    from dessin.model.body import default_model
    from dessin.view.picture import shared_renderer

    pose = load_pose("pose5")
    # The left thigh drawn in by 20 degrees (the suggestion on main draws it in 8, and stands over
    # the right foot): the lifted foot hangs right behind the standing leg seen from the front.
    pose.joints[default_model().joint_index("hip_l")] = np.deg2rad([0.0, -20.0, 0.0])
    scene = scene_for(pose, statics=False)
    away = copy.deepcopy(scene)
    foot = np.isin(default_mannequin_body(), [default_model().body_index("foot_l")])
    away.solid.positions[: len(foot)][foot] += [0.0, 0.0, 50.0]

    def foot_pixels(cam):
        r = shared_renderer()
        return (np.abs(r.image(scene, cam, SIZE, grid=False).astype(int) - r.image(away, cam, SIZE, grid=False)).max(axis=2) > 20).sum()

    plain = cameras.fit(scene.scene_bounds, "front", SIZE[0] / SIZE[1])
    chosen = camera_for(scene, "front", SIZE)
    assert not np.allclose(view_direction(scene, "front"), cameras.VIEWS["front"][0]), "the front view turned"
    assert foot_pixels(chosen) > 3 * max(foot_pixels(plain), 30)


def default_mannequin_body():
    from dessin.model.mannequin import default_mannequin

    return default_mannequin().body


def test_gallery_into_an_unwritable_place_is_one_clear_error(tmp_path, capsys):
    from dessin.cli import main

    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["render", "--gallery", str(blocker / "pictures")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("dessin: error:") and "pictures" in err[-1] and "Traceback" not in "".join(err)


def test_gallery_writes_before_and_after_in_both_styles(tmp_path):
    from dessin.view.gallery import gallery

    files = gallery(tmp_path / "pictures", names=["pose4"], size=(160, 90))
    assert [f.name for f in files] == ["pose4-before-shaded.png", "pose4-after-shaded.png", "pose4-before-outline.png", "pose4-after-outline.png"]
    imgs = [png.decode(f.read_bytes()) for f in files]
    assert all(i.shape == (90, 160, 3) for i in imgs)
    assert np.abs(imgs[0].astype(int) - imgs[1]).max() > 50, "after differs from before"
    assert all((i[..., 0] == i[..., 2]).all() for i in imgs[2:]), "the outline pictures are grey"
