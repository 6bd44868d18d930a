"""The optimizer's decision vector: layout, bounds, masks."""

import numpy as np

from dessin.model.body import default_model
from dessin.model.pose import load_pose
from dessin.optimize.search_space import SearchSpace

MODEL = default_model()


def test_round_trip_and_layout():
    pose = load_pose("pose4")
    s = SearchSpace(pose, MODEL)
    assert s.size == 3 + int((~MODEL.locked).sum())
    x = s.encode_pose(pose)
    root, joints = s.decode(x)
    assert np.allclose(root[0], pose.root_position)
    assert np.allclose(joints[0], pose.joints)
    assert np.allclose(x[:3], pose.root_position)


def test_bounds_are_the_ranges_of_motion():
    s = SearchSpace(load_pose("pose1"), MODEL)
    rng = MODEL.joint_range.reshape(-1, 2)[s.angle_index]
    assert np.allclose(s.lower[3:], rng[:, 0]) and np.allclose(s.upper[3:], rng[:, 1])
    assert np.all(s.upper[:3] - s.lower[:3] > 0)
    far = s.upper + 1.0
    root, joints = s.decode(s.clip(far))
    lo, hi = MODEL.joint_range[..., 0], MODEL.joint_range[..., 1]
    assert np.all(joints[0] >= lo - 1e-12) and np.all(joints[0] <= hi + 1e-12)


def test_free_axes_mask_and_fixed_root():
    pose = load_pose("pose2")
    mask = np.zeros((18, 3), bool)
    mask[MODEL.joint_index("hip_l")] = True
    s = SearchSpace(pose, MODEL, free_axes=mask, free_root=False)
    assert s.size == 3
    root, joints = s.decode(np.array([0.1, 0.2, -0.3]))
    assert np.allclose(root[0], pose.root_position)
    changed = np.argwhere(~np.isclose(joints[0], pose.joints))
    assert {tuple(c) for c in changed} <= {(MODEL.joint_index("hip_l"), k) for k in range(3)}


def test_input_outside_the_range_is_clipped_into_it():
    pose = load_pose("pose2")
    j = MODEL.joint_index("knee_l")
    pose.joints[j, 2] = -0.3  # hyperextended: outside [0, 130] degrees
    s = SearchSpace(pose, MODEL)
    _, joints = s.decode(s.encode_pose(pose))
    assert joints[0, j, 2] == 0.0


def test_axes_mask_from_names():
    import pytest

    from dessin.optimize.search_space import axes_mask

    mask = axes_mask({"elbow_l": "y", "shoulder_r": "zxy"}, MODEL)
    assert mask.sum() == 4 and mask[MODEL.joint_index("elbow_l"), 2]
    with pytest.raises(ValueError, match="unknown joint"):
        axes_mask({"elbow": "y"}, MODEL)
    with pytest.raises(ValueError, match="axis"):
        axes_mask({"elbow_l": "q"}, MODEL)
