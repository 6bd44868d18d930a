"""Waiting for something another thread or process does, without timing it.

A test that waits for an event asserts that the event happens, not how soon:
``wait_for`` polls until the condition holds. Its guard only turns a hang into
a failure; it is minutes, far beyond any load this machine sees, and never the
thing under test.
"""

from __future__ import annotations

import time

HANG_GUARD_S = 120.0


def wait_for(condition, what: str, poll_s: float = 0.002) -> None:
    end = time.monotonic() + HANG_GUARD_S
    while not condition():
        assert time.monotonic() < end, f"{what}: still not so after {HANG_GUARD_S:.0f} s (hung?)"
        time.sleep(poll_s)
