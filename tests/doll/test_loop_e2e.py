"""The whole loop: `dessin run --once` against `dessin sim`, two processes, the pty between them."""


import numpy as np

from dessin.doll.description import load_doll
from dessin.doll.servo_angles import ServoMap
from dessin.doll.ticks import Ticks

from procs import read_history, run_process


def test_run_once_moves_the_doll_to_the_suggestion(tmp_path, sim):
    doll = load_doll()
    assert sim.send("pose pose3")["posed"] == doll.ids
    p, out, err = run_process(tmp_path, "run", "--once", "--port", sim.port, "--scene", "pose3")
    err.wait_for("press the button")
    assert sim.send("press")["event"] == "pressed"
    err.wait_for("holding the suggested pose", timeout=120)

    state = sim.send("state")
    servos = {s["id"]: s for s in state["servos"]}
    assert all(servos[i]["torque"] == 1 for i in doll.ids)
    assert servos[doll.button_id]["led_mode"] == 3  # done
    hist = read_history(tmp_path)
    assert [h["kind"] for h in hist] == ["captured", "suggested"]
    # The doll stands in the suggested pose: every joint within 2 degrees.
    smap, ticks = ServoMap(doll), Ticks(doll)
    suggested = hist[1]["pose"]["joints"]
    names = doll.model.joint_names
    goal = np.deg2rad([suggested.get(n, [0, 0, 0]) for n in names])
    q_goal = smap.servos_from_joints(goal)
    q_now = ticks.angles([servos[i]["present"] for i in doll.ids])
    assert np.rad2deg(np.abs(q_now - q_goal)).max() < 2.0
    now = np.deg2rad([state["pose"]["joints"][n] for n in names])
    for joint, idx in doll.chains.items():
        j = names.index(joint)
        from dessin.model.rotation import matrix_from_euler_zxy
        r = matrix_from_euler_zxy(now[j]).T @ matrix_from_euler_zxy(goal[j])
        assert np.rad2deg(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))) < 2.0, joint
    # The suggestion is not the captured pose (the optimizer did something).
    captured = np.deg2rad([hist[0]["pose"]["joints"].get(n, [0, 0, 0]) for n in names])
    assert np.rad2deg(np.abs(captured - goal)).max() > 2.0

    # The hand cannot bend joints that hold torque: `pose` leaves them alone.
    assert sim.send("pose pose1") == {"event": "posed", "posed": [], "held": doll.ids}

    assert sim.send("press")["event"] == "pressed"  # release
    assert p.wait(timeout=30) == 0, err.rest()
    report = out.rest()
    assert "press -> first motion" in report and "arrival error" in report and "joint-torque" in report
    state = sim.send("state")
    assert all(s["torque"] == 0 for s in state["servos"] if s["id"] in doll.ids)
    assert {s["id"]: s for s in state["servos"]}[doll.button_id]["led_mode"] == 1  # idle again


def test_the_loop_goes_round_until_ctrl_c(tmp_path, sim):
    import signal

    p, out, err = run_process(tmp_path, "run", "--port", sim.port, "--scene", "standing")
    for k, scenario in enumerate(("pose3", "pose6")):
        err.wait_for("press the button")
        assert sim.send(f"pose {scenario}")["held"] == []  # released: the hand can pose it again
        sim.send("press")
        err.wait_for("holding the suggested pose", timeout=120)
        sim.send("press")
    err.wait_for("press the button")
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=30) == 130
    assert [h["kind"] for h in read_history(tmp_path)] == ["captured", "suggested"] * 2
    assert all(s["torque"] == 0 for s in sim.send("state")["servos"] if "present" in s)


def test_run_once_lands_within_2_degrees_behind_a_16_ms_usb_latency(tmp_path):
    """A U2D2 at Linux's default latency timer: every reply waits up to 16 ms; the loop still lands."""
    from dessin.model.rotation import matrix_from_euler_zxy

    from procs import Sim

    doll = load_doll()
    s = Sim(tmp_path, "--usb-latency-ms", "16")
    try:
        s.send("pose pose5")
        p, out, err = run_process(tmp_path, "run", "--once", "--port", s.port, "--scene", "pose5")
        err.wait_for("press the button", timeout=120)
        s.send("press")
        err.wait_for("holding the suggested pose", timeout=180)
        state = s.send("state")
        s.send("press")
        assert p.wait(timeout=60) == 0, err.rest()
    finally:
        s.close()
    report = out.rest()
    errors = dict(part.rsplit(" ", 1) for part in report.split("arrival error (deg): ")[1].splitlines()[0].split(", "))
    assert set(errors) == set(doll.chains) and max(map(float, errors.values())) < 2.0, report
    # The simulator's own reading of its pose agrees: every joint within 2 degrees of the suggestion.
    suggested = read_history(tmp_path)[1]["pose"]["joints"]
    for joint in doll.chains:
        r = matrix_from_euler_zxy(np.deg2rad(state["pose"]["joints"][joint])).T @ matrix_from_euler_zxy(np.deg2rad(suggested[joint]))
        assert np.rad2deg(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))) < 2.0, joint


def test_a_double_press_takes_the_next_alternative_and_a_single_press_releases(tmp_path, sim):
    doll = load_doll()
    sim.send("pose pose2")
    p, out, err = run_process(tmp_path, "run", "--once", "--port", sim.port, "--scene", "pose2")
    err.wait_for("press the button")
    sim.send("press")
    err.wait_for("twice quickly for the next alternative", timeout=120)
    sim.send("press")
    sim.send("press")  # the second within 0.6 s of the first: a double press
    err.wait_for("alternative 2 of", timeout=180)
    state = sim.send("state")
    assert all(s["torque"] == 1 for s in state["servos"] if s["id"] in doll.ids)
    hist = read_history(tmp_path)
    assert [h["kind"] for h in hist] == ["captured", "suggested", "suggested"]
    assert hist[2]["alternative"] == 2
    smap, ticks, names = ServoMap(doll), Ticks(doll), doll.model.joint_names
    goals = [smap.servos_from_joints(np.deg2rad([h["pose"]["joints"].get(n, [0, 0, 0]) for n in names])) for h in hist[1:]]
    assert np.rad2deg(np.abs(goals[0] - goals[1])).max() >= 15.0, "the alternative is another pose"
    q_now = ticks.angles([{s["id"]: s for s in state["servos"]}[i]["present"] for i in doll.ids])
    assert np.rad2deg(np.abs(q_now - goals[1])).max() < 2.0, "the doll stands in the second alternative"

    sim.send("press")  # a single press releases
    assert p.wait(timeout=60) == 0, err.rest()
    assert all(s["torque"] == 0 for s in sim.send("state")["servos"] if s["id"] in doll.ids)
    assert len(read_history(tmp_path)) == 3
