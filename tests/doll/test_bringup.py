"""`dessin setup` and `dessin doctor` against `dessin sim --factory`: the real SDK over the pty."""

from dessin.doll.bus import Bus, item
from dessin.doll.description import load_doll

from procs import Sim, run_process

DOLL = load_doll()


def _walk(sim, tmp_path, plugs: int | None = None):
    """`dessin setup`: plug the next device and press Enter at each "connect" line; after
    ``plugs`` of them close the input. Returns (exit code, stdout, stderr)."""
    p, out, err = run_process(tmp_path, "setup", "--port", sim.port)
    n = 0
    while plugs is None or n < plugs:
        try:
            line = err.wait_for("connect", timeout=60)
        except AssertionError:
            break  # setup ended: no more requests
        n += 1
        assert "servo" in line or "button board" in line
        sim.send("plug")
        p.stdin.write("\n")
        p.stdin.flush()
    p.stdin.close()
    return p.wait(timeout=120), out.rest(), err.rest()


def _eeprom(port, baud, ids, name):
    address, size = item("XL330-M288", name)
    with Bus(port, baud) as bus:
        return bus.read_values(address, size, ids)[0]


def test_setup_brings_a_factory_doll_up_and_doctor_agrees(tmp_path):
    s = Sim(tmp_path, "--factory")
    try:
        # Three devices, then the user walks away: setup stops, nothing half-done.
        code, out, err = _walk(s, tmp_path, plugs=3)
        assert code == 2 and "run `dessin setup` again" in err and "Traceback" not in err
        first = DOLL.servos[0]
        assert f"{first.label}: writing to its EEPROM: return delay time 250 -> 0" in out
        # Resumed: the three are recognised, the rest are asked for one by one.
        code, out, err = _walk(s, tmp_path)
        assert code == 0, err[-2000:]
        assert out.count("already set up") == 3
        assert err.count("connect") == 27 - 3
        assert "connect servo 18 (knee_l, Y)" in err
        # Every servo answers at 1 Mbps with the doll's ID, Return Delay Time 0.
        assert _eeprom(s.port, DOLL.baud_rate, DOLL.ids, "return_delay_time") == {i: 0 for i in DOLL.ids}
        with Bus(s.port, 57600) as bus:
            assert bus.ping(1, tries=3) is None  # nothing left at the factory rate
        p, out, err = run_process(tmp_path, "doctor", "--port", s.port)
        code = p.wait(timeout=120)
        text = out.rest()
        assert code == 0, text + err.rest()
        assert "FAIL" not in text and "all well" in text
        # Servo 18 loses its power: doctor names it and fails.
        s.send("fault missing 18")
        p, out, err = run_process(tmp_path, "doctor", "--port", s.port)
        code = p.wait(timeout=120)
        text = out.rest()
        assert code == 1, text
        fails = [line for line in text.splitlines() if line.startswith("FAIL")]
        assert any("servo 18 (knee_l, Y) does not answer" in line for line in fails), text
    finally:
        s.close()


def test_setup_refuses_when_two_new_servos_answer(tmp_path):
    s = Sim(tmp_path, "--factory")
    try:
        s.send("plug")
        s.send("plug")  # two factory servos: both ID 1 at 57600
        s.send("pose pose3")  # the hand bends them: their Present Positions differ
        present = [d["present"] for d in s.send("state")["servos"]]
        assert present[0] != present[1]
        p, out, err = run_process(tmp_path, "setup", "--port", s.port)
        err.wait_for("connect servo 1 (abdomen, Y)")
        p.stdin.write("\n")
        p.stdin.flush()
        err.wait_for("connect servo 1 (abdomen, Y)")  # asked again
        p.stdin.close()
        assert p.wait(timeout=60) == 2
        text = out.rest()
        assert "more than one device answers as ID 1 at 57600 bps" in text and "writing" not in text
        state = s.send("state")["servos"]
        assert [d["id"] for d in state] == [1, 1]  # both untouched
    finally:
        s.close()


def test_doctor_without_a_port_cannot_run(tmp_path):
    p, out, err = run_process(tmp_path, "doctor")
    assert p.wait(timeout=60) == 2
    assert out.rest().splitlines() == ["FAIL  port: no U2D2 (USB 0403:6014) found: plug it in, or pass --port PORT"]


def test_doctor_names_a_hardware_error_and_reboot_clears_it(tmp_path, sim):
    sim.send("fault hwerror 7")
    p, out, err = run_process(tmp_path, "doctor", "--port", sim.port)
    assert p.wait(timeout=120) == 1
    line = next(x for x in out.rest().splitlines() if "hardware error" in x)
    assert line.startswith("FAIL") and "overload on servo 7 (shoulder_l, Y)" in line and "--reboot" in line
    p, out, err = run_process(tmp_path, "doctor", "--port", sim.port, "--reboot")
    p.wait(timeout=120)
    assert "ok    no hardware error latched (after a reboot)" in out.rest().splitlines()


def test_doctor_finds_two_servos_on_one_id(tmp_path, sim):
    sim.send("pose pose3")  # positions differ, as on a real doll
    sim.send("fault duplicate 9 10")  # servo 10 now answers as ID 9 too
    p, out, err = run_process(tmp_path, "doctor", "--port", sim.port)
    assert p.wait(timeout=120) == 1
    line = next(x for x in out.rest().splitlines() if x.startswith("FAIL  devices"))
    assert "servo 10 (elbow_l, Y) does not answer" in line and "two devices share ID 9" in line
    assert "Traceback" not in err.rest()


def test_setup_survives_lost_replies(tmp_path):
    """30 % of replies lost: an ID or baud-rate write whose status reply is lost has taken all the
    same, and the device is looked for where it should now be (not written again where it was)."""
    from pathlib import Path

    from dessin.doll.servo_setup import set_up
    from dessin.doll.simulated import SimDoll

    doll = load_doll(Path(__file__).parent / "data" / "mixed_doll.toml")  # 3 servos, no board
    with SimDoll(doll, factory=True, seed=4) as sim:
        sim.bus.fault("drop", 0.3, 4)
        asked = []

        def ask(line):
            k = line.split("]")[0]
            if k not in asked:  # a new device: plug it (asked again for the same one: it is there)
                asked.append(k)
                sim.bus.plug()
            return True

        said = []
        with Bus(sim.port, doll.baud_rate, retries=10) as bus:
            set_up(bus, doll, ask, said.append)
        sim.bus.fault("clear")
        assert len(asked) == 3
        with Bus(sim.port, doll.baud_rate) as bus:
            assert {i: bus.ping(i) for i in doll.ids} == {s.id: s.model_number for s in doll.servos}, said
