"""Pose file reading, writing and the errors a person sees."""

import json
import warnings

import numpy as np
import pytest

from dessin.errors import UserError
from dessin.model.pose import Pose, RangeWarning, load_pose, pose_from_dict


def _doc(**kw):
    d = {
        "format": "dessin.pose/1",
        "name": "t",
        "root": {"position": [0, 0, 0.9], "rotation": [10, 0, 0]},
        "joints": {"hip_l": [0, 10, -30], "knee_r": [0, 0, 40]},
        "contacts": [{"body": "foot_l", "normal": [0, 0, 2], "weight": 1000, "friction": 0.5}],
        "targets": [{"body": "hand_r", "axes": [0, 0, 1], "weight": 1000}],
        "loads": [{"body": "hand_l", "mass": 5.0}],
    }
    d.update(kw)
    return d


def test_round_trip(tmp_path):
    p = pose_from_dict(_doc())
    assert np.isclose(p.joints[8, 2], np.deg2rad(-30))  # hip_l y
    assert np.allclose(p.contacts[0].normal, [0, 0, 1])
    path = tmp_path / "p.json"
    p.save(path)
    q = load_pose(path)
    np.testing.assert_allclose(q.joints, p.joints, atol=1e-12)
    np.testing.assert_allclose(q.root_rotation, p.root_rotation)
    assert q.contacts[0].friction == 0.5 and q.loads[0].mass == 5.0
    assert json.loads(path.read_text())["joints"]["hip_l"] == [0.0, 10.0, -30.0]


@pytest.mark.parametrize(
    "change, field",
    [
        ({"joints": {"hipp_l": [0, 0, 0]}}, "joints.hipp_l"),
        ({"joints": {"hip_l": [0, 0]}}, "joints.hip_l"),
        ({"joints": {"hip_l": [0, float("nan"), 0]}}, "joints.hip_l"),
        ({"contacts": [{"body": "foot_l", "normal": [0, 0, 0]}]}, "contacts[0].normal"),
        ({"contacts": [{"body": "fot_l", "normal": [0, 0, 1]}]}, "contacts[0].body"),
        ({"targets": [{"body": "hand_r", "axes": [0, 2, 1]}]}, "targets[0].axes"),
        ({"loads": [{"body": "hand_l", "mass": -1}]}, "loads[0].mass"),
        ({"root": {"position": [0, 0]}}, "root.position"),
        ({"format": "other/2"}, "format"),
    ],
)
def test_bad_fields_name_the_field(change, field):
    with pytest.raises(UserError) as e:
        pose_from_dict(_doc(**change), where="x.json")
    assert f"x.json: field '{field}'" in str(e.value)


def test_missing_and_non_json_files(tmp_path):
    with pytest.raises(UserError, match="no such file"):
        load_pose(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(UserError, match="bad.json: not JSON"):
        load_pose(bad)


def test_out_of_range_angle_warns_but_is_accepted():
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        p = pose_from_dict(_doc(joints={"knee_l": [0, 0, -20]}))
    assert any(issubclass(x.category, RangeWarning) and "knee_l" in str(x.message) for x in w)
    assert np.isclose(p.joints[9, 2], np.deg2rad(-20))


def test_unknown_top_level_keys_survive_a_save(tmp_path):
    p = pose_from_dict(_doc(custom={"a": 1}))
    p.save(tmp_path / "o.json")
    assert json.loads((tmp_path / "o.json").read_text())["custom"] == {"a": 1}


def test_zero_pose_is_standing():
    z = Pose.zero()
    assert z.root_position[2] > 0.8 and not z.joints.any()


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_pose_with_a_non_finite_value_is_not_written(tmp_path, bad):
    p = pose_from_dict(_doc())
    p.joints[p.joints.shape[0] - 1, 1] = bad  # the last joint in the model's order
    with pytest.raises(UserError, match=r"o\.json: cannot write: joints\.\w+ is not finite"):
        p.save(tmp_path / "o.json")
    assert not (tmp_path / "o.json").exists()
    p = pose_from_dict(_doc())
    p.root_position[2] = bad
    with pytest.raises(UserError, match=r"root\.position is not finite"):
        p.save(tmp_path / "o.json")
    assert not (tmp_path / "o.json").exists()
