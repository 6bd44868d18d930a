"""Where two modules once had their own copy of a rule, they now agree.

- A contact on a body without contact points holds its centre of mass, in the
  objective and in the report's measures alike.
- Floor contacts are detected with one tolerance, whether the pose comes from
  the doll or from a BVH file.
- The one cross product is the textbook one.
"""

import numpy as np
import pytest

from dessin.model import scene
from dessin.formats import bvh
from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.model.pose import Contact, Pose
from dessin.model.rotation import cross
from dessin.optimize.objective import Problem
from dessin.model.floor import FLOOR_TOLERANCE_M, lowest_heights
from dessin.physics.constraints import body_points

MODEL = default_model()


def test_a_contact_on_a_body_without_points_holds_its_centre_of_mass():
    body = "upper_arm_l"
    assert not {k for k in MODEL.points.get(body, {}) if k != "grasp"}  # the case in question
    before = Pose.zero(MODEL)
    before.contacts = [Contact(body=body, normal=np.array([1.0, 0.0, 0.0]))]
    after = before.copy()
    after.joints[MODEL.joint_index("shoulder_l"), 2] = np.deg2rad(-40)  # swing the arm forward about its own origin
    i = MODEL.body_index(body)
    com = [forward(MODEL, p.root_position, p.root_rotation, p.joints).com[0, i] for p in (before, after)]
    moved = abs(float((com[1] - com[0]) @ [1.0, 0.0, 0.0]))
    assert moved > 0.05  # the origin (the shoulder) stays put; the COM does not
    drift = Problem(before, model=MODEL).evaluate(after.root_position[None], after.joints[None]).contact_drift
    assert float(drift.max()) == pytest.approx(moved, rel=1e-9)  # what every report's contact_drift_m is
    _, local = body_points(MODEL, body)
    assert np.allclose(local, MODEL.com[i][None])


def _lift_left_foot(gap_m: float) -> np.ndarray:
    """Joint angles with the left sole ``gap_m`` above the right one (knee bent, found by bisection)."""
    knee = MODEL.joint_index("knee_l")
    lo, hi = 0.0, np.deg2rad(60)
    for _ in range(60):
        mid = (lo + hi) / 2
        joints = np.zeros((MODEL.n_joints, 3))
        joints[knee, 2] = mid
        h = lowest_heights(MODEL, forward(MODEL, np.zeros(3), np.zeros(3), joints))
        lo, hi = (mid, hi) if h["foot_l"] - h["foot_r"] < gap_m else (lo, mid)
    return joints


@pytest.mark.parametrize("gap_m, touches", [(FLOOR_TOLERANCE_M - 0.004, True), (FLOOR_TOLERANCE_M + 0.004, False)])
def test_the_doll_and_a_bvh_file_find_the_same_floor_contacts(gap_m, touches):
    joints = _lift_left_foot(gap_m)
    from_doll = scene.place(joints, scene.resolve(None), MODEL)
    posed = Pose.zero(MODEL).with_angles(root_position=from_doll.root_position, joints=joints)
    from_bvh = bvh.pose_from_bvh(bvh.dumps([posed], MODEL), model=MODEL)
    doll_bodies = [c.body for c in from_doll.contacts]
    assert doll_bodies == [c.body for c in from_bvh.contacts]
    assert ("foot_l" in doll_bodies) == touches and "foot_r" in doll_bodies


def test_cross_is_the_cross_product():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(5, 4, 3)), rng.normal(size=(4, 3))
    assert np.allclose(cross(a, b), np.cross(a, b))
