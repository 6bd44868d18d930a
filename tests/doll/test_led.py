"""The button board's LED shows busy while the optimizer runs (read back with the real SDK from
the simulated board, running the firmware's C core), idle before and done after."""

import threading
import time

from dessin.doll import scene as doll_scene
from dessin.doll import session as session_module
from dessin.doll.bus import item
from dessin.doll.history import History
from dessin.doll.link import LED_BUSY, LED_DONE, LED_IDLE
from dessin.doll.session import Session

from procs import connected


def test_led_is_busy_during_optimization(tmp_path, monkeypatch):
    with connected("pose3") as (sim, link):
        board = link.doll.button_id
        address, size = item("button", "led_mode")
        seen_in_suggest = []
        real_suggest = session_module.suggest

        def suggest(*args, **kwargs):  # the optimizer's entry, as the session calls it
            seen_in_suggest.append(link.bus.read(board, address, size))  # LED Mode over the pty
            return real_suggest(*args, **kwargs)

        monkeypatch.setattr(session_module, "suggest", suggest)
        modes, stop = [], threading.Event()

        def sample():
            mode = sim.bus.device(board).led_mode
            if not modes or modes[-1] != mode:
                modes.append(mode)

        def watch():  # every LED Mode the board takes, from the simulator's side
            while not stop.is_set():
                sample()
                time.sleep(0.002)

        def log(message):
            if "press" in message:
                threading.Timer(0.1, sim.bus.press_button).start()

        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        try:
            Session(link, History(tmp_path / "history.jsonl"), doll_scene.resolve("pose3"), log=log).run(once=True)
        finally:
            stop.set()
            watcher.join()
            sample()
        assert seen_in_suggest == [LED_BUSY]
        assert modes[-4:] == [LED_IDLE, LED_BUSY, LED_DONE, LED_IDLE]
