"""USB latency: replies reach the host as an FTDI chip with a latency timer delivers them."""

from __future__ import annotations

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

from dxlsim import Bus, PtyServer
from dxlsim.clock import ManualClock
from dxlsim.usb_serial import LatencyBuffer


def test_the_chip_holds_bytes_until_its_timer_runs_out_or_a_packet_is_full():
    chip = LatencyBuffer(0.016, now_s=0.0, packet_data=62)
    assert chip.put(b"x" * 10, 0.005) == [] and chip.deadline() == pytest.approx(0.016)
    assert chip.due(0.0159) == b"" and chip.due(0.016) == b"x" * 10  # released when the timer ran out
    # idle: the timer keeps running from send to send, so bytes heard at 0.040 leave at 0.048
    assert chip.put(b"y", 0.040) == [] and chip.deadline() == pytest.approx(0.048)
    full = chip.put(b"z" * 130, 0.041)
    assert [len(p) for p in full] == [62, 62]  # full packets go at once...
    assert chip.deadline() == pytest.approx(0.041 + 0.016)  # ...and restart the timer
    assert chip.due(0.057) == b"z" * 7


def _ping_times(latency_s: float, idle_s: float = 0.0, n: int = 12) -> list[float]:
    """Simulated seconds each ping takes (an auto clock: no wall time is measured), ``idle_s`` between pings."""
    clock = ManualClock(auto=True)
    bus = Bus.from_models([(1, "XL330-M288")], eeprom={"Return Delay Time": 0})
    with PtyServer(bus, usb_latency_s=latency_s, clock=clock) as server:
        port, ph = PortHandler(server.port), PacketHandler(2.0)
        assert port.openPort()
        try:
            times = []
            for _ in range(n):
                clock.advance(idle_s)
                t0 = clock()
                assert ph.ping(port, 1)[1] == COMM_SUCCESS
                times.append(clock() - t0)
            return times
        finally:
            port.closePort()


def test_a_request_reply_loop_runs_at_one_exchange_per_timer_period():
    assert _ping_times(0.0) == [0.0] * 12  # no chip: the reply is there at once
    # back-to-back pings: each reply waits for the next expiry of a timer that restarted at the last send
    assert _ping_times(0.016) == pytest.approx([0.016] * 12, abs=1e-9)
    # a host idle 5 ms between pings meets a timer already running: 11 ms to the next expiry
    assert _ping_times(0.016, idle_s=0.005) == pytest.approx([0.011] * 12, abs=1e-9)
