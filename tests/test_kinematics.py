"""Forward kinematics of the body model, batched, against a scalar reference."""

import numpy as np

from dessin.model.body import default_model
from dessin.model.kinematics import forward, subtree_mask, whole_body_com
from dessin.model.pose import Pose
from independent import scalar_fk

M = default_model()


def test_model_has_the_papers_bodies_and_masses():
    assert M.n_bodies == 19 and M.n_joints == 18
    assert abs(M.total_mass - 52.7) < 1e-9
    assert M.mass[M.body_index("head")] == 3.0 and M.mass[M.body_index("thigh_r")] == 6.0
    assert M.joint_weight[M.joint_index("abdomen")] == 0.1


def test_batched_fk_matches_scalar_reference():
    rng = np.random.default_rng(1)
    b = 16
    rp = rng.normal(size=(b, 3))
    rr = rng.uniform(-1, 1, size=(b, 3))
    q = rng.uniform(-1.2, 1.2, size=(b, 18, 3))
    fr = forward(M, rp, rr, q)
    for k in range(b):
        rot, org = scalar_fk(rp[k], rr[k], q[k])
        np.testing.assert_allclose(fr.rotation[k], np.array([r.as_matrix() for r in rot]), atol=1e-12)
        np.testing.assert_allclose(fr.origin[k], org, atol=1e-12)


def test_zero_pose_stands_on_the_floor_and_is_symmetric():
    z = Pose.zero()
    fr = forward(M, z.root_position, z.root_rotation, z.joints)
    soles = fr.point(M.body_index("foot_l"), np.array(list(M.points["foot_l"].values())))
    np.testing.assert_allclose(soles[0, :, 2], 0.0, atol=1e-12)
    com = whole_body_com(M, fr)[0]
    assert abs(com[1]) < 1e-12
    assert 0.5 * 1.6 < com[2] < 0.6 * 1.6  # about 0.55 H (docs/REFERENCE.md)
    head_top = fr.point(M.body_index("head"), M.points["head"]["top"])[0]
    assert abs(head_top[2] - 1.605) < 1e-9


def test_knee_flexion_is_positive_y_and_moves_the_foot_back():
    z = Pose.zero()
    q = z.joints.copy()
    q[M.joint_index("knee_l"), 2] = np.deg2rad(90)
    fr = forward(M, z.root_position, z.root_rotation, q)
    ankle = fr.origin[0, M.body_index("foot_l")]
    knee = fr.origin[0, M.body_index("shank_l")]
    assert ankle[0] < knee[0] - 0.3  # the shank points backwards


def test_subtree_mask():
    mask = subtree_mask(M)
    hip = M.joint_index("hip_l")
    inside = {M.body_names[i] for i in np.flatnonzero(mask[hip])}
    assert inside == {"thigh_l", "shank_l", "foot_l"}
    assert mask[M.joint_index("abdomen")].sum() == 19 - 7  # all but pelvis and the legs
