"""--no-slide and "slide": false on a contact: each such contact body stays where it is (its joint
centre within 1 cm), where by default it slides (pose5's feet: 21 cm)."""

import json

import numpy as np

from dessin.cli import main
from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.model.pose import load_pose

HELD_M = 0.01


def _centre_moves(before, after) -> dict[str, float]:
    """How far each contact body's joint centre moved (m)."""
    model = default_model()
    fb, fa = (forward(model, p.root_position, p.root_rotation, p.joints) for p in (before, after))
    origin = np.zeros((1, 3))
    return {c.body: float(np.linalg.norm(fa.point(model.body_index(c.body), origin)[0, 0]
                                         - fb.point(model.body_index(c.body), origin)[0, 0]))
            for c in before.contacts}


def _optimize(tmp_path, source, *flags):
    out = tmp_path / "out.json"
    assert main(["optimize", str(source), "-o", str(out), *flags]) == 0
    return load_pose(str(out))


def test_no_slide_keeps_every_contact_body_in_place(tmp_path):
    free = _centre_moves(load_pose("pose5"), _optimize(tmp_path, "pose5"))
    held = _centre_moves(load_pose("pose5"), _optimize(tmp_path, "pose5", "--no-slide"))
    assert max(free.values()) > 0.1  # by default the feet slide (pose5 cannot stand where it is)
    assert max(held.values()) <= HELD_M, held


def test_slide_false_on_one_contact_holds_that_body_only(tmp_path):
    pose = load_pose("pose2b")  # by default both feet slide, 22 cm
    doc = pose.to_dict()
    doc["contacts"][0]["slide"] = False
    source = tmp_path / "in.json"
    source.write_text(json.dumps(doc))
    suggestion = _optimize(tmp_path, source)
    assert suggestion.contacts[0].slide is False and suggestion.contacts[1].slide is True  # written back
    moves = _centre_moves(load_pose(str(source)), suggestion)
    assert moves["foot_l"] <= HELD_M < moves["foot_r"], moves
    assert json.loads((tmp_path / "out.json").read_text())["contacts"][0]["slide"] is False


def test_slide_must_be_true_or_false(tmp_path, capsys):
    doc = load_pose("pose2b").to_dict()
    doc["contacts"][1]["slide"] = "no"
    source = tmp_path / "in.json"
    source.write_text(json.dumps(doc))
    assert main(["optimize", str(source), "-o", str(tmp_path / "out.json")]) == 2
    err = capsys.readouterr().err
    assert "contacts[1].slide" in err and "true or false" in err and len(err.strip().splitlines()) == 1
