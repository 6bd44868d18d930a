"""Fixtures: a simulated bus on a pty, and the real dynamixel-sdk opened on it."""

from __future__ import annotations

import sys
from dataclasses import dataclass

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

from dxlsim import Bus, PtyServer
from dxlsim.clock import ManualClock
from sdk_timing import prompt_sdk_threads


@dataclass
class Sim:
    bus: Bus
    server: PtyServer
    port: PortHandler
    ph: PacketHandler

    def servo(self, dxl_id: int):
        return self.bus.servo(dxl_id)

    def served(self) -> None:
        """Once this returns, the server has served every packet sent before it: a ping's reply
        comes only after them (the bus is first in, first out). Nothing is timed."""
        assert self.ph.ping(self.port, self.bus.servos[0].id)[1] == COMM_SUCCESS


@pytest.fixture(autouse=True)
def prompt_threads():
    """Keep SDK exchanges inside their timeouts on a loaded machine (tests/sdk_timing.py); the
    fault tests, which retry anyway, use the SDK's default."""
    with prompt_sdk_threads():
        yield


@pytest.fixture
def make_sim():
    """make_sim(servos=[(id, model)], rdt=0, clock=None, seed=0, board=None, server_clock=None) -> Sim on a pty.

    ``clock`` times the servos' motion, ``server_clock`` the replies (dxlsim.clock)."""
    opened = []

    def make(servos=((1, "XL330-M288"),), *, rdt: int = 0, clock=None, seed: int = 0, board=None,
             byte_time: bool = False, server_clock=None) -> Sim:
        kw = {"seed": seed}
        if clock is not None:
            kw["clock"] = clock
        bus = Bus.from_models(servos, board=board, **kw)
        for s in bus.servos:
            s.mem.set("Return Delay Time", rdt)
        server = PtyServer(bus, byte_time=byte_time, clock=server_clock).start()
        port = PortHandler(server.port)
        assert port.openPort()
        opened.append((server, port))
        return Sim(bus, server, port, PacketHandler(2.0))

    try:
        yield make
    finally:
        for server, port in opened:
            port.closePort()
            server.close()


@pytest.fixture
def sim(make_sim) -> Sim:
    """Three XL330-M288 (IDs 1..3) and one XL430-W250 (ID 4), Return Delay Time 0."""
    return make_sim([(1, "XL330-M288"), (2, "XL330-M288"), (3, "XL330-M288"), (4, "XL430-W250")])


@pytest.fixture
def clock() -> ManualClock:
    """A clock the test advances (motion without waiting)."""
    return ManualClock()


@pytest.fixture(scope="module")
def pty_sim():
    """One long-lived simulator (XL330 ID 1, XL430 ID 2) for property tests that must not change it."""
    from dxlsim import Bus

    interval = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)
    bus = Bus.from_models([(1, "XL330-M288"), (2, "XL430-W250")])
    for s in bus.servos:
        s.mem.set("Return Delay Time", 0)
    server = PtyServer(bus).start()
    port = PortHandler(server.port)
    assert port.openPort()
    yield Sim(bus, server, port, PacketHandler(2.0))
    port.closePort()
    server.close()
    sys.setswitchinterval(interval)
