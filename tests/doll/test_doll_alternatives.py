"""The doll's alternatives, from the button: the suggestion it holds is alternative 1 (not solved
again), and the next is another pose it stands in."""

import threading
import time

import numpy as np

from dessin.doll.history import History
from dessin.doll.session import CycleReport, Session
from dessin.model import scene as doll_scene


def test_the_held_suggestion_is_alternative_1_and_a_double_press_takes_the_next(rig, tmp_path):
    sim, link = rig

    def log(message):
        def presses(n):
            for _ in range(n):  # a double press: two within the 0.6 s window
                sim.bus.press_button()
                time.sleep(0.05)

        if message.startswith("holding the suggested pose"):
            threading.Thread(target=presses, args=(2,), daemon=True).start()
        elif message.startswith("alternative 2 of"):
            threading.Thread(target=presses, args=(1,), daemon=True).start()  # release

    session = Session(link, History(tmp_path / "history.jsonl"), doll_scene.resolve("pose2"), log=log)
    report = session.cycle(CycleReport(), time.perf_counter())
    session.arm()
    found = session.hold(report).result()
    assert found[0] is report.suggestion  # the search took the doll's own suggestion
    assert found[0].report["alternatives_searched"][0] == "input"
    second = found[1]
    assert np.rad2deg(np.abs(second.servo_angles - report.suggestion.servo_angles)).max() >= 15.0
    assert np.rad2deg(np.abs(link.read().angles - second.servo_angles)).max() < 2.0  # it stands there
    assert session.last_suggested is second.pose
