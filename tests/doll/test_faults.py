"""Each fault ends in the documented behaviour, with the history intact.

| fault | behaviour |
|---|---|
| 5 % of reply bytes corrupted | reads retried (fresh data only), the loop completes, every joint within 2 degrees |
| a servo missing or of the wrong model at start | exit 2 before any motion, one line naming every missing or wrong servo with its joint |
| a servo lost mid-run | torque off, exit 3, "lost servo N (joint, AXIS)" |
| an overload (hardware error) | torque off, exit 3, "overload on servo N (joint, AXIS)" |
| a blocked joint | it stalls at the Goal Current cap; exit 3 naming the joint (did not arrive, or the overload it trips), torque off |
"""

import json
import time

import pytest

from dessin.doll.bus import DollFault
from dessin.doll.description import load_doll
from dessin.model.pose import Pose

from procs import history_path, read_history, run_process
from waiting import wait_for

DOLL = load_doll()


def _waitread_history(tmp_path, n):
    wait_for(lambda: len(read_history(tmp_path)) >= n, "the history grows")


def _torque_all_off(sim):
    servos = sim.send("state")["servos"]
    return all(s["torque"] == 0 for s in servos if s["id"] in DOLL.ids and s.get("powered", True))


def _start_run(tmp_path, sim, *extra):
    p, out, err = run_process(tmp_path, "run", "--once", "--port", sim.port, "--scene", "standing", *extra)
    err.wait_for("press the button")
    return p, out, err


@pytest.mark.slow
def test_corrupted_bytes_the_loop_still_completes(tmp_path, sim):
    sim.send("pose pose3")
    assert sim.send("fault corrupt 0.05 7")["event"] == "fault"
    p, out, err = _start_run(tmp_path, sim)
    sim.send("press")
    err.wait_for("holding the suggested pose", timeout=300)
    sim.send("fault clear")
    sim.send("press")
    assert p.wait(timeout=60) == 0, err.rest()
    report = out.rest()
    errors = [float(x.split()[-1]) for x in report.split("arrival error (deg): ")[1].splitlines()[0].split(", ")]
    assert len(errors) == len(DOLL.chains) and max(errors) < 2.0
    assert [h["kind"] for h in read_history(tmp_path)] == ["captured", "suggested"]


def test_missing_servo_at_start_is_named_before_any_motion(tmp_path, sim):
    sim.send("fault missing 7")
    sim.send("fault missing 18")
    sim.send("fault model 21 1060")
    p, out, err = run_process(tmp_path, "run", "--once", "--port", sim.port)
    assert p.wait(timeout=60) == 2
    msg = err.rest()
    assert msg.count("\n") == 1 and "Traceback" not in msg
    assert "servo 7 (shoulder_l, Y) does not answer" in msg and "servo 18 (knee_l, Y) does not answer" in msg
    assert "servo 21 (hip_r, Y) is an XL430-W250, expected XL330-M288" in msg
    assert read_history(tmp_path) == []


@pytest.mark.parametrize(
    "fault, words",
    [("missing 12", ["lost servo 12 (shoulder_r, X)"]), ("hwerror 9", ["overload on servo 9 (shoulder_l, Z)"])],
)
def test_fault_mid_run_turns_torque_off_and_exits_3(tmp_path, sim, fault, words):
    sim.send("pose pose1")
    p, out, err = _start_run(tmp_path, sim)
    sim.send("press")
    _waitread_history(tmp_path, 1)  # captured: the optimizer is running
    sim.send(f"fault {fault}")
    assert p.wait(timeout=120) == 3, err.rest()
    msg = err.rest()
    for w in words:
        assert w in msg
    assert "torque is off" in msg and "Traceback" not in msg
    assert _torque_all_off(sim)
    board = [s for s in sim.send("state")["servos"] if s["id"] == DOLL.button_id][0]
    assert board["led_mode"] == 4  # error
    hist = read_history(tmp_path)
    assert [h["kind"] for h in hist][:1] == ["captured"] and len(hist) <= 2


def test_an_overload_that_latched_before_the_move_is_named_by_the_torque_on(rig):
    """A servo whose overload latched while the optimizer ran refuses Torque Enable (the shutdown
    holds until a reboot): the move's torque-on names the overload, not only the write that did
    not take (on a loaded machine the test above injected its fault there)."""
    sim, link = rig
    sim.servo(9).shutdown(0x20)
    with pytest.raises(DollFault, match=r"^overload on servo 9 \(shoulder_l, Z\)$"):
        link.torque(True)


def test_blocked_joint_is_named_and_released(tmp_path, sim):
    sim.send("pose pose3")
    # Send the doll back to a recorded zero pose, with an obstacle half way on the servo that moves most.
    history = history_path(tmp_path)
    history.parent.mkdir(parents=True, exist_ok=True)
    record = {"time": "2026-12-12T10:00:00+00:00", "kind": "suggested", "pose": Pose.zero().to_dict()}
    history.write_text(json.dumps(record) + "\n")
    present = {s["id"]: s["present"] for s in sim.send("state")["servos"] if s["id"] in DOLL.ids}
    sid = max(DOLL.ids, key=lambda i: abs(present[i] - DOLL.servo(i).zero_ticks))
    assert abs(present[sid] - DOLL.servo(sid).zero_ticks) > 100
    sim.send(f"block {sid} {(present[sid] + DOLL.servo(sid).zero_ticks) // 2}")
    p, out, err = run_process(tmp_path, "history", "--send", "1", "--port", sim.port)
    assert p.wait(timeout=60) == 3, err.rest()
    msg = err.rest()
    s = DOLL.servo(sid)
    assert s.label in msg and ("did not arrive" in msg or "overload" in msg)
    assert _torque_all_off(sim)
    assert len(read_history(tmp_path)) == 1


def _one_cycle_errors(faults: bool) -> tuple[dict[str, float], int]:
    import tempfile
    from pathlib import Path

    from dessin.model import scene as doll_scene
    from dessin.doll.history import History
    from dessin.doll.session import CycleReport, Session
    from procs import connected

    with connected("pose3") as (sim, link):
        if faults:
            sim.bus.fault("corrupt", 0.01, 7, "both")
            sim.bus.fault("drop", 0.03, 7)
        with tempfile.TemporaryDirectory() as d:
            session = Session(link, History(Path(d) / "h.jsonl"), doll_scene.resolve("pose3"), log=lambda m: None)
            report = session.cycle(CycleReport(), time.perf_counter())
        sim.bus.fault("clear")
        assert report.move.ok
        return report.move.joint_error_deg, link.bus.stats["retries"]


def test_corrupt_bytes_and_lost_replies_cost_at_most_a_tick_of_arrival():
    """1 % of bytes flipped both ways and 3 % of replies lost: the doll lands where a clean bus lands it
    (the servos' sag under load is the same either way), within 0.11 degrees per joint."""
    clean, _ = _one_cycle_errors(False)
    faulty, retries = _one_cycle_errors(True)
    assert retries > 10  # the faults did bite
    assert max(abs(faulty[j] - clean[j]) for j in clean) <= 0.11
    assert max(faulty.values()) < 2.0
