"""What the view draws: support polygon, centre of mass, effort colours, PNG files."""

from __future__ import annotations

import numpy as np

from dessin.view import png
from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.optimize.objective import pose_statics
from dessin.view.drawables import build_drawing, convex_hull_2d, inside_polygon
from dessin.model.strength import effort_color, effort_ratio, joint_strengths

from .conftest import standing

MODEL = default_model()


def test_convex_hull_and_inside():
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.2, 0.8]])
    hull = convex_hull_2d(pts)
    assert sorted(hull.tolist()) == [0, 1, 2, 3]
    poly = pts[hull]
    assert inside_polygon(np.array([0.5, 0.5]), poly)
    assert not inside_polygon(np.array([1.5, 0.5]), poly)


def test_standing_has_its_centre_of_mass_over_the_feet():
    scene = build_drawing(standing())
    assert len(scene.support) >= 4
    assert scene.com_inside is True
    assert abs(scene.floor_z) < 1e-9
    # Lifting the left leg sideways leaves the right foot alone on the floor, and the
    # centre of mass (on the midline) outside its polygon.
    pose = standing(hip_l=(0, 40, 0))
    pose.contacts = [c for c in pose.contacts if c.body == "foot_r"]
    one_leg = build_drawing(pose)
    assert one_leg.support[:, 1].max() < -0.03
    assert one_leg.com_inside is False


def test_statics_give_arrows_that_carry_the_weight():
    pose = standing()
    st = pose_statics(pose)
    assert st is not None
    weight = MODEL.total_mass * 9.81
    assert np.isclose(st.forces[:, 2].sum(), weight, rtol=1e-3)
    with_arrows = build_drawing(pose, statics=st)
    without = build_drawing(pose)
    assert len(with_arrows.marks.positions) > len(without.marks.positions)  # arrows join the COM sign


def test_effort_colours_run_from_rest_to_red():
    strength = joint_strengths(MODEL)
    assert np.all(strength > 5) and strength[MODEL.joint_index("knee_l")] > strength[MODEL.joint_index("wrist_l")]
    torque = np.zeros((MODEL.n_joints, 3))
    torque[MODEL.joint_index("hip_l"), 2] = strength[MODEL.joint_index("hip_l")]
    ratio = effort_ratio(MODEL, torque)
    assert ratio[MODEL.joint_index("hip_l")] == 1.0 and ratio[0] == 0.0
    colors = effort_color(ratio)
    assert colors[MODEL.joint_index("hip_l"), 0] > 0.8 > colors[MODEL.joint_index("hip_l"), 1]
    assert np.allclose(colors[0], effort_color(0.0))


def test_png_round_trip(tmp_path):
    img = (np.random.default_rng(0).integers(0, 256, (17, 23, 3))).astype(np.uint8)
    png.write(tmp_path / "a.png", img)
    data = (tmp_path / "a.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.array_equal(png.decode(data), img)


def test_the_ghost_shows_the_parts_that_moved_and_nothing_else():
    from dessin.model.mannequin import default_mannequin

    model, man = default_model(), default_mannequin()
    pose = standing()
    moved = standing(hip_l=(0, 0, -60), knee_l=(0, 0, 80))
    ghost = build_drawing(pose, moved).ghost
    leg = np.isin(man.body, [model.body_index(b) for b in ("thigh_l", "shank_l", "foot_l")])
    assert 0.8 * leg.sum() <= len(ghost.positions) <= leg.sum()
    hip = forward(model, pose.root_position, pose.root_rotation, pose.joints).origin[0, model.body_index("thigh_l")]
    assert (ghost.positions[:, 2] < hip[2] + 0.1).all(), "only the left leg: no fringe around the rest"
    assert build_drawing(pose, pose.copy()).ghost is None, "nothing moved, no ghost"
