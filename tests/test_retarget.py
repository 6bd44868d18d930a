"""Retargeting BVH import: files of known poses written in other tools' conventions (tests/mocap_writer.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dessin.errors import UserError
from dessin.formats import bvh
from dessin.model.body import default_model
from dessin.model.pose import Pose

from independent import scalar_fk
from mocap_writer import Convention, write

MODEL = default_model()
# Segment axes in each body's frame: what must point as in the mocap.
SEGMENTS = {
    f"{b}_{s}": axis
    for s in "lr"
    for b, axis in (("upper_arm", [0, 0, -1.0]), ("forearm", [0, 0, -1.0]), ("hand", [0, 0, -1.0]), ("thigh", [0, 0, -1.0]), ("shank", [0, 0, -1.0]), ("foot", [0.19, 0, -0.064]))
} | {"abdomen": [0, 0, 1.0], "thorax": [0, 0, 1.0], "neck": [0, 0, 1.0], "head": [0, 0, 1.0]}


def a_pose(**joints_deg) -> Pose:
    """A pose on the floor somewhere, turned, with the given joints bent (degrees)."""
    p = Pose.zero(MODEL)
    p.root_position = np.array([0.4, -0.3, 0.0])
    p.root_rotation = np.deg2rad([35.0, 4.0, 10.0])
    for name, zxy in joints_deg.items():
        p.joints[MODEL.joint_index(name)] = np.deg2rad(zxy)
    # Resting on the floor: the lowest of the model's contact points at z = 0.
    rot, org = scalar_fk(p.root_position, p.root_rotation, p.joints)
    i = MODEL.body_index
    p.root_position[2] -= min((org[i(b)] + rot[i(b)].apply(np.array(list(pts.values()))))[:, 2].min() for b, pts in MODEL.points.items())
    return p


REACHING = a_pose(
    abdomen=(10, -5, 20), thorax=(5, 5, 10), neck=(-10, 0, 15), head=(20, 10, 10),
    shoulder_l=(30, 70, -40), elbow_l=(0, 0, -80), wrist_l=(0, 20, 10), shoulder_r=(-20, -20, -120), elbow_r=(0, 0, -30),
    hip_l=(5, 5, -20), knee_l=(0, 0, 25), ankle_l=(0, 0, 5), hip_r=(-10, -15, -70), knee_r=(0, 0, 90), ankle_r=(5, 5, 20),
)


def directions(pose: Pose) -> dict[str, np.ndarray]:
    """Each segment's direction in the frame of the pelvis (scipy's FK, not dessin's)."""
    rot, _ = scalar_fk(pose.root_position, pose.root_rotation, pose.joints)
    pelvis = rot[0].inv()
    return {b: (pelvis * rot[MODEL.body_index(b)]).apply(np.asarray(a) / np.linalg.norm(a)) for b, a in SEGMENTS.items()}


def angle_errors(got: Pose, want: Pose) -> dict[str, float]:
    g, w = directions(got), directions(want)
    return {b: float(np.degrees(np.arccos(np.clip(g[b] @ w[b], -1, 1)))) for b in SEGMENTS}


def imported(conv: Convention, pose: Pose = REACHING, **kw) -> Pose:
    return bvh.pose_from_bvh(write([Pose.zero(MODEL), pose], conv), frame=1, where="x.bvh", **kw)


CONVENTIONS = [
    Convention("mixamo", "ZYX", "cm", "Y", "T"),
    Convention("biovision", "ZXY", "inch", "Y", "zero"),
    Convention("smpl", "XYZ", "m", "Y", "A"),
    Convention("blender", "YXZ", "m", "Z", "A"),
    Convention("biped", "mixed", "cm", "Y", "random"),
    Convention("mixamo", "ZYX", "cm", "Y", "A", mirrored=True),
]


@pytest.mark.parametrize("conv", CONVENTIONS, ids=lambda c: f"{c.names}-{c.order}-{c.unit}-{c.up}up-{c.rest}{'-mirrored' if c.mirrored else ''}")
def test_every_segment_points_as_in_the_mocap(conv):
    got = imported(conv)
    errors = angle_errors(got, REACHING)
    assert max(errors.values()) < 1.0, errors
    # A bent limb fixes its twist too: the limb joints' own angles come back, not just the directions
    # (the elbows' and knees' z, which turns the bend plane like the limb's own twist, is 0 here).
    for joint in ("shoulder_l", "elbow_l", "shoulder_r", "elbow_r", "hip_l", "knee_l", "hip_r", "knee_r"):
        assert np.allclose(got.joint(MODEL, joint), REACHING.joint(MODEL, joint), atol=np.deg2rad(1.0)), joint
    turn = Rotation.from_euler("ZXY", got.root_rotation).inv() * Rotation.from_euler("ZXY", REACHING.root_rotation)
    assert turn.magnitude() < np.deg2rad(1.0)
    assert np.allclose(got.root_position, REACHING.root_position, atol=0.005)
    src = got.extra["source"]
    assert (src["units"], src["up"], src["mirrored"]) == (conv.unit, conv.up, conv.mirrored)


