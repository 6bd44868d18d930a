"""`--factory`: every device as shipped and off the bus until `plug`, met through the real SDK."""

from __future__ import annotations

from pathlib import Path

import pytest
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, PacketHandler, PortHandler

from tests.sim.test_control import Channel

DOLL = Path(__file__).resolve().parents[2] / "host" / "dessin" / "data" / "dolls" / "reference.toml"
FACTORY_BAUD, DOLL_BAUD = 57600, 1_000_000


@pytest.fixture
def factory():
    """`python -m dxlsim --doll reference.toml --factory`, and the SDK on its pty at 57600 bps."""
    ch = Channel("--doll", str(DOLL), "--factory")
    port = PortHandler(ch.ready["port"])
    assert port.openPort() and port.setBaudRate(FACTORY_BAUD)
    yield ch, port, PacketHandler(2.0)
    port.closePort()
    ch("quit")
    ch.proc.wait(timeout=5)


def test_factory_servos_wait_off_the_bus_and_plug_in_as_shipped(factory):
    ch, port, ph = factory
    assert ph.broadcastPing(port)[1] == COMM_RX_TIMEOUT  # nothing on the bus yet
    assert ch("plug") == {"event": "plugged", "slot": 1, "model": "XL330-M288", "id": 1, "left": 26}
    assert ph.ping(port, 1)[:2] == (1200, COMM_SUCCESS)
    assert ph.read1ByteTxRx(port, 1, 9)[:2] == (250, COMM_SUCCESS)  # Return Delay Time: 500 us
    assert ph.read1ByteTxRx(port, 1, 8)[:2] == (1, COMM_SUCCESS)  # Baud Rate code 1: 57600
    assert port.setBaudRate(DOLL_BAUD) and ph.ping(port, 1)[1] == COMM_RX_TIMEOUT  # deaf at 1 Mbps
    # What `dessin setup` does: the new ID, then 1 Mbps (the reply still comes at 57600).
    assert port.setBaudRate(FACTORY_BAUD)
    assert ph.write1ByteTxRx(port, 1, 7, 4)[:2] == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 4, 8, 3)[:2] == (COMM_SUCCESS, 0)
    assert ch("plug")["slot"] == 2  # the next one comes as ID 1 at 57600 too
    assert ph.ping(port, 1)[1] == COMM_SUCCESS and ph.ping(port, 4)[1] == COMM_RX_TIMEOUT
    assert port.setBaudRate(DOLL_BAUD) and ph.ping(port, 4)[1] == COMM_SUCCESS
    for left in range(24, -1, -1):
        reply = ch("plug")
        assert reply["left"] == left
    assert reply == {"event": "plugged", "slot": 27, "model": "button-board", "id": 100, "left": 0}
    assert ph.ping(port, 100)[:2] == (5100, COMM_SUCCESS)  # the board's factory state: ID 100, 1 Mbps
    refused = ch("plug")
    assert refused["event"] == "error" and "nothing left to plug" in refused["message"]


def test_unplug_takes_a_device_off_with_its_settings_and_plug_slot_brings_it_back(factory):
    ch, port, ph = factory
    ch("plug")
    assert ph.write1ByteTxRx(port, 1, 7, 1)[:2] == (COMM_SUCCESS, 0)  # setting ID 1 again: harmless
    assert ph.write1ByteTxRx(port, 1, 9, 0)[:2] == (COMM_SUCCESS, 0)  # Return Delay Time 0
    assert ch("unplug 1") == {"event": "unplugged", "slot": 1, "id": 1}
    assert ph.ping(port, 1)[1] == COMM_RX_TIMEOUT  # alone on the bus: nobody
    assert ch("plug")["slot"] == 2  # the next from the box, alone
    assert ph.read1ByteTxRx(port, 1, 9)[:2] == (250, COMM_SUCCESS)  # the new one, as shipped
    ch("unplug 2")
    assert ch("plug 1")["slot"] == 1
    assert ph.read1ByteTxRx(port, 1, 9)[:2] == (0, COMM_SUCCESS)  # the first one kept its setting
    assert ch("plug 1")["event"] == "error" and ch("unplug 5")["event"] == "error"
    assert ch("plug 99")["event"] == "error"


def test_a_factory_bus_of_models_plugs_in_order():
    ch = Channel("--servos", "2", "--model", "XL430-W250", "--factory")
    try:
        assert ch("state")["servos"] == []
        assert ch("plug") == {"event": "plugged", "slot": 1, "model": "XL430-W250", "id": 1, "left": 1}
        assert ch("plug")["slot"] == 2 and [s["id"] for s in ch("state")["servos"]] == [1, 1]
    finally:
        ch("quit")
        ch.proc.wait(timeout=5)


def test_without_factory_there_is_nothing_to_plug():
    ch = Channel("--servos", "2")
    try:
        assert ch("plug")["event"] == "error"
        assert [s["id"] for s in ch("state")["servos"]] == [1, 2]
    finally:
        ch("quit")
        ch.proc.wait(timeout=5)
