"""`dessin setup` and `dessin doctor` against `dessin sim --factory`: the real SDK over the pty."""

import pytest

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


@pytest.mark.slow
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
        assert "unplug one of the servos you just connected" in text and "writing" not in text
        state = s.send("state")["servos"]
        assert [d["id"] for d in state] == [1, 1]  # both untouched
    finally:
        s.close()


def _enter(p):
    p.stdin.write("\n")
    p.stdin.flush()


def test_two_servos_plugged_at_one_prompt_keep_their_factory_id(tmp_path):
    """The issue's case: two servos plugged at the third prompt, identical as shipped (their ping
    replies and Present Positions the same bytes), got ID 3 both."""
    s = Sim(tmp_path, "--factory")
    try:
        p, out, err = run_process(tmp_path, "setup", "--port", s.port)
        for _ in range(2):
            err.wait_for("connect", timeout=60)
            s.send("plug")
            _enter(p)
        third = err.wait_for("connect", timeout=60)
        s.send("plug")
        s.send("plug")
        fresh = s.send("state")["servos"][2:]
        assert [d["id"] for d in fresh] == [1, 1] and fresh[0]["present"] == fresh[1]["present"]  # the same bytes
        _enter(p)
        assert err.wait_for("connect", timeout=120) == third  # asked again for the same servo
        p.stdin.close()
        assert p.wait(timeout=60) == 2
        text = out.rest()
        assert "unplug one of the servos you just connected" in text, text
        assert DOLL.servos[2].label + ": writing" not in text
        ids = [d["id"] for d in s.send("state")["servos"]]
        assert ids == [DOLL.servos[0].id, DOLL.servos[1].id, 1, 1]  # both kept their factory ID
        with Bus(s.port, 57600) as bus:  # and their factory settings (they still collide: read one by one)
            s.send("unplug 4")
            assert bus.read(1, *item("XL330-M288", "return_delay_time")) == 250
    finally:
        s.close()


def _differing_servo(sim, dxl_id=14):
    """A set-up doll whose servo ``dxl_id`` holds another Return Delay Time and Min Position Limit."""
    with Bus(sim.port, DOLL.baud_rate) as bus:
        bus.write(dxl_id, *item("XL330-M288", "torque_enable"), 0)
        bus.write(dxl_id, *item("XL330-M288", "return_delay_time"), 250)
        bus.write(dxl_id, *item("XL330-M288", "min_position_limit"), 10)


def test_setup_without_a_terminal_writes_no_eeprom_and_exits_2(tmp_path, sim):
    _differing_servo(sim)
    p, out, err = run_process(tmp_path, "setup", "--port", sim.port)
    p.stdin.close()  # no terminal, no answer
    assert p.wait(timeout=120) == 2
    lines = err.rest().strip().splitlines()
    assert len(lines) == 1 and "servo 14" in lines[0] and "Nothing was written" in lines[0], lines
    assert "writing" not in out.rest()
    assert _eeprom(sim.port, DOLL.baud_rate, [14], "return_delay_time") == {14: 250}
    assert _eeprom(sim.port, DOLL.baud_rate, [14], "min_position_limit") == {14: 10}


def test_setup_with_yes_puts_a_differing_servo_right(tmp_path, sim):
    _differing_servo(sim)
    p, out, err = run_process(tmp_path, "setup", "--port", sim.port, "--yes")
    p.stdin.close()
    assert p.wait(timeout=120) == 0, err.rest()
    assert "return delay time 250 -> 0" in out.rest()
    assert _eeprom(sim.port, DOLL.baud_rate, [14], "return_delay_time") == {14: 0}


def test_a_servo_unplugged_during_its_step_is_reported_as_unplugged(monkeypatch):
    from pathlib import Path

    from dessin.doll import servo_setup
    from dessin.doll.simulated import SimDoll

    doll = load_doll(Path(__file__).parent / "data" / "mixed_doll.toml")
    with SimDoll(doll, factory=True) as sim:
        search = servo_setup.find_new

        def found_then_unplugged(*args):
            result = search(*args)
            sim.bus.unplug(1)  # the user pulls the cable just after the search
            return result

        monkeypatch.setattr(servo_setup, "find_new", found_then_unplugged)
        asked, said = [], []

        def ask(line):
            asked.append(line)
            if len(asked) == 1:
                sim.bus.plug()
            return len(asked) == 1

        with Bus(sim.port, 57600) as bus, pytest.raises(EOFError):
            servo_setup.set_up(bus, doll, ask, said.append, lambda changes: False)
        assert len(said) == 1 and "stopped answering: it was unplugged or lost its power" in said[0], said
        assert sim.bus.doll_devices[0].id == 1  # nothing written


