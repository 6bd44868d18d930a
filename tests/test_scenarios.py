"""The shipped scenarios: the six of the paper's Figure 4 load cleanly and their contacts touch; pose2b carries pose2's box."""

import warnings

import numpy as np
import pytest

from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.model.pose import load_pose, scenario_names

MODEL = default_model()
NAMES = [f"pose{i}" for i in range(1, 7)]


def _frames(pose):
    return forward(MODEL, pose.root_position, pose.root_rotation, pose.joints)


def _points(frames, body, names=None):
    pts = MODEL.points[body]
    names = names or [k for k in pts if k != "grasp"]
    return frames.point(MODEL.body_index(body), np.array([pts[k] for k in names]))[0]


def test_all_six_are_shipped():
    assert set(NAMES) <= set(scenario_names())


@pytest.mark.parametrize("name", NAMES)
def test_loads_within_the_range_of_motion(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RangeWarning would fail here
        pose = load_pose(name)
    assert pose.contacts, "every scenario has contacts"
    assert np.allclose(pose.joints[MODEL.locked], 0.0)


@pytest.mark.parametrize("name", NAMES)
def test_feet_on_the_floor_are_flat_on_z0(name):
    pose = load_pose(name)
    f = _frames(pose)
    feet = [c.body for c in pose.contacts if c.body.startswith("foot")]
    assert feet
    for foot in feet:
        assert np.allclose(_points(f, foot)[:, 2], 0.0, atol=1e-3), foot
    # no part of the body goes below the floor
    for body in MODEL.points:
        assert _points(f, body).min(axis=0)[2] > -1e-3, body


def test_figure4_constraints_and_weights():
    c = {n: {(x.body, tuple(x.normal.round(3)), x.weight) for x in load_pose(n).contacts} for n in NAMES}
    up = (0.0, 0.0, 1.0)
    assert c["pose1"] == {("hand_l", up, 10000), ("hand_r", up, 10000), ("foot_l", up, 1000), ("foot_r", up, 1000)}
    assert c["pose2"] == {("foot_l", up, 1000), ("foot_r", up, 1000)}
    assert sum(ld.mass for ld in load_pose("pose2").loads) == pytest.approx(10.0)
    t3 = load_pose("pose3").targets
    assert [(t.body, list(t.axes), t.weight) for t in t3] == [("hand_r", [0, 0, 1], 1000)]
    assert ("hand_r", (-1.0, 0.0, 0.0), 1000) in c["pose4"]
    assert c["pose5"] == {("foot_r", up, 1000)}
    t5 = load_pose("pose5").targets
    assert [(t.body, list(t.axes)) for t in t5] == [("foot_l", [1, 1, 1])]
    bodies6 = {b for b, _, _ in c["pose6"]}
    assert bodies6 == {"foot_r", "thigh_l", "thigh_r", "shank_l", "shank_r"}


def test_palms_lie_flat_on_the_desk_and_the_wall():
    f1 = _frames(load_pose("pose1"))
    z = np.concatenate([_points(f1, h, ["palm", "heel_of_hand"])[:, 2] for h in ("hand_l", "hand_r")])
    assert np.ptp(z) < 0.01 and 0.6 < z.mean() < 0.8  # one desk, at desk height; the heels of the hands bear
    f4 = _frames(load_pose("pose4"))
    x = _points(f4, "hand_r", ["palm", "heel_of_hand"])[:, 0]
    assert np.ptp(x) < 1e-3 and x.mean() > 0.3  # a wall in front of the body


def test_pose4_stance_is_wide_and_pose5_left_foot_is_lifted():
    f4 = _frames(load_pose("pose4"))
    width = np.linalg.norm(f4.origin[0, MODEL.body_index("foot_l")] - f4.origin[0, MODEL.body_index("foot_r")])
    assert width > 0.5
    f5 = _frames(load_pose("pose5"))
    assert _points(f5, "foot_l")[:, 2].min() > 0.05


def test_pose6_sits_on_the_thighs():
    f6 = _frames(load_pose("pose6"))
    seat = np.concatenate([_points(f6, t, ["back_upper", "back_lower"])[:, 2] for t in ("thigh_l", "thigh_r")])
    assert np.ptp(seat) < 0.02 and 0.35 < seat.mean() < 0.5


def test_pose2b_keeps_the_box_carried_in_front():
    """pose2b is pose2 with both hands held: its suggestion keeps the box out in front of the
    body (the paper's pose2 lets the arms drop), and the picture draws it as one box."""
    from dessin.optimize.methods import optimize
    from dessin.view.drawables import build_drawing
    from dessin.view.props import prop_data

    before = load_pose("pose2b")
    assert before.loads == load_pose("pose2").loads and not load_pose("pose2").targets
    assert {t.body for t in before.targets} == {"hand_l", "hand_r"}
    after = optimize(before)
    f, f0 = _frames(after), _frames(before)
    pelvis = f.origin[0, MODEL.body_index("pelvis")]
    for hand in ("hand_l", "hand_r"):
        grasp = _points(f, hand, ["grasp"])[0]
        assert np.linalg.norm(grasp - _points(f0, hand, ["grasp"])[0]) < 0.02, "the hands hold the box where it was"
        assert grasp[0] - pelvis[0] > 0.2, "out in front of the body"
        assert grasp[2] > pelvis[2] + 0.2, "at chest height, not dropped"
    colors = build_drawing(before, after).solid.colors[:, :3]
    assert np.isclose(colors, prop_data()["box"]["rgb"]).all(axis=1).sum() == 24, "one box (24 vertices), not two bags"
