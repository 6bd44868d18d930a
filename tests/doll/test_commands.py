"""`dessin read`, `scan`, `history`, `demo`, Ctrl-C mid-move, the Enter key without a board, fresh reads."""

import json
import os
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from dessin.doll.bus import DollFault, find_port, open_doll_bus
from dessin.doll.description import load_doll
from dessin.errors import UserError
from dessin.doll.link import DollLink
from dessin.model.pose import load_pose
from dessin.doll.simulated import SimDoll

from procs import DESSIN, Sim, env, history_path, run_process
from waiting import wait_for

DOLL = load_doll()
DATA = Path(__file__).parent / "data"


def test_read_prints_the_posed_doll(tmp_path, sim):
    sim.send("pose pose4")
    p, out, err = run_process(tmp_path, "read", "--port", sim.port, "--scene", "standing")
    assert p.wait(timeout=60) == 0, err.rest()
    pose = json.loads(out.rest())
    assert pose["format"] == "dessin.pose/1" and [c["body"] for c in pose["contacts"]] == ["foot_l", "foot_r"]
    state = sim.send("state")["pose"]["joints"]
    for joint in DOLL.chains:
        assert np.allclose(pose["joints"][joint], state[joint], atol=0.2), joint
    # Close to the scenario itself (the doll's reachable version of it).
    want = load_pose("pose4").joints
    got = np.deg2rad([pose["joints"][n] for n in DOLL.model.joint_names])
    for joint in ("elbow_l", "knee_r", "shoulder_r"):
        j = DOLL.model.joint_index(joint)
        assert np.rad2deg(np.abs(got[j] - want[j])).max() < 3.0, joint


def test_scan_lists_every_device(tmp_path, sim):
    p, out, err = run_process(tmp_path, "scan", "--port", sim.port, "--max-id", "110")
    assert p.wait(timeout=120) == 0, err.rest()
    lines = out.rest().splitlines()
    assert len(lines) == 27 and "XL330-M288" in lines[0] and lines[-1].split()[:2] == ["100", "button"]
    assert err.rest() == ""  # no terminal: nothing but results (and an error would be its one line)


def test_scan_on_a_terminal_is_not_silent_for_the_seconds_it_takes(tmp_path, sim):
    import pty

    leader, follower = pty.openpty()  # stderr a terminal, as a person running it has
    p = subprocess.Popen(DESSIN + ["scan", "--port", sim.port, "--max-id", "110"], stdin=subprocess.DEVNULL,
                         stdout=subprocess.PIPE, stderr=follower, env=env(tmp_path))
    os.close(follower)
    assert p.wait(timeout=120) == 0
    text = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the terminal's other side is closed: everything is read
            break
        if not chunk:
            break
        text += chunk
    os.close(leader)
    assert text.decode().splitlines() == [
        "scan: IDs 0-63 pinged at 1000000 bps, 26 answered", "scan: IDs 0-110 pinged at 1000000 bps, 27 answered",
        "scan: 2 broadcast pings for late replies"]


def test_history_lists_and_sends_back(tmp_path, sim):
    from dessin.doll.history import History
    h = History(history_path(tmp_path))
    h.append("captured", load_pose("pose3"))
    p, out, err = run_process(tmp_path, "history")
    assert p.wait(timeout=30) == 0 and "captured" in out.rest()
    p, out, err = run_process(tmp_path, "history", "--send", "1", "--port", sim.port)
    err.wait_for("press Enter to release", timeout=60)
    state = sim.send("state")
    assert all(s["torque"] == 1 for s in state["servos"] if s["id"] in DOLL.ids)
    want = load_pose("pose3").joints
    for joint in ("elbow_r", "knee_l"):
        j = DOLL.model.joint_index(joint)
        assert np.allclose(state["pose"]["joints"][joint], np.rad2deg(want[j]), atol=2.0)
    p.stdin.write("\n")
    p.stdin.flush()
    assert p.wait(timeout=30) == 0
    assert all(s["torque"] == 0 for s in sim.send("state")["servos"] if s["id"] in DOLL.ids)
    # The arrival errors come under a heading that says what they are, one row per driven joint.
    lines = out.rest().splitlines()
    assert lines[0] == "moved to history entry 1; arrival error, degrees from the goal:"
    assert lines[1].split() == ["joint", "error"]
    rows = [line.split() for line in lines[2:2 + len(DOLL.chains)]]  # then what was clamped (test_history_clamped)
    assert [r[0] for r in rows] == list(DOLL.chains) and all(r[2] == "deg" and float(r[1]) < 2.0 for r in rows)


