"""A manual clock for the simulator: its time moves only when a test says so.

The servos' motion profiles read ``Bus(clock=...)``; the pty server's reply
times (Return Delay Time, byte time, the delay fault, the USB chip's latency
timer) read ``PtyServer(clock=...)``.  Both default to ``time.monotonic``.
Given one :class:`ManualClock` they run on simulated time instead, so a test
asserts exact times however loaded the machine is (the host's SDK still
reads the real pty with its own timeouts):

- ``advance(seconds)``: the test moves time; a server waiting for a time
  wakes and sends what is due.
- ``auto=True``: whenever the server has nothing left to do but wait for a
  time (a reply held back, a latency timer running), the clock jumps there at
  once (discrete-event time), so an SDK exchange costs no wall time and
  ``clock()`` before and after it measures its simulated duration.
"""

from __future__ import annotations

import threading


class ManualClock:
    def __init__(self, t: float = 100.0, *, auto: bool = False):
        self.t = t
        self.auto = auto
        self._lock = threading.Lock()
        self._wakers: list = []

    def __call__(self) -> float:
        return self.t

    def advance(self, seconds: float) -> None:
        if seconds < 0:
            raise ValueError("a clock does not go back")
        self.advance_to(self.t + seconds)

    def advance_to(self, t: float) -> None:
        """Move to ``t`` (never back) and wake whoever waits on this clock."""
        with self._lock:
            self.t = max(self.t, t)
            wakers = list(self._wakers)
        for wake in wakers:
            wake()

    def subscribe(self, wake) -> None:
        """Call ``wake()`` (from the advancing thread) whenever the time moves."""
        with self._lock:
            self._wakers.append(wake)

    def unsubscribe(self, wake) -> None:
        with self._lock:
            if wake in self._wakers:
                self._wakers.remove(wake)
