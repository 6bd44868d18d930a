"""Posing in the real window under Xvfb, by synthetic input through GLFW's own callbacks
(posing_script.py); and picking against the drawn mannequin."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.model.pose import load_pose
from dessin.view import camera as cameras
from dessin.view import png
from dessin.model.mannequin import default_mannequin
from dessin.view.picking import cursor_ray, pick, project

from .conftest import standing

XVFB = shutil.which("xvfb-run")
HERE = Path(__file__).parent
MODEL = default_model()


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    if XVFB is None:
        pytest.skip("xvfb-run is not installed (scripts/setup-system installs it)")
    out = tmp_path_factory.mktemp("posing")
    r = subprocess.run(
        [XVFB, "-a", "-s", "-screen 0 1280x800x24", sys.executable, HERE / "posing_script.py", out],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1]), out


def test_dragging_the_hand_moves_it_onto_the_cursor_ray_and_undo_restores_the_pose_exactly(session):
    r, _ = session
    assert r["selected_by_click"] == "hand_l"
    assert r["ray_before_m"] > 0.1, "the drag ended well away from where the hand was"
    assert r["ray_after_m"] < 1e-3, "the hand followed the cursor's ray"
    path = r["hand_path_m"]
    assert len(path) == 4 and 0 < path[0] < path[1] < path[2] < path[3], "frame by frame, while the button was down"
    assert r["feet_moved_m"] == 0.0, "nothing pinned: the chain to the pelvis moved, the legs did not"
    assert r["undo_exact"] and r["undo_is_source"]
    assert r["redo_exact"]


def test_pins_hold_the_feet_while_the_pelvis_follows_the_hand(session):
    r, _ = session
    assert r["pins_after_two"] == ["foot_l", "foot_r"]
    assert r["pins_after_unpin"] == ["foot_l"]
    assert r["pinned_ray_before_m"] > 0.1 and r["pinned_ray_after_m"] < 1e-3
    assert r["pinned_feet_shift_m"] < 1e-6 and r["pinned_feet_turn_deg"] < 1e-3
    assert r["pelvis_moved_m"] > 0.01


def test_ctrl_drag_turns_the_joint_and_m_mirrors(session):
    r, _ = session
    assert r["elbow_turn_deg"] == pytest.approx(30 * 0.5, abs=1e-9), "30 pixels sideways at half a degree each"
    assert r["elbow_locked_x"] == 0.0, "a hinge's locked axis stays"
    (z1, x1, y1), (z2, x2, y2) = r["hip_turns_deg"]
    assert x1 == pytest.approx(-10, abs=1e-9) and z1 == y1 == 0, "20 pixels up: about X"
    assert z2 == pytest.approx(10, abs=1e-9) and x2 == y2 == 0, "Ctrl+Shift, 20 pixels sideways: about Z"
    assert r["selected_before_mirror"] == "forearm_l"
    assert r["mirror_exact"] and r["mirror_kept_left"]
    assert np.abs(r["mirrored_shoulder_r_deg"]).max() > 5, "the dragged left arm, mirrored onto the right"


def test_save_send_and_the_suggestion_start_from_the_edited_pose(session):
    r, out = session
    saved = load_pose(out / "edited.json")
    position, rotation, joints = (np.array(a) for a in r["saved"])
    np.testing.assert_allclose(saved.joints, joints, atol=1e-11)
    np.testing.assert_allclose(saved.root_position, position, atol=1e-10)
    assert not list(out.glob(".edited.json.*")), "written through a temporary file and a rename"
    assert r["sent_is_edited"], "D sent the edited pose itself"
    assert r["sent_after_s"] == 1, "S had no suggestion of the edited pose to send"
    assert r["suggested_from_edited"]
    assert r["selected_after_empty_click"] is None
    for words in ("K pin", "M mirror", "Ctrl+Z", "Ctrl+S save", "D send pose"):
        assert words in r["title"]


def test_the_selected_body_is_highlighted_in_the_window(session):
    _, out = session
    plain = png.decode((out / "plain.png").read_bytes()).astype(int)
    selected = png.decode((out / "selected.png").read_bytes()).astype(int)
    # the highlight, lit: saturated orange (the wood is pale, the joint balls and the ghost blue-grey)
    orange = lambda img: (img[..., 0] - img[..., 2] > 120) & (img[..., 0] > 180)  # noqa: E731
    assert orange(plain).sum() < 10
    assert orange(selected).sum() > 150, "the hand is drawn in the highlight colour"


def test_a_ray_through_a_bodys_projection_picks_it():
    pose = standing(shoulder_l=(0, 30, -20))
    frames = forward(MODEL, pose.root_position, pose.root_rotation, pose.joints)
    cam = cameras.fit(np.array([[-0.3, -0.4, 0.0], [0.3, 0.4, 1.7]]), "front", 4 / 3)
    man = default_mannequin("live")
    size = (640, 480)
    for body in ("head", "hand_l", "thorax", "foot_r"):
        x, y = project(cam, size, frames.com[0, MODEL.body_index(body)])
        origin, direction = cursor_ray(cam, size, x, y)
        assert pick(man, frames, origin, direction) == MODEL.body_index(body)
    origin, direction = cursor_ray(cam, size, 2, 2)
    assert pick(man, frames, origin, direction) is None


def test_the_edited_pose_goes_to_a_connected_doll(tmp_path):
    """The simulated doll over its pty: drag its hand in the window, D, and the doll arrives there;
    joints without servos (sternoclavicular, wrist) are left out of the IK."""
    if XVFB is None:
        pytest.skip("xvfb-run is not installed (scripts/setup-system installs it)")
    r = subprocess.run(
        [XVFB, "-a", "-s", "-screen 0 1280x800x24", sys.executable, HERE / "posing_script.py", tmp_path, "doll"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["ray_after_m"] < 1e-3 and out["edited_moved_deg"] > 10
    assert out["servoless_unchanged"]
    assert out["doll_error"] is None
    assert out["doll_vs_edited_deg"] < 2.0, "the doll holds the edited pose (its 2-degree arrival check)"


def test_the_highlight_follows_the_figure_that_shows_the_edited_pose():
    """The solid figure while editing; the ghost (however much of it is drawn) once a suggestion shows."""
    from dessin.view.drawables import Layer, build_drawing
    from dessin.view.posing import PINNED_RGB, SELECTED_RGB, Posing

    man = default_mannequin("live")
    edited, suggestion = standing(elbow_l=(0, 0, -60)), standing()
    posing = Posing("unused.json", man)
    posing.selected = MODEL.body_index("forearm_l")
    posing._set(edited, pins=["foot_r"])
    forearm_part = man.part[(man.body == posing.selected) & (man.kind == 0)][0]

    scene = build_drawing(edited, mannequin=man)
    posing.decorate(scene, suggestion_shown=False)
    of = man.body
    colors = scene.solid.colors[: len(of)]
    assert np.all(colors[(of == posing.selected) & (man.kind == 0), :3] == SELECTED_RGB)
    assert np.all(colors[(of == MODEL.body_index("foot_r")) & (man.kind == 0), :3] == PINNED_RGB)
    assert not np.any(np.all(colors[of == MODEL.body_index("head"), :3] == SELECTED_RGB, axis=1))
    assert not np.any(np.all(colors[(of == posing.selected) & (man.kind == 1), :3] == SELECTED_RGB, axis=1)), "joint balls keep their colour"

    scene = build_drawing(edited, suggestion, mannequin=man)
    g = scene.ghost
    keep = np.flatnonzero(g.ids - 1 >= forearm_part - 2)  # a ghost that draws only some parts
    scene.ghost = Layer(g.positions[keep], g.normals[keep], g.colors[keep], g.ids[keep], np.zeros((0, 3), dtype=np.int64))
    posing.decorate(scene, suggestion_shown=True)
    sel = scene.ghost.ids - 1 == forearm_part
    assert sel.any() and np.all(scene.ghost.colors[sel, :3] == SELECTED_RGB) and np.all(scene.ghost.colors[sel, 3] == 0.75)
    assert not np.any(np.all(scene.ghost.colors[~sel, :3] == SELECTED_RGB, axis=1))