def test_ctrl_c_mid_move_leaves_torque_off(tmp_path, sim):
    sim.send("pose pose5")
    p, out, err = run_process(tmp_path, "run", "--once", "--port", sim.port, "--scene", "pose5")
    err.wait_for("press the button")
    sim.send("press")
    wait_for(lambda: any(s.get("torque") for s in sim.send("state")["servos"]),  # held, about to move
             "torque on after the press")
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=60) == 130
    # The run's last act is the torque-off Sync Write (no reply); the simulator answers `state`
    # on its control thread, which on a loaded machine can run before the pty thread has read
    # those bytes: wait for torque off (it must come, from bytes already sent), not a moment.
    wait_for(lambda: not any(s["torque"] for s in sim.send("state")["servos"] if s["id"] in DOLL.ids),
             "torque off after the run exited")
    assert "Traceback" not in err.rest()


def test_enter_key_when_there_is_no_board(tmp_path):
    text = DOLL.path.read_text().replace("[button]\nid = 100\n", "")
    path = tmp_path / "no_board.toml"
    path.write_text(text)
    s = Sim(tmp_path, "--doll", str(path))
    try:
        s.send("pose pose6")
        p, out, err = run_process(tmp_path, "run", "--once", "--port", s.port, "--doll", str(path), "--scene", "pose6")
        err.wait_for("(Enter)")
        p.stdin.write("\n")
        p.stdin.flush()
        err.wait_for("holding the suggested pose", timeout=120)
        p.stdin.write("\n")
        p.stdin.flush()
        assert p.wait(timeout=30) == 0, err.rest()
    finally:
        s.close()


def test_reads_are_never_stale(tmp_path):
    """Under lost replies, a reading is the servo's present position or an error, never an old value."""
    with SimDoll(DOLL) as sim:
        bus = open_doll_bus(sim.port, DOLL)
        link = DollLink(bus, DOLL)
        sim.bus.fault("drop", 0.3, 5)
        rng = np.random.default_rng(2)
        for k in range(15):
            ticks = rng.integers(1500, 2600, len(DOLL.servos))
            for s, t in zip(DOLL.servos, ticks):
                sim.servo(s.id).set_present_ticks(int(t))
            assert np.array_equal(link.read().ticks, ticks)
        assert bus.stats["retries"] > 0  # the fault did bite
        sim.bus.fault("missing", 4)
        with pytest.raises(DollFault, match=r"lost servo 4 \(neck, Y\)"):
            link.read()
        bus.close()


@pytest.mark.parametrize("faults, reads", [
    ([("delay", 0.06, 0.3, 5)], 200),
    ([("delay", 0.06, 0.3, 6), ("drop", 0.05), ("corrupt", 0.01, 6, "both")], 60),
], ids=["late", "late+lost+corrupt"])
@pytest.mark.slow
def test_reads_are_never_stale_under_late_replies(faults, reads):
    """30 % of replies come 60 ms late, after their request timed out (with lost and corrupted
    bytes too): the pose changed before each read, every one returns the pose of its own time
    (the bus settles the line)."""
    doll = load_doll(DATA / "mixed_doll.toml")  # 3 servos: 200 reads in seconds, not minutes
    with SimDoll(doll, seed=5) as sim:
        bus = open_doll_bus(sim.port, doll)
        link = DollLink(bus, doll)
        for fault in faults:
            sim.bus.fault(*fault)
        rng = np.random.default_rng(5)
        stale = []
        for k in range(reads):
            ticks = rng.integers(1500, 2600, len(doll.servos))
            for s, t in zip(doll.servos, ticks):
                sim.servo(s.id).set_present_ticks(int(t))
            got = link.read().ticks
            if not np.array_equal(got, ticks):
                stale.append(k)
        assert bus.stats["retries"] > reads // 4  # replies did miss their timeouts
        assert stale == []
        bus.close()


