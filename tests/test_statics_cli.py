"""``dessin statics``: the pinned JSON on stdout, and one-line errors with exit code 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from dessin.model.body import default_model
from dessin.model.pose import Contact, Pose

M = default_model()


def _run(*args):
    return subprocess.run([sys.executable, "-m", "dessin", *args], capture_output=True, text=True)


@pytest.fixture()
def standing(tmp_path):
    p = Pose.zero(name="standing")
    p.contacts = [Contact("foot_l", np.array([0.0, 0.0, 1.0])), Contact("foot_r", np.array([0.0, 0.0, 1.0]))]
    path = tmp_path / "standing.json"
    p.save(path)
    return path


@pytest.mark.parametrize("model", ["friction", "paper"])
def test_prints_the_pinned_json(standing, model):
    r = _run("statics", str(standing), "--contact-model", model)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["total_mass"] == pytest.approx(52.7)
    assert len(d["com"]) == 3 and d["com"][2] > 0.8
    assert set(d["joints"]) == set(M.joint_names)
    for j in d["joints"].values():
        assert len(j["torque"]) == 3 and len(j["passive"]) == 3
    assert {c["body"] for c in d["contacts"]} == {"foot_l", "foot_r"}
    assert all(len(c["point"]) == 3 and len(c["force"]) == 3 for c in d["contacts"])
    assert set(d["residual"]) == {"force", "moment"}
    assert isinstance(d["feasible"], bool)
    total = np.sum([c["force"] for c in d["contacts"]], axis=0)
    np.testing.assert_allclose(total - np.array(d["residual"]["force"]), [0, 0, 52.7 * 9.81], atol=1e-5)
    if model == "friction":
        assert d["feasible"] and len(d["contacts"]) == 10
    else:
        assert len(d["contacts"]) == 2  # one force per contact, as the paper


def test_infeasible_pose_says_so(tmp_path):
    p = Pose.zero(name="one foot")
    p.contacts = [Contact("foot_l", np.array([0.0, 0.0, 1.0]))]
    p.save(tmp_path / "p.json")
    d = json.loads(_run("statics", str(tmp_path / "p.json")).stdout)
    assert d["feasible"] is False
    assert np.linalg.norm(d["residual"]["moment"]) > 10


@pytest.mark.parametrize(
    "doc, needle",
    [
        (None, "no such file"),
        ("{not json", "not JSON"),
        ({"format": "dessin.pose/1", "options": {"w_pos": 1}}, "options.w_pos"),
        ({"format": "dessin.pose/1", "contacts": [{"body": "foot_x", "normal": [0, 0, 1]}]}, "contacts[0].body"),
        ({"format": "dessin.pose/1", "options": {"joint_weights": {"knee": 1}}}, "options.joint_weights.knee"),
    ],
)
def test_errors_are_one_line_exit_2(tmp_path, doc, needle):
    path = tmp_path / "bad.json"
    if doc is not None:
        path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    r = _run("statics", str(path))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and str(path) in lines[0], r.stderr
    assert r.stdout == ""