def test_doctor_without_a_port_cannot_run(tmp_path):
    p, out, err = run_process(tmp_path, "doctor")
    assert p.wait(timeout=60) == 2
    assert out.rest().splitlines() == ["FAIL  port: no U2D2 (USB 0403:6014) found: plug it in, or pass --port PORT"]


@pytest.mark.parametrize("kind", ["a regular file", "a folder", "a device that is no terminal"])
def test_doctor_refuses_a_port_that_is_not_a_serial_device(tmp_path, kind):
    port = {"a regular file": tmp_path / "ttyUSB0", "a folder": tmp_path, "a device that is no terminal": "/dev/null"}[kind]
    if kind == "a regular file":
        port.write_text("")
    p, out, err = run_process(tmp_path, "doctor", "--port", str(port))
    assert p.wait(timeout=60) == 2
    lines = out.rest().splitlines()
    assert lines == [f"FAIL  port {port}: {kind}, not a serial device: pass the U2D2's (e.g. /dev/ttyUSB0), "
                     "or leave --port out to find it"]
    assert err.rest() == ""


def test_doctor_names_a_hardware_error_and_reboot_clears_it(tmp_path, sim):
    sim.send("fault hwerror 7")
    p, out, err = run_process(tmp_path, "doctor", "--port", sim.port)
    assert p.wait(timeout=120) == 1
    text = out.rest()
    line = next(x for x in text.splitlines() if "hardware error" in x)
    assert line.startswith("FAIL") and "overload on servo 7 (shoulder_l, Y)" in line and "--reboot" in line
    assert "Hardware Error Status 0x20: it held more than it can for too long" in line
    assert "power" not in text.replace("power the doll off and on", "")  # no supply advice for an overload
    p, out, err = run_process(tmp_path, "doctor", "--port", sim.port, "--reboot")
    p.wait(timeout=120)
    assert "ok    no hardware error latched (after a reboot)" in out.rest().splitlines()


def test_doctor_finds_two_servos_on_one_id(tmp_path, sim):
    sim.send("pose pose3")  # positions differ, as on a real doll
    sim.send("fault duplicate 9 10")  # servo 10 now answers as ID 9 too
    p, out, err = run_process(tmp_path, "doctor", "--port", sim.port)
    assert p.wait(timeout=120) == 1
    line = next(x for x in out.rest().splitlines() if x.startswith("FAIL  devices"))
    assert (f"two devices share ID 9: {DOLL.label(9)} and {DOLL.label(10)} (which does not answer at "
            "its own ID): unplug both, run `dessin setup` and connect each when it asks for it") in line, line
    assert "power" not in line  # the cause is named: no power advice
    assert "Traceback" not in err.rest()


def test_setup_gives_a_servo_on_a_duplicate_id_its_own(tmp_path, sim):
    """Doctor's way out, followed: servos 9 and 10 share ID 9; both unplugged, setup asks for each."""
    slot = {s.id: k for k, s in enumerate(DOLL.servos, 1)}
    sim.send("fault duplicate 9 10")
    sim.send(f"unplug {slot[9]}")
    sim.send(f"unplug {slot[10]}")
    p, out, err = run_process(tmp_path, "setup", "--port", sim.port)
    assert f"connect {DOLL.label(9)}" in err.wait_for("connect", timeout=120)
    sim.send(f"plug {slot[9]}")
    _enter(p)
    assert f"connect {DOLL.label(10)}" in err.wait_for("connect", timeout=120)
    sim.send(f"plug {slot[10]}")  # it answers as 9: its replies collide with servo 9's
    _enter(p)
    assert f"connect {DOLL.label(10)}" in err.wait_for("connect", timeout=120)  # asked again, with the cure:
    assert f"answers as ID 9, the ID of {DOLL.label(9)}, set up before: unplug servo 9" in out.wait_for("the ID of")
    sim.send(f"unplug {slot[9]}")
    _enter(p)
    assert f"connect {DOLL.label(9)} again" in err.wait_for("again", timeout=120)
    sim.send(f"plug {slot[9]}")
    _enter(p)
    p.stdin.close()
    assert p.wait(timeout=120) == 0, err.rest()
    assert f"{DOLL.label(10)}: set up (ID 10" in out.rest()
    assert sorted(d["id"] for d in sim.send("state")["servos"]) == sorted([s.id for s in DOLL.servos] + [DOLL.button_id])


@pytest.mark.slow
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
            set_up(bus, doll, ask, said.append, lambda changes: False)
        sim.bus.fault("clear")
        assert len(asked) == 3
        with Bus(sim.port, doll.baud_rate) as bus:
            assert {i: bus.ping(i) for i in doll.ids} == {s.id: s.model_number for s in doll.servos}, said
