"""The SDK's timing in tests that run the simulator's pty thread in the test's own process.

The simulator's pty thread shares the process's GIL with the SDK, whose reads
busy-poll; at Python's default 5 ms switch interval a few hand-overs can add
up, and a 0.5 ms interval keeps the exchange prompt (``dessin sim`` runs in
its own process and does not need this). The SDK's LATENCY_TIMER (the USB
adapter latency it budgets for: 16 ms, so a read times out after ~34 ms) is
raised to LATENCY_MS: on a 2-core machine shared with other jobs the
simulator thread was measured descheduled for up to ~170 ms (p999 ~105 ms).
Tests that expect a timeout then wait ~200 ms for it.
"""

from __future__ import annotations

import sys
from contextlib import contextmanager

from dynamixel_sdk import port_handler

LATENCY_MS = 100


@contextmanager
def prompt_sdk_threads(latency_ms: int = LATENCY_MS):
    interval, latency = sys.getswitchinterval(), port_handler.LATENCY_TIMER
    sys.setswitchinterval(0.0005)
    port_handler.LATENCY_TIMER = latency_ms
    try:
        yield
    finally:
        sys.setswitchinterval(interval)
        port_handler.LATENCY_TIMER = latency
