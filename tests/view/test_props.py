"""The props a pose's contacts and loads make: where they stand and what they are."""

from __future__ import annotations

import numpy as np
import pytest

from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.model.pose import load_pose
from dessin.view.drawables import contact_planes
from dessin.model.mannequin import default_mannequin
from dessin.view.props import prop_data, scene_props

MODEL = default_model()


def props_of(pose, shown=None):
    shown = shown or pose
    f = forward(MODEL, shown.root_position, shown.root_rotation, shown.joints)
    planes = [p for p in contact_planes(MODEL, pose, f) if not (p.horizontal and abs(p.point[2]) < 0.02)]
    figure, _ = default_mannequin().posed(f)
    found = scene_props(MODEL, pose, f, planes, 0.0, figure, default_mannequin().body)
    props = {p.kind: p for p in found}
    props["all"] = found
    return props, f, figure


def box_of(mesh):
    return mesh.positions.min(0), mesh.positions.max(0)


def point(f, body, name):
    return f.point(MODEL.body_index(body), np.array(MODEL.points[body][name]))[0]


def test_pose1_desk_has_its_top_under_the_hands_and_legs_to_the_floor():
    props, f, _ = props_of(load_pose("pose1"))
    assert set(props) - {"all"} == {"desk"}
    top, *legs = props["desk"].parts
    lo, hi = box_of(top)
    for hand in ("hand_l", "hand_r"):
        p = point(f, hand, "palm")
        assert lo[0] < p[0] < hi[0] and lo[1] < p[1] < hi[1], "the hand is over the desk"
        assert abs(hi[2] - p[2]) < 0.01, "and on its top"
    assert len(legs) == 4
    for leg in legs:
        llo, lhi = box_of(leg)
        assert llo[2] == pytest.approx(0.0) and lhi[2] == pytest.approx(lo[2])
    assert hi[0] - lo[0] == pytest.approx(prop_data()["desk"]["depth"], abs=0.005)
    assert lo[0] > f.origin[0, 0, 0], "the desk reaches away from the body, in front of it"


def test_pose4_wall_stands_behind_the_hand_from_the_floor_up():
    props, f, figure = props_of(load_pose("pose4"))
    assert set(props) - {"all"} == {"wall"}
    lo, hi = box_of(props["wall"].parts[0])
    palm = point(f, "hand_r", "palm")
    assert lo[0] == pytest.approx(palm[0], abs=0.01), "its face is the hand's plane"
    assert lo[2] == pytest.approx(0.0) and hi[2] > figure[:, 2].max()
    assert lo[1] < figure[:, 1].min() and hi[1] > figure[:, 1].max(), "as wide as the figure and more"
    assert (figure[:, 0] < lo[0] + 0.005).all(), "the figure stays on its side of the wall"


def test_pose6_chair_seat_under_the_thighs_front_at_the_shanks_backrest_behind():
    props, f, figure = props_of(load_pose("pose6"))
    assert set(props) - {"all"} == {"chair"}
    seat, back, *legs = props["chair"].parts
    lo, hi = box_of(seat)
    thighs = np.concatenate([[point(f, t, k) for k in MODEL.points[t]] for t in ("thigh_l", "thigh_r")])
    assert hi[2] == pytest.approx(thighs[:, 2].min(), abs=0.01)
    shank_back = min(point(f, s, k)[0] for s in ("shank_l", "shank_r") for k in MODEL.points[s])
    assert hi[0] == pytest.approx(shank_back, abs=0.005), "the seat's front is the shanks' plane"
    blo, bhi = box_of(back)
    assert bhi[0] <= lo[0] + 1e-9 and bhi[2] > hi[2] + 0.3, "a backrest at the back, standing up"
    above = figure[(figure[:, 2] > hi[2] + 0.01) & (figure[:, 2] < bhi[2])]
    assert (above[:, 0] > bhi[0]).all(), "the backrest does not go through the body"
    assert len(legs) == 4


def test_pose2_box_between_the_hands_and_bags_when_the_arms_drop():
    props, f, _ = props_of(load_pose("pose2"))
    assert set(props) - {"all"} == {"box"}
    lo, hi = box_of(props["box"].parts[0])
    grasp = [point(f, h, "grasp") for h in ("hand_l", "hand_r")]
    assert hi[1] - lo[1] == pytest.approx(abs(grasp[0][1] - grasp[1][1]), abs=1e-6), "from one hand to the other"
    mass = prop_data()["box"]["density"] * np.prod(hi - lo)
    assert mass == pytest.approx(10.0, rel=0.01), "sized by the 10 kg it weighs"
    # The same loads with the arms hanging at the sides: a box there would go through the thighs.
    dropped = load_pose("pose2")
    for arm in ("shoulder_l", "shoulder_r", "elbow_l", "elbow_r"):
        dropped.joints[MODEL.joint_index(arm)] = 0.0
    props, f, figure = props_of(load_pose("pose2"), dropped)
    bags = props["all"]
    assert [b.kind for b in bags] == ["bag", "bag"]
    body = default_mannequin().body
    legs = np.isin(body, [MODEL.body_index(n) for n in ("thigh_l", "thigh_r", "shank_l", "shank_r")])
    for bag, hand in zip(bags, ("hand_l", "hand_r")):
        lo, hi = box_of(bag.parts[0])
        g = point(f, hand, "grasp")
        assert hi[2] < g[2] and lo[0] < g[0] < hi[0], "hanging below the hand"
        inside = np.all((figure[legs] > lo) & (figure[legs] < hi), axis=1)
        assert not inside.any(), "beside the leg, not through it"


def test_the_furniture_edges_are_the_edges_of_its_pieces():
    from dessin.view.drawables import build_drawing

    scene = build_drawing(load_pose("pose1"))
    desk, _, _ = props_of(load_pose("pose1"))
    pieces = desk["desk"].parts
    assert scene.prop_lines.shape == (12 * len(pieces), 2, 3)
    corners = np.concatenate([p.positions for p in pieces])
    for end in scene.prop_lines.reshape(-1, 3):
        assert np.linalg.norm(corners - end, axis=1).min() < 1e-5, "every edge runs between corners"
    lengths = np.linalg.norm(scene.prop_lines[:, 1] - scene.prop_lines[:, 0], axis=1)
    assert len(np.unique(np.round(scene.prop_lines.reshape(-1, 6), 6), axis=0)) == len(lengths), "each edge once"
