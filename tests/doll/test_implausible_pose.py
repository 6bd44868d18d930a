"""The loop refuses a pose no body takes: a doll file whose directions are reversed on some
servos (what a calibration done wrong gives) makes `dessin run --once` stop after the press,
nothing moved, torque off, one line naming `dessin calibrate check`, exit 3."""

import re

import pytest

from dessin.doll.description import load_doll
from dessin.doll.plausible import ImplausiblePose, refuse, rules, suggestion_problem

from procs import read_history, run_process

DOLL = load_doll()
REVERSED = ("knee", "elbow", "hip")


def reversed_doll(tmp_path):
    """The reference doll file with every knee, elbow and hip servo's direction flipped."""
    blocks = DOLL.path.read_text().split("[[servo]]")
    for k, block in enumerate(blocks[1:], 1):
        if re.search(rf'joint = "({"|".join(REVERSED)})_', block):
            blocks[k] = re.sub(r"direction = (-?)1", lambda m: "direction = " + ("1" if m.group(1) else "-1"), block, count=1)
    path = tmp_path / "reversed.toml"
    path.write_text("[[servo]]".join(blocks))
    return path


@pytest.mark.parametrize("scenario", ["pose3", "pose5"])
def test_a_reversed_calibration_moves_nothing_and_says_so(tmp_path, sim, scenario):
    path = reversed_doll(tmp_path)
    flipped = [s.id for s, r in zip(DOLL.servos, load_doll(path).servos) if s.direction != r.direction]
    assert len(flipped) == 10
    sim.send(f"pose {scenario}")
    before = {s["id"]: s["present"] for s in sim.send("state")["servos"] if s["id"] in DOLL.ids}
    p, out, err = run_process(tmp_path, "run", "--once", "--port", sim.port, "--doll", str(path), "--scene", scenario)
    err.wait_for("press the button", timeout=120)
    sim.send("press")
    assert p.wait(timeout=120) == 3
    lines = [line for line in err.rest().splitlines() if line.startswith("dessin:")]
    assert len(lines) == 1 and "calibration looks wrong" in lines[0] and "`dessin calibrate check`" in lines[0], lines
    assert "nothing moved" in lines[0] and "torque is off" in lines[0]
    servos = {s["id"]: s for s in sim.send("state")["servos"] if s["id"] in DOLL.ids}
    assert not any(s["torque"] for s in servos.values())
    assert all(abs(servos[i]["present"] - before[i]) <= 2 for i in DOLL.ids)  # nothing moved
    assert all(abs(servos[i]["goal"] - servos[i]["present"]) <= 2 or not servos[i]["torque"] for i in DOLL.ids)
    assert [h["kind"] for h in read_history(tmp_path)] == ["captured"]  # no suggestion was made to move to


def test_an_objective_no_body_pose_has_is_refused():
    """The rule on the optimizer's report: above the cap it is no body pose (a suggestion worse than
    a body pose is the optimizer's own verdict, test_refused_suggestion); below, it passes."""
    cap = rules()["pose"]["objective_max"]
    assert suggestion_problem({"objective_before": 1.4e9, "objective_after": 1.0e3}) is None  # pose5's own
    assert "no body pose" in suggestion_problem({"objective_before": cap * 10, "objective_after": 1.0})
    assert isinstance(refuse("x"), ImplausiblePose) and "`dessin calibrate check`" in str(refuse("x"))
