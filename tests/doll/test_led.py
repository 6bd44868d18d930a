"""The button board's LED shows busy while the optimizer runs (read back with the real SDK from
the simulated board, running the firmware's C core), idle before and done after."""

import threading
import time

from dessin.model import scene as doll_scene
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
            # The session's bus work (LED busy, hold still) runs on its own thread meanwhile, and
            # the bus is one thread's at a time: read once it is done (two readers at once garble
            # the port, and a read before it may come before LED busy: the flakes under load).
            session.holding.join()
            seen_in_suggest.append(link.bus.read(board, address, size))  # LED Mode over the pty
            sample()  # and the board's own: a loaded machine may starve the watcher for the whole solve
            return real_suggest(*args, **kwargs)

        monkeypatch.setattr(session_module, "suggest", suggest)
        modes, stop, done, one = [], threading.Event(), threading.Event(), threading.Lock()

        def sample():  # from the watcher and the session's thread: one at a time
            with one:
                mode = sim.bus.device(board).led_mode
                if not modes or modes[-1] != mode:
                    modes.append(mode)
            if mode == LED_DONE:
                done.set()

        def watch():  # every LED Mode the board takes, from the simulator's side
            while not stop.is_set():
                sample()
                time.sleep(0.002)

        def release():  # only once the board has shown done: the press ends it
            done.wait(60)
            sim.bus.press_button()

        def log(message):
            sample()
            if "press again" in message:  # holding the suggestion
                threading.Thread(target=release, daemon=True).start()
            elif "press" in message:
                threading.Timer(0.1, sim.bus.press_button).start()

        session = Session(link, History(tmp_path / "history.jsonl"), doll_scene.resolve("pose3"), log=log)
        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        try:
            session.run(cycles=1)
        finally:
            stop.set()
            watcher.join()
            sample()
        assert seen_in_suggest == [LED_BUSY]
        assert modes[-4:] == [LED_IDLE, LED_BUSY, LED_DONE, LED_IDLE]
