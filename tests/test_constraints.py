"""Constraints compilation: which points touch, planes, loads, targets."""

import numpy as np

from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.optimize.objective import Problem
from dessin.model.pose import Contact, Load, Pose, Target
from dessin.physics.constraints import compile_constraints

M = default_model()


def test_feet_touch_with_all_sole_points_and_the_plane_is_the_floor():
    p = Pose.zero()
    p.contacts = [Contact("foot_l", np.array([0.0, 0.0, 1.0]))]
    sc = compile_constraints(p, M)
    assert sc.point_name == tuple(M.points["foot_l"])
    np.testing.assert_allclose(sc.contact_offset, 0.0, atol=1e-12)
    np.testing.assert_allclose(sc.point_offset, 0.0, atol=1e-12)


def test_only_points_near_the_surface_touch():
    """A foot on its toes (plantarflexed 30 degrees): the heel points are off the floor."""
    p = Pose.zero()
    p.joints[M.joint_index("ankle_l"), 2] = np.deg2rad(30)
    p.contacts = [Contact("foot_l", np.array([0.0, 0.0, 1.0]))]
    sc = compile_constraints(p, M)
    assert "toe" in sc.point_name and "heel_medial" not in sc.point_name
    fr = forward(M, p.root_position, p.root_rotation, p.joints)
    lowest = fr.point(M.body_index("foot_l"), np.array(list(M.points["foot_l"].values())))[0, :, 2].min()
    assert sc.contact_offset[0] == lowest


def test_a_body_without_points_uses_its_com_and_a_load_without_grasp_hangs_at_the_com():
    p = Pose.zero()
    p.contacts = [Contact("upper_arm_l", np.array([0.0, -1.0, 0.0]))]
    p.loads = [Load("thigh_r", 2.0), Load("hand_l", 1.0)]
    sc = compile_constraints(p, M)
    assert sc.point_name == ("com",)
    np.testing.assert_allclose(sc.point_local[0], M.com[M.body_index("upper_arm_l")])
    np.testing.assert_allclose(sc.load_local[0], M.com[M.body_index("thigh_r")])
    np.testing.assert_allclose(sc.load_local[1], M.points["hand_l"]["grasp"])
    hand = Pose.zero()
    hand.contacts = [Contact("hand_l", np.array([0.0, -1.0, 0.0]))]
    assert "grasp" not in compile_constraints(hand, M).point_name


def test_tilted_hand_on_a_desk_has_no_displacement_at_the_input():
    p = Pose.zero()
    p.joints[M.joint_index("shoulder_l"), 2] = np.deg2rad(-80)  # arm forward
    p.joints[M.joint_index("wrist_l"), 1] = np.deg2rad(-70)  # hand bent, palm and fingers at different heights
    p.contacts = [Contact("foot_l", np.array([0.0, 0.0, 1.0])), Contact("hand_l", np.array([0.0, 0.0, 1.0]))]
    problem = Problem(p, contact_model="paper")
    assert problem.constraints.n_points >= 6
    ev = problem.evaluate(*problem.x0)
    assert ev.D[0] == 0.0 and np.all(ev.contact_drift[0] == 0.0)


def test_targets_hold_the_input_com():
    p = Pose.zero()
    p.targets = [Target("hand_r", np.array([1.0, 0.0, 1.0]))]
    sc = compile_constraints(p, M)
    fr = forward(M, p.root_position, p.root_rotation, p.joints)
    np.testing.assert_allclose(sc.target_position[0], fr.com[0, M.body_index("hand_r")])
