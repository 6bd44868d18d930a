"""``dessin pose``: set, reach (IK) with pins, mirror; measured with the independent FK."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dessin.cli import main
from dessin.model.body import default_model
from dessin.model.inverse_kinematics import _Problem, chain, reach
from dessin.model.kinematics import forward, joint_axes
from dessin.model.pose import Pose, load_pose
from dessin.model.pose_edits import Mirror, SetJoint, apply_edits, mirror
from dessin.model.rotation import matrix_from_euler_zxy

from independent import scalar_fk

MODEL = default_model()


def _frames(pose: Pose):
    """(rotations, origins, centres of mass) of every body, by the independent FK."""
    rot, org = scalar_fk(pose.root_position, pose.root_rotation, pose.joints)
    com = [o + r.apply(c) for r, o, c in zip(rot, org, MODEL.com)]
    return rot, np.array(org), np.array(com)


def _com(pose: Pose, body: str) -> np.ndarray:
    return _frames(pose)[2][MODEL.body_index(body)]


@pytest.fixture(scope="module")
def suggestion(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("pose") / "pose4-suggestion.json"
    assert main(["optimize", "pose4", "-o", str(path)]) == 0
    return str(path)


def _reachable_point(pose: Pose) -> np.ndarray:
    """The left hand's centre of mass after an arm-and-spine move the IK never sees: reachable by construction."""
    moved = pose.copy()
    for joint, deg in (("shoulder_l", (20, 35, -40)), ("elbow_l", (10, 0, -50)), ("thorax", (5, 8, 10))):
        moved.joints[MODEL.joint_index(joint)] += np.deg2rad(deg)
    return _com(moved, "hand_l")


def _feet_moves(before: Pose, after: Pose) -> tuple[float, float]:
    """Largest shift (m) and turn (degrees) of either foot."""
    rb, ob, _ = _frames(before)
    ra, oa, _ = _frames(after)
    shift = turn = 0.0
    for foot in ("foot_l", "foot_r"):
        i = MODEL.body_index(foot)
        shift = max(shift, float(np.linalg.norm(oa[i] - ob[i])))
        turn = max(turn, float(np.rad2deg((ra[i] * rb[i].inv()).magnitude())))
    return shift, turn


def test_reach_with_pinned_feet_puts_the_hand_on_the_point(suggestion, tmp_path):
    pose = load_pose(suggestion)
    p = _reachable_point(pose)
    out = tmp_path / "reached.json"
    target = ",".join(f"{v:.9f}" for v in p)
    assert main(["pose", suggestion, "-o", str(out), "--reach", f"hand_l={target}", "--pin", "foot_l", "--pin", "foot_r"]) == 0
    edited = load_pose(out)
    assert np.linalg.norm(_com(edited, "hand_l") - p) < 1e-3
    assert np.linalg.norm(_com(pose, "hand_l") - p) > 0.1, "the point was not where the hand already was"
    shift, turn = _feet_moves(pose, edited)
    assert shift <= 1e-3 and turn <= 0.1
    assert not np.allclose(edited.root_position, pose.root_position), "the pelvis moved with the pinned feet"
    entry = json.loads(out.read_text())["report"]["edits"][0]
    assert entry["reach"] == "hand_l" and entry["reached"] and entry["pins"] == ["foot_l", "foot_r"]
    pins_first = tmp_path / "pins-first.json"
    assert main(["pose", suggestion, "-o", str(pins_first), "--pin", "foot_l", "--pin", "foot_r", "--reach", f"hand_l={target}"]) == 0
    np.testing.assert_array_equal(load_pose(pins_first).joints, edited.joints)


