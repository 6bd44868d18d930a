"""`dessin history --send` names the joints whose goals it clamped to the calibrated limits."""

import numpy as np

from dessin.doll.description import load_doll
from dessin.doll.history import History
from dessin.model.pose import load_pose

from procs import history_path, run_process

DOLL = load_doll()


def test_history_send_names_the_clamped_joints(tmp_path, sim):
    pose = load_pose("pose3")
    knee = DOLL.model.joint_index("knee_l")
    servo = next(s for s in DOLL.servos if s.joint == "knee_l")
    pose.joints[knee] = [0.0, 0.0, servo.limits[1] + np.deg2rad(15)]  # 15 degrees past the doll's limit
    History(history_path(tmp_path)).append("captured", pose)
    p, out, err = run_process(tmp_path, "history", "--send", "1", "--port", sim.port)
    err.wait_for("press Enter to release", timeout=60)
    p.stdin.write("\n")
    p.stdin.flush()
    assert p.wait(timeout=30) == 0, err.rest()
    clamped = [line for line in out.rest().splitlines() if line.startswith("clamped to the limits")]
    assert len(clamped) == 1 and servo.label in clamped[0].split(": ", 1)[1].split("; ")
