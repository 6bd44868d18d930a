"""dessin optimize --alternatives K: K distinct valid suggestions, best objective first, written as
OUT and OUT-2.json ... OUT-K.json; pose2's include the arms-hanging minimum beside the box lifted
above the head."""

import json

import numpy as np

from dessin.cli import main
from dessin.model.body import default_model
from dessin.model.kinematics import forward
from dessin.model.pose import load_pose
from dessin.optimize.feasibility import judged


def _arms_hang(pose) -> bool:
    """Both wrists below the waist (the abdomen joint)."""
    model = default_model()
    f = forward(model, pose.root_position, pose.root_rotation, pose.joints)
    z = {b: f.origin[0, model.body_index(b), 2] for b in ("hand_l", "hand_r", "abdomen")}
    return z["hand_l"] < z["abdomen"] and z["hand_r"] < z["abdomen"]


def test_pose2_has_three_distinct_valid_suggestions_one_with_the_arms_hanging(tmp_path, capsys):
    out = tmp_path / "pose2.json"
    assert main(["optimize", "pose2", "-o", str(out), "--alternatives", "3"]) == 0
    paths = [out, tmp_path / "pose2-2.json", tmp_path / "pose2-3.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)
    poses = [load_pose(str(p)) for p in paths]
    reports = [json.loads(p.read_text())["report"] for p in paths]
    objectives = [r["objective_after"] for r in reports]
    assert objectives == sorted(objectives)
    assert [r["alternative"] for r in reports] == [1, 2, 3]
    for r in reports:
        assert r["valid"] and judged(r["physical_after"])["feasible"] and r["objective_after"] <= r["objective_before"]
    for i in range(3):
        for j in range(i + 1, 3):
            assert np.rad2deg(np.abs(poses[i].joints - poses[j].joints)).max() >= 15.0
    assert not _arms_hang(poses[0])  # the best: the box lifted above the head (objective 1399.6)
    assert _arms_hang(poses[1]) and objectives[1] < 1.01 * objectives[0]  # the arms hanging, 0.12 % above
    err = capsys.readouterr().err
    assert "#2 (from arms hanging)" in err


def test_one_alternative_is_the_plain_suggestion(tmp_path):
    assert main(["optimize", "pose2", "-o", str(tmp_path / "a.json"), "--alternatives", "1"]) == 0
    assert main(["optimize", "pose2", "-o", str(tmp_path / "b.json")]) == 0
    a, b = (json.loads((tmp_path / n).read_text()) for n in ("a.json", "b.json"))
    assert a["joints"] == b["joints"] and sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json"]


def test_batch_writes_the_alternatives_beside_each_output(tmp_path):
    assert main(["batch", "pose2", "-o", str(tmp_path / "out"), "--alternatives", "3", "--workers", "1"]) == 0
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == ["pose2-2.json", "pose2-3.json", "pose2.json", "summary.csv", "summary.json"]
    reports = [json.loads((tmp_path / "out" / n).read_text())["report"] for n in ("pose2.json", "pose2-2.json", "pose2-3.json")]
    assert [r["alternative"] for r in reports] == [1, 2, 3] and all(r["feasibility"]["feasible"] for r in reports)
    assert _arms_hang(load_pose(str(tmp_path / "out" / "pose2-2.json")))


def test_the_first_suggestion_is_alternative_1_and_the_search_stops_at_k():
    from dessin.optimize.alternatives import alternatives
    from dessin.optimize.methods import Optimizer

    optimizer = Optimizer()
    pose = load_pose("pose2")
    first = optimizer.suggest(pose)
    found = alternatives(pose, 2, optimizer=optimizer, first=first)
    assert found[0] is first  # not solved again: the caller's own suggestion
    assert _arms_hang(found[1].pose) and found[1].servo_angles is None  # the model's own angles, typed
    # two found: nothing searched after the arms-hanging start
    assert found[1].report["alternatives_searched"] == ["input", "arms hanging"]
    assert alternatives(pose, 3, optimizer=optimizer, first=first, stop=lambda: True) == [first]


def test_a_start_that_costs_more_than_five_first_suggestions_is_not_searched():
    # pose1's starts all lift a foot or a hand off its contact (objective 385-40000 times the
    # first suggestion's): each search from them fell back into the first minimum, 34-91
    # evaluations each against the first's 12
    from dessin.optimize.alternatives import alternatives

    found = alternatives(load_pose("pose1"), 3)
    assert len(found) == 1 and found[0].report["alternatives_searched"] == ["input"]


def test_the_searches_cost_at_most_five_first_suggestions():
    # --alternatives 3 is to take at most five times a single suggestion: counted in objective
    # evaluations (the clock's figures: dessin bench-alternatives)
    from dessin.model.pose import scenario_names
    from dessin.optimize.alternatives import alternatives
    from dessin.optimize.methods import Optimizer

    optimizer = Optimizer()
    for name in scenario_names():
        pose = load_pose(name)
        first = optimizer.suggest(pose)
        found = alternatives(pose, 3, optimizer=optimizer, first=first)
        assert found[0].report["alternatives_evaluations"] <= 5 * first.report["evaluations"], name


def test_the_search_stops_at_its_budget():
    # pose5 with the paper's objective: three starts within 5 times the first suggestion (the
    # arms, each arm hanging), but after two the searches have cost 1.5 first suggestions
    from dessin.optimize.alternatives import alternatives

    found = alternatives(load_pose("pose5"), 3, objective="paper")
    assert found[0].report["alternatives_searched"] == ["input", "arms hanging", "left arm hanging"]