def test_port_autodetection_without_a_u2d2():
    with pytest.raises(UserError, match="no U2D2 found \\(USB 0403:6014\\)"):
        find_port(None)
    with pytest.raises(UserError, match="--port /dev/nonexistent"):
        find_port("/dev/nonexistent")


def test_demo_runs_the_loop_and_writes_its_report(tmp_path):
    p, out, err = run_process(tmp_path, "demo", "--scenario", "pose2", "--out", str(tmp_path / "demo"))
    assert p.wait(timeout=180) == 0, err.rest()
    text = out.rest()
    assert "press -> first motion" in text and "joint-torque reduction" in text and "objective T+D+Q" in text
    report = json.loads((tmp_path / "demo" / "report.json").read_text())
    assert max(report["arrival_error_deg"].values()) < 2.0
    assert report["torque_reduction_pct"] > 0 and report["read_back_hz"] > 0
    # Gravity loads the doll: the servos hold the suggestion with current, all under the cap.
    held = report["hold_current_ma"]
    assert len(held) == len(DOLL.servos) and 0 < max(held.values()) < report["goal_current_cap_ma"]
    assert "holding current: worst servo" in text
    kinds = [json.loads(x)["kind"] for x in (tmp_path / "demo" / "history.jsonl").read_text().splitlines()]
    assert kinds == ["captured", "suggested"]


def test_sim_link_and_a_mixed_model_doll(tmp_path):
    """Another doll is another file: XL430 + XL330, other axes, no board, over `dessin sim --link`."""
    path = DATA / "mixed_doll.toml"
    link_path = tmp_path / "doll-port"
    s = Sim(tmp_path, "--doll", str(path), "--link", str(link_path))
    try:
        assert s.ready["link"] == str(link_path)
        doll = load_doll(path)
        from dessin.doll.history import History
        from dessin.model.pose import Pose
        goal = Pose.zero()
        m = doll.model
        goal.joints[m.joint_index("shoulder_r")] = np.deg2rad([20, -35, 0])
        goal.joints[m.joint_index("elbow_r")] = np.deg2rad([0, 0, -70])
        History(history_path(tmp_path)).append("suggested", goal)
        p, out, err = run_process(tmp_path, "history", "--send", "1", "--port", str(link_path), "--doll", str(path))
        err.wait_for("press Enter to release", timeout=60)
        state = s.send("state")
        j = state["pose"]["joints"]
        assert np.allclose(j["shoulder_r"], [20, -35, 0], atol=1.0) and np.allclose(j["elbow_r"], [0, 0, -70], atol=1.0)
        p.stdin.write("\n")
        p.stdin.flush()
        assert p.wait(timeout=30) == 0, err.rest()
    finally:
        s.close()


def test_calibrate_check_agrees_on_a_fresh_sim(tmp_path, sim):
    # The simulated doll holds the EEPROM limits a calibrated physical doll would.
    p, out, err = run_process(tmp_path, "calibrate", "check", "--port", sim.port)
    assert p.wait(timeout=60) == 0, out.rest() + err.rest()
    assert "agrees with its file" in out.rest()


def test_scan_finds_devices_that_answer_late():
    # A loaded bus: a third of the replies come later than a single ping waits.
    from dessin.doll.bus import Bus, scan
    with SimDoll(seed=3) as sim:
        sim.bus.fault("delay", 0.06, 0.3, 3)
        with Bus(sim.port, DOLL.baud_rate, retries=2) as bus:
            found = scan(bus, range(0, 111))
    assert sorted(found) == sorted(DOLL.ids + [DOLL.button_id])



