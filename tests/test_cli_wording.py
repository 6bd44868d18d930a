"""What a user reads is the same everywhere, and a mistake gets one clear line.

One wording of the torque reduction (with the objective explained) in
`optimize`, the doll loop's report and `history`; `render` writes only what
its suffix says; a negative `--size` reaches its own check; a joint left out
of a pose file is at 0; an angle more than a turn outside its range is an
error naming the file and the joint.
"""

import json
import warnings

import numpy as np
import pytest

from dessin.cli import main
from dessin.doll.history import History
from dessin.doll.session import CycleReport
from dessin.model.body import default_model
from dessin.model.pose import RangeWarning, load_pose, pose_from_dict
from dessin.optimize.methods import Suggestion
from dessin.optimize.suggestion import headline


def _one_line_error(capsys, *argv) -> str:
    try:
        code = main(list(argv))
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_the_torque_reduction_reads_the_same_everywhere(tmp_path, capsys):
    out = tmp_path / "out.json"
    assert main(["optimize", "pose3", "-o", str(out)]) == 0
    said_by_optimize = capsys.readouterr().err
    suggested = load_pose(out)
    report = suggested.report
    words = f"joint-torque reduction {report['torque_reduction_pct']:.1f} %"
    explained = "objective T+D+Q = effort + drift + change, lower is better"
    assert words in said_by_optimize and explained in said_by_optimize
    assert f"{report['objective_before']:.4g} -> {report['objective_after']:.4g}" in said_by_optimize
    assert "-" + f"{report['torque_reduction_pct']:.1f}" not in said_by_optimize  # not "cost -89.7 %"

    held = Suggestion(suggested, suggested.report, None, suggested)  # as the loop holds it
    loop = CycleReport(captured=load_pose("pose3"), suggestion=held, scene="pose3").lines()
    assert headline(report) in loop

    history = History(tmp_path / "history.jsonl")
    history.append("suggested", suggested)
    assert main(["history", "--history", str(history.path)]) == 0
    assert words in capsys.readouterr().out


def test_render_writes_only_png(tmp_path, capsys):
    err = _one_line_error(capsys, "render", "pose1", "-o", str(tmp_path / "out.txt"))
    assert "out.txt" in err and ".png" in err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("command", [["render", "pose1", "-o", "x.png"], ["view", "pose1", "--frames", "1"]])
def test_a_negative_size_is_refused_by_its_own_check(capsys, command):
    err = _one_line_error(capsys, *command, "--size", "-5x10")
    assert "--size" in err and "-5x10" in err and "expected one argument" not in err


def test_a_joint_left_out_of_a_pose_file_is_at_zero():
    model = default_model()
    pose = pose_from_dict({"format": "dessin.pose/1", "joints": {"knee_l": [0, 0, 30]}})
    bent = model.joint_index("knee_l")
    assert np.allclose(np.rad2deg(pose.joints[bent]), [0, 0, 30])
    assert np.all(np.delete(pose.joints, bent, axis=0) == 0)
    assert set(pose.to_dict()["joints"]) == set(model.joint_names)  # written out in full


def _pose_file(tmp_path, elbow_y_deg: float):
    doc = json.loads(json.dumps(load_pose("pose1").to_dict()))
    doc["joints"]["elbow_l"] = [0, 0, elbow_y_deg]
    path = tmp_path / "bent.json"
    path.write_text(json.dumps(doc))
    return path


def test_an_angle_more_than_a_turn_out_of_range_is_an_error(tmp_path, capsys):
    path = _pose_file(tmp_path, 1e6)
    err = _one_line_error(capsys, "statics", str(path))
    assert f"{path}: field 'joints.elbow_l'" in err and "more than a turn" in err and "y=1000000.0" in err


def test_an_angle_less_than_a_turn_out_of_range_is_a_warning(tmp_path):
    model = default_model()
    hi = np.rad2deg(model.joint_range[model.joint_index("elbow_l"), 2, 1])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pose = load_pose(_pose_file(tmp_path, hi + 300))
    assert any(issubclass(w.category, RangeWarning) and "elbow_l" in str(w.message) for w in caught)
    assert np.isclose(np.rad2deg(pose.joint(model, "elbow_l")[2]), hi + 300)


def test_an_unknown_body_names_the_bodies(capsys):
    err = _one_line_error(capsys, "pose", "pose1", "-o", "out.json", "--reach", "nose=0,0,1")
    assert "unknown body 'nose'; bodies are pelvis," in err and "bodys" not in err


def test_a_model_takes_its_article():
    from dessin.servo_models import a_model, with_article

    assert a_model(1060) == "an XL430-W250" and a_model(1200) == "an XL330-M288"
    assert with_article("model 5") == "a model 5" and with_article("button") == "a button"


@pytest.mark.parametrize("command, option, words", [
    ("pose", "-o OUT.json, --output OUT.json", "where to write the edited pose"),
    ("run", "--method {fast,paper}", "the paper's CMA-ES"), ("run", "--seed SEED", "random seed"),
    ("demo", "--method {fast,paper}", "the paper's CMA-ES"), ("demo", "--seed SEED", "random seed"),
])
def test_every_option_has_help(capsys, command, option, words):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert words in text.rsplit(option, 1)[1][:120]  # the option's own line, after the usage
