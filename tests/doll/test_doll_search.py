"""The optimizer searches the doll's own degrees of freedom: every suggestion is a pose the doll can take."""

import numpy as np

from dessin.model import scene as doll_scene
from dessin.doll.description import load_doll
from dessin.doll.search import DollSearchSpace, suggest
from dessin.model.pose import load_pose
from dessin.doll.servo_angles import ServoMap, chain_rotation
from dessin.model.rotation import matrix_from_euler_zxy
from dessin.optimize.methods import Optimizer


def test_suggestion_is_reachable_within_limits_and_better():
    doll = load_doll()
    smap = ServoMap(doll)
    p = load_pose("pose3")
    q0 = smap.servos_from_joints(p.joints)
    captured = doll_scene.place(smap.joints_from_servos(q0), doll_scene.resolve("pose3"))
    suggestion = suggest(Optimizer(), captured, smap, q0)
    out, q = suggestion.pose, suggestion.servo_angles
    assert np.array_equal(q, out.report["servo_angles_rad"])  # the typed angles are the report's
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


def test_the_search_space_gives_the_optimizer_its_servo_chains():
    # optimize/ reads the joint parametrization through the space's protocol: one chain per
    # servo-driven joint, each rotation's angle one servo, in the doll's own order.
    doll = load_doll()
    smap = ServoMap(doll)
    p = load_pose("pose1")
    space = DollSearchSpace(p, smap, smap.servos_from_joints(p.joints))
    assert sorted(i for c in space.chains for i in c.variables) == list(range(len(doll.servos)))
    x = space.encode_pose(p)
    q = x[space.n_root:]
    _, joints = space.decode(x)
    for c in space.chains:
        assert np.allclose(chain_rotation(c.axes, q[list(c.variables)]), matrix_from_euler_zxy(joints[0, c.joint]), atol=1e-9)