def test_the_eyes_turn_the_head():
    """Mixamo's eyes fix the head's turn, which its top alone leaves open."""
    rot, _ = scalar_fk(REACHING.root_position, REACHING.root_rotation, REACHING.joints)
    got = imported(Convention("mixamo", "ZXY", "cm", "Y", "T"))
    mine, _ = scalar_fk(got.root_position, got.root_rotation, got.joints)
    head = MODEL.body_index("head")
    assert ((mine[0].inv() * mine[head]).inv() * (rot[0].inv() * rot[head])).magnitude() < np.deg2rad(1.0)
    blind = imported(Convention("biovision", "ZXY", "cm", "Y", "T"))  # no eyes: the head keeps the neck's turn
    assert abs(blind.joint(MODEL, "head")[0]) < np.deg2rad(1.0)


def test_the_rest_pose_does_not_leak_in():
    """The same motion from T-pose, A-pose, arms-down and randomly turned rest skeletons gives one dessin pose."""
    poses = [imported(Convention("mixamo", "ZXY", "cm", "Y", rest)) for rest in ("T", "A", "zero", "random")]
    for p in poses[1:]:
        assert np.max(np.abs(p.joints - poses[0].joints)) < 1e-6
        assert np.max(np.abs(p.root_rotation - poses[0].root_rotation)) < 1e-6


def test_a_performer_of_another_size_is_scaled_to_the_model():
    small = imported(Convention("smpl", "ZXY", "m", "Y", "T", size=0.7))
    assert max(angle_errors(small, REACHING).values()) < 1.0
    assert np.allclose(small.root_position, REACHING.root_position, atol=0.005)


def test_feet_on_the_floor_become_contacts():
    stand = a_pose(hip_l=(0, 0, -10), knee_l=(0, 0, 20), ankle_l=(0, 0, -10))
    assert [c.body for c in imported(Convention(), stand).contacts] == ["foot_l", "foot_r"]
    lifted = a_pose(hip_r=(0, 0, -50), knee_r=(0, 0, 90))
    assert [c.body for c in imported(Convention(), lifted).contacts] == ["foot_l"]


@pytest.mark.parametrize(
    "names, scheme",
    [("mixamo", "mixamo/cmu"), ("biovision", "biovision"), ("smpl", "smpl"), ("blender", "blender"), ("biped", "3ds max biped"), ("unity", "unity"), ("daz", "daz"), ("smpl-x", "smpl-x"), ("cmu-asf", "cmu-asf")],
)
def test_each_naming_scheme_is_recognised(names, scheme):
    got = imported(Convention(names, "ZXY", "cm", "Y", "T"))
    assert got.extra["source"]["skeleton"] == scheme
    assert max(angle_errors(got, REACHING).values()) < 1.0


def test_unknown_names_are_named_in_the_error_and_a_map_fixes_them(tmp_path):
    conv = Convention("custom", "ZXY", "cm", "Y", "T")
    text = write([Pose.zero(MODEL), REACHING], conv)
    with pytest.raises(UserError, match=r"x\.bvh: cannot match the joints hip_l .*wrist_r .*--map"):
        bvh.pose_from_bvh(text, frame=1, where="x.bvh")
    pairs = {"hip": "thigh", "knee": "shank", "ankle": "foot", "shoulder": "upper_arm", "elbow": "forearm", "wrist": "hand", "clavicle": "clavicle"}
    table = {f"{lm}_{s}": conv.node(f"{b}_{s}") for lm, b in pairs.items() for s in "lr"} | {"neck": conv.node("neck"), "head": conv.node("head")}
    got = bvh.pose_from_bvh(text, frame=1, where="x.bvh", skeleton_map=table)
    assert max(angle_errors(got, REACHING).values()) < 1.0


