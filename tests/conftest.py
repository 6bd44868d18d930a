"""The whole suite's order: the long tests first.

`make test` runs the suite on several workers (pytest-xdist, one test handed out at a time): a
long test started last would run alone at the end while the other workers idle, so the tests
marked ``slow`` (tens of seconds each) go to the front of the collection and start together.
Among themselves and among the rest the order stays the files' own.
"""

from __future__ import annotations


def pytest_collection_modifyitems(items):
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


import signal  # noqa: E402 - after the hook above, which is about the order alone

import pytest  # noqa: E402

from dessin import stopping  # noqa: E402


@pytest.fixture(autouse=True)
def _stop_signals_as_they_were():
    """Each test leaves the stop signals' handlers (and dessin.stopping's state) as it found them.
    A command run in-process that was stopped leaves Ctrl-C ignored, as the CLI's exit wants
    (stopping.uninstall); on a worker that then ran test_nlp's Ctrl-C test, its SIGINT never
    raised and the test waited out its guard (2 of 4 parallel runs)."""
    handlers = {sig: signal.getsignal(sig) for sig in stopping.SIGNALS}
    state = dict(stopping._state)
    yield
    stopping.restore(handlers)
    stopping._state.clear()
    stopping._state.update(state)
