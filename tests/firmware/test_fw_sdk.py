"""The firmware core on the simulated bus, talked to by the real dynamixel-sdk over a pty.

The board here is sim/dxlsim/button_board.py (the C core through ctypes) beside
one XL330 servo; the SDK cannot tell it from hardware.
"""


import pytest
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, GroupSyncRead, PacketHandler, PortHandler

from dxlsim import Bus, PtyServer
from sdk_timing import prompt_sdk_threads
from dxlsim.button_board import ButtonBoard

BOARD = 100


class Clock:
    """The bus clock, moved by the test (debounce runs on simulated time)."""

    def __init__(self):
        self.t = 50.0

    def __call__(self):
        return self.t


@pytest.fixture(autouse=True)
def prompt_threads():
    """The SDK's timing as tests/sim uses it (tests/sdk_timing.py): the two exchanges that
    expect no reply (an ID changed, Status Return Level 1) wait ~200 ms for it."""
    with prompt_sdk_threads():
        yield


@pytest.fixture
def rig():
    clock = Clock()
    board = ButtonBoard(now_s=clock())
    bus = Bus.from_models([(1, "XL330-M288")], board=board, clock=clock)
    server = PtyServer(bus).start()
    port = PortHandler(server.port)
    assert port.openPort()
    yield board, bus, port, PacketHandler(2.0), clock
    port.closePort()
    server.close()


def test_ping_and_broadcast_ping(rig):
    board, bus, port, ph, _ = rig
    assert ph.ping(port, BOARD) == (5100, COMM_SUCCESS, 0)
    found, result = ph.broadcastPing(port)
    assert result == COMM_SUCCESS and found[BOARD] == [5100, 1] and 1 in found


def test_reads_writes_and_their_errors(rig):
    board, bus, port, ph, _ = rig
    assert ph.read1ByteTxRx(port, BOARD, 7) == (BOARD, COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, BOARD, 80) == (20, COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, BOARD, 65, 2) == (COMM_SUCCESS, 0)
    assert board.led_mode == 2
    assert ph.write1ByteTxRx(port, BOARD, 65, 9) == (COMM_SUCCESS, 4)      # data range
    assert ph.write2ByteTxRx(port, BOARD, 0, 1) == (COMM_SUCCESS, 7)       # model number: access
    assert ph.write1ByteTxRx(port, BOARD, 134, 1) == (COMM_SUCCESS, 7)     # button state: access
    # past 136 (the SDK slices the CRC bytes in as "data" when none came: check only the error)
    assert ph.readTxRx(port, BOARD, 130, 8)[1:] == (COMM_SUCCESS, 4)
    assert ph.regWriteTxRx(port, BOARD, 65, 1, [1]) == (COMM_SUCCESS, 2)   # unsupported
    assert board.led_mode == 2


def test_press_seen_through_the_sdk_sync_read(rig):
    board, bus, port, ph, clock = rig
    read = GroupSyncRead(port, ph, 132, 4)
    assert read.addParam(1) and read.addParam(BOARD)
    assert read.txRxPacket() == COMM_SUCCESS
    assert read.getData(BOARD, 132, 2) == 0
    for _ in range(3):                   # press() / release() without a time: the last tick's
        board.press()
        clock.t += 0.030
        board.tick(clock())
        board.release()
        clock.t += 0.030
        board.tick(clock())
    assert read.txRxPacket() == COMM_SUCCESS
    assert (read.getData(BOARD, 132, 2), read.getData(BOARD, 134, 1)) == (3, 0)
    board.press()
    clock.t += 0.010                     # not yet debounced
    assert read.txRxPacket() == COMM_SUCCESS
    assert read.getData(BOARD, 134, 1) == 0
    clock.t += 0.015                     # the bus ticks the board before each packet
    assert read.txRxPacket() == COMM_SUCCESS
    assert (read.getData(BOARD, 132, 2), read.getData(BOARD, 134, 1)) == (4, 1)


def test_id_change_reboot_and_factory_reset(rig):
    board, bus, port, ph, _ = rig
    assert ph.write1ByteTxRx(port, BOARD, 7, 42) == (COMM_SUCCESS, 0)
    assert ph.ping(port, BOARD)[1] == COMM_RX_TIMEOUT
    assert ph.ping(port, 42) == (5100, COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 42, 65, 3) == (COMM_SUCCESS, 0)
    assert ph.reboot(port, 42) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 42, 65) == (1, COMM_SUCCESS, 0)        # RAM back to default
    assert ph.factoryReset(port, 42, 0x01) == (COMM_SUCCESS, 0)          # all but ID
    assert ph.ping(port, 42) == (5100, COMM_SUCCESS, 0)
    assert ph.factoryReset(port, 42, 0xFF) == (COMM_SUCCESS, 0)          # all
    assert ph.ping(port, BOARD) == (5100, COMM_SUCCESS, 0)


def test_status_return_level(rig):
    board, bus, port, ph, _ = rig
    assert ph.write1ByteTxRx(port, BOARD, 68, 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, BOARD, 65, 4)[0] == COMM_RX_TIMEOUT   # writes go unanswered
    assert board.led_mode == 4
    assert ph.read1ByteTxRx(port, BOARD, 65) == (4, COMM_SUCCESS, 0)     # reads still answered
