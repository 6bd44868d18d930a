"""The history file (pinned format, durable per record, torn lines survived) and the scene."""

import json

import numpy as np
import pytest

from dessin.model import scene as doll_scene
from dessin.errors import UserError
from dessin.doll.history import History, default_path
from dessin.model.pose import Pose, load_pose


def test_history_format_and_order(tmp_path):
    h = History(tmp_path / "h.jsonl")
    h.append("captured", Pose.zero())
    # Durable before the next call: another reader sees the line already.
    assert len((tmp_path / "h.jsonl").read_text().splitlines()) == 1
    h.append("suggested", load_pose("pose1"))
    lines = [json.loads(x) for x in (tmp_path / "h.jsonl").read_text().splitlines()]
    assert [set(x) for x in lines] == [{"time", "kind", "pose"}] * 2
    assert [x["kind"] for x in lines] == ["captured", "suggested"]
    assert lines[1]["pose"]["format"] == "dessin.pose/1"
    assert "+00:00" in lines[0]["time"]
    assert np.allclose(h.entry(2).to_pose().joints, load_pose("pose1").joints, atol=1e-9)


def test_history_survives_a_torn_last_line(tmp_path):
    path = tmp_path / "h.jsonl"
    h = History(path)
    h.append("captured", Pose.zero())
    with open(path, "a") as f:
        f.write('{"time": "2026-12-12T10:00:00+00:00", "kind": "sugg')  # a crash mid-write
    with pytest.warns(UserWarning, match="line 2 is not a history record"):
        entries = h.entries()
    assert [e.kind for e in entries] == ["captured"]
    with pytest.raises(UserError, match="no history entry 5"), pytest.warns(UserWarning):
        h.entry(5)


def test_default_path_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    assert default_path() == tmp_path / "dessin" / "history.jsonl"
    monkeypatch.delenv("XDG_DATA_HOME")
    assert str(default_path()).endswith(".local/share/dessin/history.jsonl")


def test_scene_detection_finds_the_floor_contacts():
    zero = np.zeros((18, 3))
    pose = doll_scene.place(zero, doll_scene.resolve(None))
    assert sorted(c.body for c in pose.contacts) == ["foot_l", "foot_r"]
    # Kneel-like: the left thigh lifted forward, so only the right foot stays down.
    bent = zero.copy()
    from dessin.model.body import default_model
    m = default_model()
    bent[m.joint_index("hip_l"), 2] = np.deg2rad(-60)
    pose = doll_scene.place(bent, doll_scene.resolve(None))
    assert [c.body for c in pose.contacts] == ["foot_r"]


def test_scene_from_name_and_pose_file_keeps_the_doll_angles():
    joints = np.deg2rad(np.full((18, 3), 3.0))
    sitting = doll_scene.place(joints, doll_scene.resolve("sitting"))
    assert [c.body for c in sitting.contacts] == ["pelvis", "foot_l", "foot_r"]
    assert np.array_equal(sitting.joints, joints) and np.all(sitting.root_rotation == 0)
    from_file = doll_scene.place(joints, doll_scene.resolve("pose2"))
    assert [ld.body for ld in from_file.loads] == ["hand_l", "hand_r"]
    assert "scene sitting: contacts pelvis, foot_l, foot_r" == doll_scene.describe(sitting, doll_scene.resolve("sitting"))
    with pytest.raises(UserError, match="not a shipped scene"):
        doll_scene.resolve("swimming")


def test_a_torn_line_costs_only_itself(tmp_path):
    path = tmp_path / "h.jsonl"
    h = History(path)
    for k in range(10):
        h.append("captured", Pose.zero(), n=k)
    text = path.read_bytes()
    path.write_bytes(text[: text.rindex(b"\n", 0, len(text) - 1) + 1 + 30])  # the crash tore the 10th record
    h.append("suggested", Pose.zero(), n=10)
    with pytest.warns(UserWarning, match="line 10 is not a history record"):
        entries = h.entries()
    assert [e.extra["n"] for e in entries] == list(range(9)) + [10]
    assert len(entries) == 10
