"""One process drives a bus at a time: a second `dessin run` on the port gets one line naming the
process that holds it (its pid), exit 2, and the first goes on undisturbed."""

import signal

import pytest

from dessin.doll.bus import Bus
from dessin.errors import UserError

from procs import run_process
from waiting import wait_for


def test_a_second_run_on_the_port_names_the_first_and_exits_2(tmp_path, sim):
    first, _out, first_err = run_process(tmp_path, "run", "--port", sim.port, "--scene", "standing")
    first_err.wait_for("press the button", timeout=120)
    second, out, err = run_process(tmp_path, "run", "--once", "--port", sim.port)
    assert second.wait(timeout=60) == 2
    text = err.rest()
    assert text.splitlines() == [f"dessin: error: {sim.port}: in use by process {first.pid} (dessin run --port {sim.port} "
                                 f"--scene standing); one process drives a bus at a time: stop that one first"], text
    # The first never saw the second: it still reads its button and stops as usual.
    sim.send("pose pose3")
    sim.send("press")
    first_err.wait_for("holding the suggested pose", timeout=120)
    first.send_signal(signal.SIGINT)
    assert first.wait(timeout=30) == 130
    # Its last torque-off Sync Write gets no reply: the simulator may still be reading it.
    wait_for(lambda: not any(s["torque"] for s in sim.send("state")["servos"] if "present" in s), "torque off")
    with Bus(sim.port):  # and once it is gone, the port is free
        pass


def test_the_port_is_held_through_baud_rate_changes(sim):
    """The SDK reopens the port at every baud rate: the hold must outlast that."""
    with Bus(sim.port) as bus:
        bus.set_baud(57600)
        with pytest.raises(UserError, match="in use by process"):
            Bus(sim.port)
