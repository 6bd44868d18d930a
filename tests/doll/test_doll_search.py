"""The optimizer searches the doll's own degrees of freedom: every suggestion is a pose the doll can take."""

import numpy as np

from dessin.model import scene as doll_scene
from dessin.doll.description import load_doll
from dessin.doll.search import DollSearchSpace, suggest
from dessin.model.pose import load_pose
from dessin.doll.servo_angles import ServoMap


def test_suggestion_is_reachable_within_limits_and_better():
    doll = load_doll()
    smap = ServoMap(doll)
    p = load_pose("pose3")
    q0 = smap.servos_from_joints(p.joints)
    captured = doll_scene.place(smap.joints_from_servos(q0), doll_scene.resolve("pose3"))
    out, q = suggest(captured, smap, q0)
    assert np.all(q >= doll.limits[:, 0] - 1e-12) and np.all(q <= doll.limits[:, 1] + 1e-12)
    # Exactly the doll's pose for those servo angles (no projection needed).
    assert np.allclose(smap.joints_from_servos(q, reference=out.joints), out.joints, atol=1e-9)
    for j in ("sternoclavicular_l", "wrist_r"):
        assert np.all(out.joints[doll.model.joint_index(j)] == 0)
    r = out.report
    assert r["search_space"] == "doll" and r["objective_after"] < r["objective_before"]


def test_search_space_round_trip():
    doll = load_doll()
    smap = ServoMap(doll)
    p = load_pose("pose1")
    space = DollSearchSpace(p, smap, smap.servos_from_joints(p.joints))
    x = space.encode_pose(p)
    assert space.size == 3 + len(doll.servos) and np.array_equal(space.clip(x), x)
    root, joints = space.decode(np.stack([x, x]))
    assert root.shape == (2, 3) and joints.shape == (2, 18, 3)
    assert np.allclose(joints[0], smap.project(p.joints), atol=1e-9)
