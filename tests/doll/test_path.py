"""The doll's straight path checked against the body's volume (doll/path.py): a hand swept
through the thigh goes round it, the arm out to the side; a clear path goes straight, and so
does one to a goal that overlaps by itself."""

import numpy as np
import pytest

from dessin.doll.description import load_doll
from dessin.doll.path import PASS_THROUGH_M, _overlaps, growth, plan
from dessin.doll.servo_angles import ServoMap

RIGHT_ARM = {"shoulder_r": ("y", "x", "z"), "elbow_r": ("y",)}


@pytest.fixture(scope="module")
def smap():
    return ServoMap(load_doll())


def arm_pose(smap, shoulder_y_deg, shoulder_x_deg=-11.0, shoulder_z_deg=96.0, elbow_y_deg=-38.0):
    """The zero pose's servo angles with the right arm's servos set (degrees): the forearm turned
    in across the front of the right thigh, the hand beside it."""
    doll = smap.doll
    q = smap.servos_from_joints(np.zeros((doll.model.n_joints, 3)))
    wanted = {("shoulder_r", "y"): shoulder_y_deg, ("shoulder_r", "x"): shoulder_x_deg,
              ("shoulder_r", "z"): shoulder_z_deg, ("elbow_r", "y"): elbow_y_deg}
    for k, s in enumerate(doll.servos):
        if (s.joint, s.axis) in wanted:
            q[k] = np.deg2rad(wanted[s.joint, s.axis])
    return q


def test_a_hand_swept_through_the_thigh_goes_round_it_out_to_the_side(smap):
    start, goal = arm_pose(smap, 12.0), arm_pose(smap, -12.0)  # the hand in front of the thigh, then behind it
    assert growth(smap, start, goal).max() > 3 * PASS_THROUGH_M, "the straight path passes the hand through"
    route = plan(smap, start, goal)
    assert len(route.goals) == 3 and np.allclose(route.goals[-1], goal)
    assert any("hand_r" in t and "thigh_r" in t for t in route.through), route.through
    assert route.moved == ["shoulder_r"], "the arm goes round the thigh: out, across, in"
    out, across = route.goals[:2]
    for a, b in ((start, out), (out, across), (across, goal)):
        assert growth(smap, a, b).max() <= PASS_THROUGH_M, "every leg is clear"
    assert {smap.doll.servos[k].joint for k in np.flatnonzero(np.abs(out - start) > 1e-9)} == {"shoulder_r"}
    x = next(k for k, s in enumerate(smap.doll.servos) if (s.joint, s.axis) == ("shoulder_r", "x"))
    assert np.rad2deg(start[x] - out[x]) == pytest.approx(30.0), "30 degrees further out to the side"


def test_a_clear_path_goes_straight(smap):
    start, goal = arm_pose(smap, 12.0), arm_pose(smap, 40.0)  # the hand stays in front of the thigh
    route = plan(smap, start, goal)
    assert len(route.goals) == 1 and np.allclose(route.goals[0], goal) and not route.through


def test_a_goal_that_itself_overlaps_is_not_a_path_through_the_body(smap):
    """The overlap the goal has at its end is the goal's (the optimizer's to avoid), not the path's."""
    start, goal = arm_pose(smap, 12.0), arm_pose(smap, 0.0)  # the hand ends inside the thigh
    assert _overlaps(smap, goal[None]).max() > 3 * PASS_THROUGH_M, "the goal overlaps"
    assert len(plan(smap, start, goal).goals) == 1