def test_the_command_writes_one_frame_or_a_folder_of_frames(tmp_path, capsys):
    from dessin.cli import main
    from dessin.model.pose import load_pose

    src = tmp_path / "walk.bvh"
    poses = [a_pose(knee_l=(0, 0, 10 * k)) for k in range(5)]
    src.write_text(write(poses, Convention("mixamo", "ZYX", "cm", "Y", "T")))
    assert bvh.frame_count(src) == 5
    assert main(["import", "bvh", str(src), "--frame", "3", "-o", str(tmp_path / "one.json")]) == 0
    assert "mixamo/cmu skeleton, cm, Y up; frame 3" in capsys.readouterr().out
    assert max(angle_errors(load_pose(tmp_path / "one.json"), poses[3]).values()) < 1.0
    assert main(["import", "bvh", str(src), "--every", "2", "-o", str(tmp_path / "frames")]) == 0
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == ["walk-0.json", "walk-2.json", "walk-4.json"]
    assert max(angle_errors(load_pose(tmp_path / "frames" / "walk-4.json"), poses[4]).values()) < 1.0
    assert main(["import", "bvh", str(src), "--frame", "5", "-o", str(tmp_path / "no.json")]) == 2
    assert "the file has 5 frame(s)" in capsys.readouterr().err
    (tmp_path / "empty.bvh").write_text(write([], Convention()))
    assert main(["import", "bvh", str(tmp_path / "empty.bvh"), "--every", "2", "-o", str(tmp_path / "none")]) == 2
    assert "no MOTION frames" in capsys.readouterr().err
    (tmp_path / "odd.bvh").write_text(write([REACHING], Convention("custom")))
    assert main(["import", "bvh", str(tmp_path / "odd.bvh"), "-o", str(tmp_path / "no.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot match the joints hip_l" in err and "--map" in err
    bad_map = tmp_path / "map.toml"
    bad_map.write_text('[landmarks]\nhip_l = "NoSuchNode"\n')
    assert main(["import", "bvh", str(src), "--map", str(bad_map), "-o", str(tmp_path / "no.json")]) == 2
    assert "hip_l = 'NoSuchNode' is not a node" in capsys.readouterr().err


def test_up_is_told_for_a_clip_that_lies_down():
    """Lying on the back, the trunk is level and detection picks a level axis; --up gives the right one."""
    lying = a_pose(hip_l=(0, 0, -30), knee_l=(0, 0, 60))
    lying.root_rotation = np.deg2rad([0.0, 0.0, -90.0])
    text = write([lying, lying], Convention("mixamo", "ZXY", "cm", "Y", "T"))
    guessed = bvh.pose_from_bvh(text, frame=1)
    told = bvh.pose_from_bvh(text, frame=1, up="Y")
    assert guessed.extra["source"]["up"] != "Y" and told.extra["source"]["up"] == "Y"
    assert max(angle_errors(told, lying).values()) < 1.0
    turn = Rotation.from_euler("ZXY", told.root_rotation).inv() * Rotation.from_euler("ZXY", lying.root_rotation)
    assert turn.magnitude() < np.deg2rad(1.0)
    assert "pelvis" in {c.body for c in told.contacts}


def test_a_bad_motion_value_is_named_by_its_line():
    lines = write([Pose.zero(MODEL), REACHING], Convention()).splitlines()
    lines[-1] = lines[-1].replace(lines[-1].split()[7], "oops", 1)
    with pytest.raises(UserError, match=rf"x\.bvh: line {len(lines)}: expected a number, got 'oops'"):
        bvh.pose_from_bvh("\n".join(lines), where="x.bvh")


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "NaN"])
@pytest.mark.parametrize("layout", ["own", "retargeted"])
def test_a_non_finite_motion_value_is_one_error_line_and_no_file(tmp_path, capsys, bad, layout):
    """float() reads "nan" and "inf": the own layout wrote them into the pose file, retargeting died in an SVD."""
    from dessin.cli import main

    text = bvh.dumps([Pose.zero(MODEL), REACHING]) if layout == "own" else write([Pose.zero(MODEL), REACHING], Convention())
    lines = text.splitlines()
    values = lines[-1].split()
    values[len(values) // 2] = bad
    lines[-1] = " ".join(values)
    src = tmp_path / "x.bvh"
    src.write_text("\n".join(lines) + "\n")
    for frame in ("0", "1"):  # the bad value is in frame 1, yet the file is refused whichever frame is asked for
        assert main(["import", "bvh", str(src), "--frame", frame, "-o", str(tmp_path / "out.json")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"x.bvh: line {len(lines)}: expected a finite number, got '{bad}'" in err
        assert not (tmp_path / "out.json").exists()


def test_one_frame_selected_by_every_and_a_json_name_is_that_file(tmp_path, capsys):
    from dessin.cli import main
    from dessin.model.pose import load_pose

    src = tmp_path / "walk.bvh"
    src.write_text(write([REACHING], Convention("mixamo", "ZYX", "cm", "Y", "T")))
    assert main(["import", "bvh", str(src), "--every", "1", "-o", str(tmp_path / "single.json")]) == 0
    assert (tmp_path / "single.json").is_file()
    assert max(angle_errors(load_pose(tmp_path / "single.json"), REACHING).values()) < 1.0
    # the folder rule still holds: a name without .json is a folder, even for one frame
    assert main(["import", "bvh", str(src), "--every", "5", "-o", str(tmp_path / "frames")]) == 0
    assert [p.name for p in (tmp_path / "frames").iterdir()] == ["walk-0.json"]
    capsys.readouterr()
    src.write_text(write([REACHING, REACHING], Convention("mixamo", "ZYX", "cm", "Y", "T")))
    assert main(["import", "bvh", str(src), "--every", "1", "-o", str(tmp_path / "two.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "two.json" in err and "folder" in err and not (tmp_path / "two.json").exists()


def test_a_file_is_parsed_again_when_it_changes(tmp_path):
    path = tmp_path / "clip.bvh"
    path.write_text(write([REACHING], Convention()))
    assert bvh.frame_count(path) == 1 and bvh.skeleton(path) is bvh.skeleton(path)
    path.write_text(write([REACHING, REACHING], Convention()))
    assert bvh.frame_count(path) == 2


def test_an_unknown_channel_is_named():
    text = write([REACHING], Convention()).replace("Zrotation", "Wrotation", 1)
    with pytest.raises(UserError, match=r"x\.bvh: node 'mixamorig:Hips': unknown channel 'Wrotation'"):
        bvh.pose_from_bvh(text, where="x.bvh")
