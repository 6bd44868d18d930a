"""Nothing reaches a servo's EEPROM that the user did not confirm: `dessin run` against the
simulated doll (in this process, on a pty) with some servos as they come from the box."""

import os
import pty
import subprocess

import pytest

from dessin.doll.bus import item, open_doll_bus
from dessin.doll.description import load_doll
from dessin.doll.simulated import SimDoll
from dessin.model.pose import load_pose

from procs import DESSIN, Lines, env, run_process

DOLL = load_doll()
MODEL = DOLL.servos[0].model
FACTORY = {"Return Delay Time": 250, "Operating Mode": 3, "Drive Mode": 0}  # the control table's defaults
SET_UP = {"Return Delay Time": 0, "Operating Mode": 5}  # what setup writes (Drive Mode: its time-based bit 4)


class EepromWrites:
    """Every write the simulated servos accept that covers an EEPROM item: (id, item, torque on)."""

    def __init__(self, sim: SimDoll):
        self.seen: list[tuple[int, str, int]] = []
        for s in DOLL.servos:
            self._watch(sim.servo(s.id))

    def _watch(self, servo):
        write = servo._write

        def spy(address, data, now):
            torque = servo.mem.get("Torque Enable")
            err = write(address, data, now)
            if not err:
                _, items = servo.table.items_in(address, len(data))
                self.seen += [(servo.id, i.name, torque) for i in items if i.area == "EEPROM"]
            return err

        servo._write = spy


@pytest.fixture
def doll():
    """The reference doll simulated as `dessin setup` leaves it, posed in pose3, with the EEPROM
    writes it accepts recorded."""
    with SimDoll(DOLL) as sim:
        sim.pose(load_pose("pose3").joints)
        yield sim, EepromWrites(sim)


def from_the_box(sim, ids, names=FACTORY):
    """Servos swapped in new: their EEPROM items as shipped (the simulator's side, not the bus)."""
    for i in ids:
        for name in names:
            sim.servo(i).configure(name, FACTORY[name])


def read_back(sim) -> dict[int, dict[str, int]]:
    """Each servo's EEPROM items read through the bus (the real SDK), by ID."""
    bus = open_doll_bus(sim.port, DOLL)
    try:
        out = {i: {} for i in DOLL.ids}
        for name in FACTORY:
            address, size = item(MODEL, name.lower().replace(" ", "_"))
            values, _ = bus.read_values(address, size, DOLL.ids)
            for i, v in values.items():
                out[i][name] = v
        return out
    finally:
        bus.close()


def one_cycle(sim, p, out, err):
    """The run goes on: a press, the suggestion held, a press to release, exit 0."""
    err.wait_for("press the button", timeout=120)
    sim.bus.press_button()
    err.wait_for("holding the suggested pose", timeout=120)
    sim.bus.press_button()
    assert p.wait(timeout=60) == 0, err.rest()


def test_without_confirmation_run_stops_with_one_line_and_writes_nothing(tmp_path, doll):
    sim, writes = doll
    from_the_box(sim, [3], ["Return Delay Time"])
    from_the_box(sim, [14])
    before = read_back(sim)
    assert before[3]["Return Delay Time"] == 250 and before[14]["Operating Mode"] == 3

    p, out, err = run_process(tmp_path, "run", "--once", "--port", sim.port, "--scene", "pose3")  # stdin: a pipe
    assert p.wait(timeout=60) == 2
    lines = err.rest().splitlines()
    assert len(lines) == 1, lines
    line = lines[0]
    assert "servo 3 (thorax, Z): Return Delay Time 250 -> 0;" in line
    assert "servo 14 (elbow_r, Y): Return Delay Time 250 -> 0, Operating Mode 3 -> 5, Drive Mode 0 -> 4" in line
    assert "`dessin setup`" in line and "--yes" in line and "Traceback" not in line
    assert "servo 1 " not in line  # set-up servos are not named
    assert writes.seen == []
    assert read_back(sim) == before
    assert all(sim.servo(i).mem.get("Torque Enable") == 0 for i in DOLL.ids)


def test_with_yes_the_settings_are_written_torque_off_and_the_run_goes_on(tmp_path, doll):
    sim, writes = doll
    from_the_box(sim, [3], ["Return Delay Time"])
    from_the_box(sim, [14])

    p, out, err = run_process(tmp_path, "run", "--once", "--yes", "--port", sim.port, "--scene", "pose3")
    out.wait_for("servo 14 (elbow_r, Y): Return Delay Time 250 -> 0, Operating Mode 3 -> 5, Drive Mode 0 -> 4: "
                 "writing to its EEPROM")
    one_cycle(sim, p, out, err)

    assert sorted(writes.seen) == [(3, "Return Delay Time", 0), (14, "Drive Mode", 0),
                                   (14, "Operating Mode", 0), (14, "Return Delay Time", 0)]  # torque off each
    after = read_back(sim)
    for i in (3, 14):
        assert {k: after[i][k] for k in SET_UP} == SET_UP and after[i]["Drive Mode"] & 4


def test_a_set_up_doll_runs_with_nothing_asked_and_nothing_written(tmp_path, doll):
    sim, writes = doll
    before = read_back(sim)

    p, out, err = run_process(tmp_path, "run", "--once", "--port", sim.port, "--scene", "pose3")
    one_cycle(sim, p, out, err)

    assert writes.seen == []
    assert "EEPROM" not in err.rest() + out.rest()
    assert read_back(sim) == before


@pytest.mark.parametrize("answer", ["y", "n"])
def test_on_a_terminal_it_asks_naming_every_change(tmp_path, doll, answer):
    sim, writes = doll
    from_the_box(sim, [14])
    before = read_back(sim)
    primary, secondary = pty.openpty()  # stdin a terminal: the [y/N] prompt
    p = subprocess.Popen(DESSIN + ["run", "--once", "--port", sim.port, "--scene", "pose3"], stdin=secondary,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(tmp_path))
    os.close(secondary)
    out, err = Lines(p.stdout), Lines(p.stderr)
    try:
        err.wait_for("  servo 14 (elbow_r, Y): Return Delay Time 250 -> 0, Operating Mode 3 -> 5, Drive Mode 0 -> 4")
        err.wait_for("[y/N]")
        assert writes.seen == []  # nothing before the answer
        os.write(primary, f"{answer}\n".encode())
        if answer == "y":
            one_cycle(sim, p, out, err)
            assert sorted(n for _, n, _ in writes.seen) == ["Drive Mode", "Operating Mode", "Return Delay Time"]
            assert read_back(sim)[14]["Operating Mode"] == 5
        else:
            assert p.wait(timeout=60) == 2
            assert "Nothing was written" in err.rest()
            assert writes.seen == [] and read_back(sim) == before
    finally:
        if p.poll() is None:
            p.kill()
        os.close(primary)
