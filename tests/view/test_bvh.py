"""BVH export and import: the pinned layout, and angles back within 1e-6 rad."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dessin.formats import bvh, skeleton
from dessin.model.body import default_model
from dessin.errors import UserError
from dessin.model.pose import Pose

from .conftest import standing

MODEL = default_model()


def random_pose(rng, near_lock: bool = False) -> Pose:
    p = Pose.zero(MODEL)
    p.root_position = rng.uniform(-1, 1, 3) + [0, 0, 0.9]
    p.root_rotation = rng.uniform(-np.pi, np.pi, 3) * [1, 0.5, 1]
    p.joints = rng.uniform(-np.pi, np.pi, (MODEL.n_joints, 3))
    p.joints[:, 1] = rng.uniform(-np.pi / 2, np.pi / 2, MODEL.n_joints)  # the principal x range
    if near_lock:  # x within 1e-7 rad of +-90 degrees, and exactly on it
        sign = rng.choice([-1.0, 1.0], MODEL.n_joints)
        p.joints[:, 1] = sign * (np.pi / 2 - rng.choice([0.0, 1e-9, 1e-7, 1e-4], MODEL.n_joints))
        p.root_rotation[1] = np.pi / 2
    return p


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("near_lock", [False, True])
def test_export_then_import_gives_the_same_angles(seed, near_lock):
    rng = np.random.default_rng(seed)
    pose = random_pose(rng, near_lock)
    back = bvh.pose_from_bvh(bvh.dumps([pose]))
    assert np.max(np.abs(back.joints - pose.joints)) < 1e-6
    assert np.max(np.abs(back.root_rotation - pose.root_rotation)) < 1e-6
    assert np.max(np.abs(back.root_position - pose.root_position)) < 1e-6


def test_the_hierarchy_is_the_pinned_one():
    text = bvh.hierarchy(MODEL)
    nodes, channels, _ = skeleton.parse(text + "\nMOTION\nFrames: 0\nFrame Time: 0.1\n")
    assert [n for n, _, _ in nodes][0] == "pelvis"
    assert sorted(n for n, _, _ in nodes) == sorted(MODEL.body_names)
    for name, offset, chans in nodes:
        if name == "pelvis":
            assert chans == ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"]
        else:
            assert chans == ["Zrotation", "Xrotation", "Yrotation"]
            assert np.allclose(offset, MODEL.offset[MODEL.body_index(name)])
    assert "ROOT pelvis" in text and text.count("End Site") == 5  # head, two hands, two feet


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZYX"])
def test_other_channel_orders_are_converted_to_zxy(order):
    """A node written with other channels imports as the same rotation, in ZXY angles. BVH reads its
    channels as rotations about the moving axes, so the expected rotation is scipy's intrinsic
    (upper-case) Euler sequence: an independent reading of the convention."""
    pose = standing(elbow_l=(30, 0, -60))
    text = bvh.dumps([pose])
    angles_deg = [25.0, -40.0, 60.0]
    r = Rotation.from_euler(order, angles_deg, degrees=True).as_matrix()
    lines = text.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.strip() == "JOINT upper_arm_l")
    lines[i + 3] = lines[i + 3].replace("Zrotation Xrotation Yrotation", " ".join(f"{a}rotation" for a in order))
    order_of_nodes = bvh._depth_first(MODEL)
    col = 6 + 3 * (order_of_nodes.index(MODEL.body_index("upper_arm_l")) - 1)
    values = lines[-1].split()
    values[col : col + 3] = [repr(v) for v in angles_deg]
    lines[-1] = " ".join(values)
    back = bvh.pose_from_bvh("\n".join(lines))
    zxy = back.joint(MODEL, "shoulder_l")
    assert np.allclose(Rotation.from_euler("ZXY", zxy).as_matrix(), r, atol=1e-9)
    assert np.allclose(back.joint(MODEL, "elbow_l"), pose.joint(MODEL, "elbow_l"))


def test_import_adds_floor_contacts_under_the_feet():
    back = bvh.pose_from_bvh(bvh.dumps([standing()]))
    assert sorted(c.body for c in back.contacts) == ["foot_l", "foot_r"]
    lifted = bvh.pose_from_bvh(bvh.dumps([standing(hip_r=(0, 0, -50), knee_r=(0, 0, 90))]))
    assert [c.body for c in lifted.contacts] == ["foot_l"]


@pytest.mark.parametrize(
    "text, message",
    [
        ("HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n\n", "cannot match the joints hip_l"),
        ("HIERARCHY\nROOT pelvis\n{\nOFFSET 0 0 up\n", "line 4: expected a number"),
        ("HIERARCHY\nROOT pelvis\n{\nOFFSET 0 0 0\nCHANNELS 1 Xposition\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n1\n", "ends early"),
        ("nonsense", "expected 'HIERARCHY'"),
    ],
)
def test_bad_files_name_the_problem(text, message):
    with pytest.raises(UserError, match=message):
        bvh.pose_from_bvh(text, where="x.bvh")


def test_the_commands_round_trip_through_files(tmp_path):
    from dessin.cli import main
    from dessin.model.pose import load_pose

    pose = random_pose(np.random.default_rng(3))
    src = tmp_path / "in.json"
    pose.save(src)
    assert main(["export", "bvh", str(src), "-o", str(tmp_path / "p.bvh")]) == 0
    assert main(["import", "bvh", str(tmp_path / "p.bvh"), "-o", str(tmp_path / "out.json")]) == 0
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # random angles break ranges of motion: accepted with a warning
        back = load_pose(tmp_path / "out.json")
    # Pose files hold degrees to 1e-10: the round trip stays far inside 1e-6 rad.
    assert np.max(np.abs(back.joints - pose.joints)) < 1e-6
    assert main(["import", "bvh", str(tmp_path / "missing.bvh"), "-o", str(tmp_path / "x.json")]) == 2
