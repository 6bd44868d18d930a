"""Stopping: Ctrl-C, kill and a closed terminal, and the sections no signal interrupts.

The first stop signal (SIGINT, SIGTERM, SIGHUP) raises where the program is
(KeyboardInterrupt, or :class:`Stopped` for the other two), so every
``finally`` runs; the exit is 128 + its number. A signal after it raises
nothing: it only asks the shutdown already under way to *hurry*
(:func:`hurried`: skip waiting, never torque off). Before this, a second
Ctrl-C 2 ms after the first landed inside the loop's cleanup and aborted it,
leaving every servo holding torque.

:func:`uninterrupted` is the one section no signal interrupts, for work that
must complete once begun (torque off and the LED after a fault, a history
record, the calibration commit, an IPOPT solve, which swallows an exception
raised inside it): the signals are blocked for the thread
(``pthread_sigmask``) and, since Python runs its handlers on the main thread
whichever thread the kernel chose, the handlers only note them; once the
section is done, the first noted signal is raised again for the usual
handler. Nothing here imports more than the standard library: ``dessin
--help`` stays light.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_state = {"stopping": None, "hurry": False}  # the first stop signal's number; a later one came


class Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where Ctrl-C would be (every ``finally`` runs)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def install() -> dict:
    """The stop handler on every stop signal (the CLI's); returns the handlers it replaced."""
    _state.update(stopping=None, hurry=False)
    return {sig: signal.signal(sig, _stop) for sig in SIGNALS}


def restore(previous: dict) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def uninstall(previous: dict) -> None:
    """The handlers :func:`install` replaced, back; after a stop, stop signals ignored instead: the
    interpreter's exit puts the default action back on a handler of Python's own (not on an
    ignored signal), and a second Ctrl-C landing there killed the process (status -2 for 130)."""
    if _state["stopping"] is None:
        restore(previous)
    else:
        restore({sig: signal.SIG_IGN for sig in SIGNALS})


def hurried() -> bool:
    """Whether a second stop signal came while stopping: the shutdown skips what it can wait without.
    One an uninterrupted section holds blocked (pending) counts at once."""
    if _state["stopping"] is not None and not _state["hurry"] and signal.sigpending() & set(SIGNALS):
        _state["hurry"] = True
    return _state["hurry"]


def _stop(signum, frame):
    if _state["stopping"] is not None:
        _state["hurry"] = True  # a shutdown is under way: let it finish, sooner
        return
    _state["stopping"] = signum
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Stopped(signum)


@contextmanager
def uninterrupted():
    """A section no stop signal interrupts; the first that came during it is raised after it.
    On a thread other than the main one signals never raise anyway: only the mask is set."""
    main = threading.current_thread() is threading.main_thread()
    came: list[int] = []
    previous = {}
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        # A signal the kernel gave another thread just before may still raise here: each
        # handler is recorded before it is replaced, so the ``finally`` puts back what it changed.
        for s in SIGNALS if main else ():
            if (h := signal.getsignal(s)) is not None:
                previous[s] = h
                signal.signal(s, lambda signum, frame: _note(came, signum))
        yield
    finally:
        while main and (got := signal.sigtimedwait(SIGNALS, 0)) is not None:  # pending while blocked
            _note(came, got.si_signo)
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        restore(previous)
        if came:  # even after an exception: a stop the user asked for is not lost
            signal.raise_signal(came[0])


def _note(came: list[int], signum: int) -> None:
    came.append(signum)
    if _state["stopping"] is not None:
        _state["hurry"] = True