def test_an_unreachable_target_ends_as_close_as_it_gets_and_says_how_far(suggestion, tmp_path, capsys):
    out = tmp_path / "far.json"
    assert main(["pose", suggestion, "-o", str(out), "--pin", "foot_l", "--pin", "foot_r", "--reach", "hand_l=3,0.3,1.2"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "out of reach" in err[0]
    edited = load_pose(out)
    miss = float(np.linalg.norm(_com(edited, "hand_l") - [3, 0.3, 1.2]))
    start = float(np.linalg.norm(_com(load_pose(suggestion), "hand_l") - [3, 0.3, 1.2]))
    assert miss < start - 0.3, "it went as far as it could towards the point"
    assert f"{1000 * miss:.1f} mm" in err[0]
    entry = json.loads(out.read_text())["report"]["edits"][-1]
    assert entry["reached"] is False and entry["distance_m"] == pytest.approx(miss, abs=1e-9)
    shift, turn = _feet_moves(load_pose(suggestion), edited)
    assert shift <= 1e-3 and turn <= 0.1
    j, k = np.nonzero(chain(MODEL, "hand_l", ["foot_l", "foot_r"]).free)
    rng = MODEL.joint_range[j, k]
    assert np.all(edited.joints[j, k] >= rng[:, 0] - 1e-9) and np.all(edited.joints[j, k] <= rng[:, 1] + 1e-9)


def test_mirror_is_exact_in_the_file_and_in_the_world(tmp_path):
    rng = np.random.default_rng(3)
    pose = Pose.zero()
    pose.root_position[:2] = 0.0
    for j, name in enumerate(MODEL.joint_names):
        if name.endswith("_l"):
            lo, hi = MODEL.joint_range[j, :, 0], MODEL.joint_range[j, :, 1]
            pose.joints[j] = lo + (hi - lo) * rng.random(3)
    src = tmp_path / "left.json"
    pose.save(src)
    out = tmp_path / "mirrored.json"
    assert main(["pose", str(src), "-o", str(out), "--mirror", "left-to-right"]) == 0
    joints = json.loads(out.read_text())["joints"]
    before = json.loads(src.read_text())["joints"]
    for name, (z, x, y) in before.items():
        if name.endswith("_l"):
            assert joints[name] == [z, x, y]
            assert joints[name[:-2] + "_r"] == [-z or 0.0, -x or 0.0, y]
    _, org, com = _frames(load_pose(out))
    for name in MODEL.body_names:
        if name.endswith("_l"):
            i, k = MODEL.body_index(name), MODEL.body_index(name[:-2] + "_r")
            np.testing.assert_allclose(com[k], com[i] * [1, -1, 1], atol=1e-12)
            np.testing.assert_allclose(org[k], org[i] * [1, -1, 1], atol=1e-12)


def test_set_values_are_kept_and_edits_run_in_the_order_given(suggestion, tmp_path):
    pose = load_pose(suggestion)
    p = _reachable_point(pose)
    out = tmp_path / "set.json"
    target = ",".join(f"{v:.9f}" for v in p)
    assert main(["pose", suggestion, "-o", str(out), "--set", "elbow_l=10,0,-40", "--reach", f"hand_l={target}"]) == 0
    doc = json.loads(out.read_text())
    assert doc["joints"]["elbow_l"] == [10.0, 0.0, -40.0]
    assert np.linalg.norm(_com(load_pose(out), "hand_l") - p) < 1e-3, "the reach used the other joints"

    first, _ = apply_edits(pose, [SetJoint("elbow_l", (0.0, 0.0, -1.0)), Mirror("left-to-right")])
    second, _ = apply_edits(pose, [Mirror("left-to-right"), SetJoint("elbow_l", (0.0, 0.0, -1.0))])
    r = MODEL.joint_index("elbow_r")
    assert first.joints[r, 2] == -1.0
    assert second.joints[r, 2] == pose.joints[MODEL.joint_index("elbow_l"), 2]


def test_a_body_reaches_over_the_joints_to_its_pins_or_the_root():
    pose = load_pose("pose1")
    c = chain(MODEL, "hand_l", ["foot_l", "foot_r"])
    moving = {MODEL.joint_names[j] for j in np.nonzero(c.free.any(1))[0]}
    assert c.root == "free"
    assert {"shoulder_l", "abdomen", "knee_l", "ankle_r"} <= moving and not moving & {"shoulder_r", "neck"}
    c = chain(MODEL, "hand_l")
    assert c.root == "fixed" and {MODEL.joint_names[j] for j in np.nonzero(c.free.any(1))[0]} == {
        "abdomen", "thorax", "sternoclavicular_l", "shoulder_l", "elbow_l", "wrist_l"}

    # a forearm with its hand pinned: the arm places the forearm, the wrist keeps the hand
    # (the forearm turned 10 degrees about the wrist's flexion axis, the hand left in place)
    fr = forward(MODEL, pose.root_position, pose.root_rotation, pose.joints)
    wrist, hand = MODEL.joint_index("wrist_l"), MODEL.body_index("hand_l")
    axis = joint_axes(MODEL, fr, pose.joints)[0, wrist, 2]
    centre = fr.origin[0, hand]
    target = centre + Rotation.from_rotvec(np.deg2rad(-10) * axis).apply(fr.com[0, hand - 1] - centre)
    res = reach(pose, "forearm_l", target, pins=["hand_l"])
    assert res.reached and res.pin_shift_m < 1e-6 and res.pin_turn_rad < 1e-6

    # the pelvis with nothing pinned carries the whole figure
    res = reach(pose, "pelvis", _com(pose, "pelvis") + [0.1, 0.0, 0.0])
    assert res.reached and np.array_equal(res.pose.joints, pose.joints)


def test_the_analytic_jacobian_matches_finite_differences():
    pose = load_pose("pose4")
    pose.root_rotation = np.deg2rad([20.0, 10.0, 5.0])
    ch = chain(MODEL, "hand_l", ["foot_l", "head"])
    fr = forward(MODEL, pose.root_position, pose.root_rotation, pose.joints)
    prob = _Problem(MODEL, ch, [0.3, 0.2, 1.2], fr.rotation[0, list(ch.pins)], fr.origin[0, list(ch.pins)])
    state = (pose.root_position, matrix_from_euler_zxy(pose.root_rotation), pose.joints)
    r, pins, jr, jp = prob.evaluate(*state)
    n, h = len(prob.jf), 1e-6
    for col in range(prob.n):
        p, r0, joints = pose.root_position.copy(), state[1].copy(), pose.joints.copy()
        if col < n:
            joints[prob.jf[col], prob.kf[col]] += h
        elif col < n + 3:
            p[col - n] += h
        else:
            r0 = Rotation.from_rotvec(h * np.eye(3)[col - n - 3]).as_matrix() @ r0
        r2, pins2, _, _ = prob.evaluate(p, r0, joints)
        np.testing.assert_allclose((r2 - r) / h, jr[:, col], atol=2e-5)
        np.testing.assert_allclose((pins2 - pins) / h, jp[:, col], atol=2e-5)


def test_mirror_right_to_left_undoes_nothing_it_should_not():
    pose = load_pose("pose4")
    out = mirror(pose, "right-to-left")
    for j, name in enumerate(MODEL.joint_names):
        if name.endswith("_r"):
            np.testing.assert_array_equal(out.joints[j], pose.joints[j])
            np.testing.assert_array_equal(out.joints[MODEL.joint_index(name[:-2] + "_l")], pose.joints[j] * np.array([-1.0, -1.0, 1.0]))  # z and x turn the other way in a mirror
        elif not name.endswith("_l"):
            np.testing.assert_array_equal(out.joints[j], pose.joints[j])


@pytest.mark.parametrize(
    "edit",
    [
        ["--set", "elbo_l=1,2,3"],
        ["--set", "elbow_l=1,2"],
        ["--set", "elbow_l=1,2,x"],
        ["--set", "elbow_l=1,nan,3"],
        ["--set", "elbow_l"],
        ["--reach", "hnd_l=1,2,3"],
        ["--reach", "hand_l=1,,3"],
        ["--pin", "foot"],
        ["--mirror", "up"],
        ["--pin", "hand_l", "--reach", "hand_l=0.3,0.2,1"],
        [],
    ],
)
def test_bad_edits_are_one_line_and_exit_2(edit, tmp_path, capsys):
    out = tmp_path / "out.json"
    _fails(capsys, "pose", "pose4", "-o", str(out), *edit)
    assert not out.exists()


def test_bad_files_are_one_line_naming_them(tmp_path, capsys):
    err = _fails(capsys, "pose", str(tmp_path / "nope.json"), "-o", str(tmp_path / "out.json"), "--mirror", "left-to-right")
    assert "nope.json" in err
    err = _fails(capsys, "pose", "pose4", "-o", str(tmp_path / "missing" / "out.json"), "--mirror", "left-to-right")
    assert "missing" in err


def test_a_set_outside_the_range_of_motion_is_kept_with_a_warning(tmp_path, capsys):
    out = tmp_path / "out.json"
    assert main(["pose", "pose4", "-o", str(out), "--set", "knee_l=0,0,-20"]) == 0
    assert json.loads(out.read_text())["joints"]["knee_l"] == [0.0, 0.0, -20.0]
    err = capsys.readouterr().err
    assert "knee_l" in err and "outside the range of motion" in err and len(err.strip().splitlines()) == 1


def _fails(capsys, *argv) -> str:
    try:
        code = main(list(argv))
    except SystemExit as e:  # argparse
        code = e.code
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    return err


def test_view_checks_where_ctrl_s_will_save_before_opening_the_window(tmp_path, capsys):
    err = _fails(capsys, "view", "pose1", "--no-suggest", "-o", str(tmp_path / "missing" / "edited.json"), "--frames", "1")
    assert "missing" in err
