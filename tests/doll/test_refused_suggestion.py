"""The doll loop with no valid suggestion: `dessin run --once` against `dessin sim` (two processes,
the pty between them). The doll keeps holding the captured pose, the loop says why, nothing but the
capture is recorded, and the next press releases it."""

from pathlib import Path

import numpy as np

from dessin.doll.description import load_doll
from dessin.doll.ticks import Ticks

from procs import read_history, run_process

CEILING = Path(__file__).parents[1] / "data" / "invalid" / "ceiling.json"


def test_the_doll_holds_the_captured_pose_and_says_why(tmp_path, sim):
    doll = load_doll()
    assert sim.send("pose pose3")["posed"] == doll.ids
    before = {s["id"]: s["present"] for s in sim.send("state")["servos"] if s["id"] in doll.ids}
    p, out, err = run_process(tmp_path, "run", "--once", "--port", sim.port, "--scene", str(CEILING))
    err.wait_for("press the button")
    assert sim.send("press")["event"] == "pressed"
    line = err.wait_for("holding the captured pose", timeout=120)
    assert "no valid suggestion" in line and "push against a ceiling" in line, line

    servos = {s["id"]: s for s in sim.send("state")["servos"]}
    assert all(servos[i]["torque"] == 1 for i in doll.ids)  # held, not released
    # where it was captured: within 2 degrees (what gravity bends a held servo; a move is far more)
    moved = Ticks(doll).angles([servos[i]["present"] for i in doll.ids]) - Ticks(doll).angles([before[i] for i in doll.ids])
    assert np.rad2deg(np.abs(moved)).max() < 2.0
    assert [h["kind"] for h in read_history(tmp_path)] == ["captured"]

    assert sim.send("press")["event"] == "pressed"  # release
    assert p.wait(timeout=30) == 0, err.rest()
    servos = {s["id"]: s for s in sim.send("state")["servos"]}
    assert all(servos[i]["torque"] == 0 for i in doll.ids)
