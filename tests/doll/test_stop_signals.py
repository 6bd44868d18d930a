"""Two stop signals in quick succession, in every phase of `dessin run --once`, behind a U2D2's
16 ms USB latency: the run exits 128 + the first signal's number with every servo torque-off,
the LED at error and the history intact (dessin.stopping: the second signal only hurries). Then
`history --send` (in the move and in the hold) and `setup` (at its prompt)."""

import signal
import time

import pytest

from dessin.doll.description import load_doll

from procs import Sim, read_history, run_process
from waiting import wait_for

DOLL = load_doll()
LED_ERROR = 4


@pytest.fixture(scope="module")
def slow_sim(tmp_path_factory):
    s = Sim(tmp_path_factory.mktemp("sim"), "--usb-latency-ms", "16")
    yield s
    s.close()


def _servos(sim) -> list[dict]:
    return [s for s in sim.send("state")["servos"] if s["id"] in DOLL.ids]


def _moving(sim) -> bool:
    """Goals sent that the servos have not reached: the move, not the hold before it."""
    return any(s["torque"] and abs(s["goal"] - s["present"]) > 20 for s in _servos(sim))


def _two_signals_in(tmp_path, sim, phase: str, first, second, gap_s: float):
    sim.send("pose pose5")  # torque is off between runs: the hand can pose the doll
    p, out, err = run_process(tmp_path, "run", "--once", "--port", sim.port, "--scene", "pose5")
    err.wait_for("press the button", timeout=120)
    sim.send("press")
    if phase == "optimize":  # the press was captured: the solve and the hold (6 round trips, 100+ ms) follow
        wait_for(lambda: read_history(tmp_path), "the capture")
    elif phase == "move":
        wait_for(lambda: _moving(sim), "the move")
    else:
        err.wait_for("holding the suggested pose", timeout=120)
    p.send_signal(first)
    time.sleep(gap_s)
    p.send_signal(second)
    assert p.wait(timeout=60) == 128 + first, err.rest()
    # The last torque-off Sync Write gets no reply: the simulator may not have read it yet (it must, from bytes sent).
    wait_for(lambda: not any(s["torque"] for s in _servos(sim)), "torque off on every servo")
    board = next(s for s in sim.send("state")["servos"] if s["id"] == DOLL.button_id)
    assert board["led_mode"] == LED_ERROR
    kinds = [h["kind"] for h in read_history(tmp_path)]  # every line parses
    # a suggestion is recorded once the doll stands in it: a move cut short is a step that did not happen
    assert kinds == (["captured", "suggested"] if phase == "hold" else ["captured"])
    text = err.rest()
    assert "Traceback" not in text
    assert text.strip().splitlines()[-1] == ("dessin: interrupted" if first == signal.SIGINT
                                             else f"dessin: stopped by {signal.Signals(first).name}")


@pytest.mark.parametrize("phase", ["optimize", "move", "hold"])
@pytest.mark.parametrize("first, second, gap_ms", [(signal.SIGINT, signal.SIGINT, 0), (signal.SIGINT, signal.SIGTERM, 20),
                                                   (signal.SIGTERM, signal.SIGINT, 50)])
def test_two_signals_in_every_phase_leave_torque_off(tmp_path, slow_sim, phase, first, second, gap_ms):
    _two_signals_in(tmp_path, slow_sim, phase, first, second, gap_ms / 1000)


@pytest.mark.parametrize("attempt", range(20))
def test_two_ctrl_c_2_ms_apart_during_the_move_leave_every_servo_torque_off(tmp_path, slow_sim, attempt):
    _two_signals_in(tmp_path, slow_sim, "move", signal.SIGINT, signal.SIGINT, 0.002)


def _last_line_interrupted(p, err) -> None:
    assert p.wait(timeout=60) == 130, err.rest()
    text = err.rest()
    assert "Traceback" not in text and text.strip().splitlines()[-1] == "dessin: interrupted", text


@pytest.mark.parametrize("phase", ["move", "hold"])
def test_history_send_stops_torque_off_on_two_ctrl_c(tmp_path, slow_sim, phase):
    from dessin.doll.history import History
    from dessin.model.pose import load_pose

    from procs import history_path

    slow_sim.send("pose pose5")
    History(history_path(tmp_path)).append("captured", load_pose("pose3"))
    p, out, err = run_process(tmp_path, "history", "--send", "1", "--port", slow_sim.port)
    if phase == "move":
        wait_for(lambda: _moving(slow_sim), "the move")
    else:
        err.wait_for("press Enter to release", timeout=120)
    p.send_signal(signal.SIGINT)
    time.sleep(0.002)
    p.send_signal(signal.SIGINT)
    _last_line_interrupted(p, err)
    wait_for(lambda: not any(s["torque"] for s in _servos(slow_sim)), "torque off on every servo")


def test_setup_stops_in_one_line_on_two_ctrl_c(tmp_path):
    s = Sim(tmp_path, "--factory")
    try:
        s.send("plug")
        p, out, err = run_process(tmp_path, "setup", "--port", s.port)
        err.wait_for("connect", timeout=120)
        p.send_signal(signal.SIGINT)
        time.sleep(0.002)
        p.send_signal(signal.SIGINT)
        _last_line_interrupted(p, err)
        assert not any(d.get("torque") for d in s.send("state")["servos"])
    finally:
        s.close()