def test_sim_factory_starts_every_servo_off_the_bus_and_plugs_them_as_shipped(tmp_path):
    from dessin.doll.bus import Bus, scan
    s = Sim(tmp_path, "--factory")
    try:
        with Bus(s.port, 57600, retries=0) as bus:
            assert scan(bus, range(0, 3)) == {}  # still in the box
            assert s.send("plug") == {"event": "plugged", "slot": 1, "model": "XL330-M288", "id": 1, "left": 26}
            assert scan(bus, range(0, 3)) == {1: 1200}  # as shipped: ID 1 at 57600
        with Bus(s.port, DOLL.baud_rate, retries=0) as bus:
            assert scan(bus, range(0, 3)) == {}  # and deaf at the doll's 1 Mbps
        state = s.send("state")
        assert [d["id"] for d in state["servos"]] == [1]
        assert set(state["pose"]["joints"]) >= {"abdomen", "knee_l"}  # the hand poses unplugged servos too
    finally:
        s.close()


def _sim_refuses(tmp_path, link) -> str:
    p, out, err = run_process(tmp_path, "sim", "--link", str(link))
    p.stdin.close()
    assert p.wait(timeout=60) == 2
    msg = err.rest()
    assert msg.count("\n") == 1 and "Traceback" not in msg and str(link) in msg, msg
    return msg


def test_sim_link_never_replaces_a_file_it_did_not_make(tmp_path):
    mine = tmp_path / "notes.txt"
    mine.write_text("my notes")
    assert "remove it or choose another path" in _sim_refuses(tmp_path, mine)
    assert mine.read_text() == "my notes"
    foreign = tmp_path / "u2d2"
    foreign.symlink_to("/dev/null")  # the user's own link
    _sim_refuses(tmp_path, foreign)
    assert os.readlink(foreign) == "/dev/null"


def test_sim_link_held_by_a_running_sim_is_refused_and_kept(tmp_path):
    link = tmp_path / "doll"
    first = Sim(tmp_path, "--link", str(link))
    try:
        assert "a running simulator" in _sim_refuses(tmp_path, link)
        assert os.readlink(link) == first.port  # the second one left it alone, and exited
        from dessin.doll.bus import Bus
        with Bus(str(link), DOLL.baud_rate, retries=1) as bus:
            assert bus.ping(1) == 1200  # still the first sim's doll
    finally:
        first.close()
    assert not link.is_symlink()  # its maker removed it on exit
    second = Sim(tmp_path, "--link", str(link))  # free again
    second.close()


def test_sim_replaces_the_link_a_killed_sim_left(tmp_path):
    link = tmp_path / "doll"
    killed = Sim(tmp_path, "--link", str(link))
    killed.p.kill()
    killed.p.wait(timeout=10)
    assert link.is_symlink()  # SIGKILL: no chance to clean up
    again = Sim(tmp_path, "--link", str(link))
    try:
        assert os.readlink(link) == again.port
    finally:
        again.close()


def test_sim_link_to_a_folder_or_into_a_missing_folder_is_one_error_line(tmp_path):
    assert "is a folder" in _sim_refuses(tmp_path, tmp_path)
    assert "does not exist" in _sim_refuses(tmp_path, tmp_path / "missing" / "doll")


def test_sim_help_and_guides_name_every_control_command(tmp_path):
    """The control channel takes plain-text commands: the help, sim/README.md and the doll's guide
    (docs/doll.md, the simulated doll) list every one."""
    from dxlsim import Bus
    from dxlsim.control import ControlChannel

    commands = set(ControlChannel(Bus(), None).commands) | {"pose", "quit"}  # dessin sim adds pose
    p, out, err = run_process(tmp_path, "sim", "--help")
    assert p.wait(timeout=60) == 0
    help_text = " ".join(out.rest().split())
    assert "JSON-lines" not in help_text and "plain-text commands on stdin" in help_text
    root = Path(__file__).resolve().parents[2]
    sim_readme, readme = (root / "sim" / "README.md").read_text(), (root / "docs" / "doll.md").read_text()
    for name in commands:
        assert f"{name}" in help_text.split("sim/README.md")[0], name
        assert f"| `{name}" in sim_readme, name
        assert f"`{name}" in readme, name
    for kind in ("corrupt", "drop", "delay", "missing", "model", "duplicate", "hwerror", "supply", "clear"):
        assert f"| `{kind}" in sim_readme and f"`{kind}`" in readme, kind
