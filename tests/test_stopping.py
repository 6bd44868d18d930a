"""dessin.stopping in-process: a signal inside an uninterrupted section waits for its end, and a
second stop signal never raises, it only makes the shutdown hurry."""

import os
import signal
import threading

import pytest

from dessin import stopping


@pytest.fixture
def installed():
    previous = stopping.install()
    yield
    stopping.restore(previous)


def test_a_signal_inside_the_section_is_raised_after_it(installed):
    done = []
    with pytest.raises(KeyboardInterrupt):
        with stopping.uninterrupted():
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGTERM)
            done.append("the rest of the section ran")
    assert done == ["the rest of the section ran"]
    assert signal.getsignal(signal.SIGINT) is stopping._stop  # the handlers are back


def test_a_signal_the_kernel_gives_another_thread_waits_too(installed):
    """Python runs handlers on the main thread, whichever thread took the signal: blocking
    the main thread alone is not enough, the handlers must only note it."""
    done = []
    with pytest.raises(stopping.Stopped) as e:
        with stopping.uninterrupted():
            t = threading.Thread(target=signal.pthread_kill, args=(threading.main_thread().ident, signal.SIGTERM))
            t.start()
            t.join()
            done.append("ran")
    assert done == ["ran"] and e.value.signum == signal.SIGTERM


def test_the_second_stop_signal_hurries_and_raises_nothing(installed):
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
    assert not stopping.hurried()
    os.kill(os.getpid(), signal.SIGTERM)  # would raise Stopped if it were the first
    os.kill(os.getpid(), signal.SIGINT)
    assert stopping.hurried()


def test_a_second_signal_inside_a_shutdown_section_hurries_it(installed):
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
    with stopping.uninterrupted():
        # at the main thread, which the section blocks: os.kill's process-wide signal may go to
        # another thread of the process (pytest-xdist's), whose handler then runs a moment later
        signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)
        assert stopping.hurried()  # at once, not only after the section
