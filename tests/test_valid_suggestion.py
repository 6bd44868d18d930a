"""Exit 0 means a valid suggestion: the four physical checks pass and the objective is no higher
than the input's. Otherwise exit 3, one line naming the cause in words, and no output file
(`dessin optimize`, either method) or a failed row with the reason (`dessin batch`)."""

import json
from pathlib import Path

import pytest

from dessin.cli import main
from dessin.model.pose import load_pose
from dessin.optimize.feasibility import judged
from dessin.optimize.methods import optimize

INVALID = Path(__file__).parent / "data" / "invalid"


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, err


def _refused(capsys, out: Path, *argv) -> str:
    """``dessin ARGV -o OUT`` must exit 3 with one error line and write nothing."""
    code, err = _run(capsys, *argv, "-o", str(out))
    lines = [ln for ln in err.strip().splitlines() if "warning" not in ln]
    assert code == 3, err
    assert len(lines) == 1 and lines[0].startswith("dessin: error: ") and "no valid suggestion" in lines[0], err
    assert not out.exists()
    return lines[0]


@pytest.mark.parametrize("name, words", [
    ("ceiling", "foot_l and foot_r push against a ceiling, and nothing holds the body up"),
    ("wall_no_floor", "hand_l and hand_r push against a wall, and nothing holds the body up"),
    ("lying_on_side", " mm off its floor (at most 10)"),
])
def test_a_pose_nothing_can_hold_exits_3_naming_the_cause(tmp_path, capsys, name, words):
    line = _refused(capsys, tmp_path / "out.json", "optimize", str(INVALID / f"{name}.json"))
    assert words in line and str(INVALID / f"{name}.json") in line


def test_a_pose_without_contacts_is_refused_saying_nothing_holds_it():
    # the command refuses such a file as it reads it (exit 2); through the API the suggestion
    # is invalid with the reason (it raised an IndexError naming no contact)
    pose = load_pose("pose3")
    pose.contacts = []
    report = optimize(pose).report
    assert not report["valid"] and report["invalid_reason"].startswith("nothing holds the body up: the pose has no contacts")


def test_lying_on_the_side_names_how_far_the_foot_would_leave_its_floor():
    pose = load_pose(str(INVALID / "lying_on_side.json"))
    report = optimize(pose).report
    # feasible_after is all four checks: the force balance alone passes here (which foot drifts
    # and how far is where the search ends: foot_l 766 mm, foot_r 93 mm since colliding inputs
    # are pushed apart from each solution)
    physical = report["physical_after"]
    assert physical["residual_force_n"] <= 1.0 and physical["drift_m"] > 0.01
    assert report["feasible_after"] is False and report["valid"] is False
    foot = pose.contacts[physical["worst"]["drift_m"]].body
    assert f"{foot} is {1000 * physical['drift_m']:.0f} mm off its floor" in report["invalid_reason"]


def test_a_knee_at_400_degrees_ends_valid_or_refused(tmp_path, capsys):
    out = tmp_path / "out.json"
    code, err = _run(capsys, "optimize", str(INVALID / "knee_400.json"), "-o", str(out))
    assert code in (0, 3), err
    if code == 3:
        assert not out.exists()
        return
    report = json.loads(out.read_text())["report"]
    checks = judged(report["physical_after"])
    assert checks["feasible"] and report["feasible_after"] and report["valid"]
    assert report["objective_after"] <= report["objective_before"]


def test_the_paper_method_ending_above_its_input_exits_3(tmp_path, capsys):
    # seed 0 ends above pose2's objective at any budget (measured: 8790 -> 16664 at the full 50000
    # iterations, 47 s); 30 iterations keep the test short
    line = _refused(capsys, tmp_path / "out.json", "optimize", "pose2", "--method", "paper", "--seed", "0",
                    "--maxiter", "30")
    assert "the paper's CMA-ES (seed 0) ended where" in line and "try another --seed or --method fast" in line
    assert "its objective is above the input's (8790" in line


def test_a_valid_suggestion_exits_0_and_says_so(tmp_path, capsys):
    out = tmp_path / "out.json"
    code, err = _run(capsys, "optimize", "pose1", "-o", str(out))
    assert code == 0, err
    report = json.loads(out.read_text())["report"]
    assert report["valid"] and report["invalid_reason"] is None and report["feasible_after"]


def test_batch_fails_the_invalid_row_with_its_reason(tmp_path, capsys):
    code, err = _run(capsys, "batch", "pose1", str(INVALID / "ceiling.json"), "-o", str(tmp_path / "out"),
                     "--workers", "1")
    assert code == 1
    failed = [ln for ln in err.splitlines() if ln.startswith("dessin: failed:")]
    assert len(failed) == 1 and "ceiling.json" in failed[0] and "push against a ceiling" in failed[0], err
    rows = json.loads((tmp_path / "out" / "summary.json").read_text())["rows"]
    assert [(Path(r["input"]).name, r["status"]) for r in rows] == [("pose1", "ok"), ("ceiling.json", "failed")]
    assert "nothing holds the body up" in rows[1]["error"]
    assert rows[0]["feasible"] is True
    assert sorted(p.name for p in (tmp_path / "out").glob("*.json") if not p.name.startswith("summary")) == ["pose1.json"]
