"""Faults, each seeded, and host retries through the real SDK."""

from __future__ import annotations

import select

import pytest
from dynamixel_sdk import COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS, GroupSyncRead, port_handler

from dxlsim.clock import ManualClock
from waiting import HANG_GUARD_S, wait_for

XL330 = "XL330-M288"


@pytest.fixture
def quick_timeouts():
    """Retries make a test robust to a slow reply; the SDK's default timeout keeps it quick."""
    saved = port_handler.LATENCY_TIMER
    port_handler.LATENCY_TIMER = 16
    yield
    port_handler.LATENCY_TIMER = saved
PRESENT, GOAL, LED = 132, 116, 65


def read_with_retries(sim, dxl_id, address=PRESENT, tries=30):
    """(value, failed attempts): what a careful host does."""
    for k in range(tries):
        value, result, error = sim.ph.read4ByteTxRx(sim.port, dxl_id, address)
        if result == COMM_SUCCESS:
            return value, k
    raise AssertionError(f"no reply from {dxl_id} in {tries} tries")


def bus_of(make_sim, n=4, **kw):
    sim = make_sim([(i, XL330) for i in range(1, n + 1)], **kw)
    for i in range(1, n + 1):
        sim.servo(i).set_present_ticks(1000 + i)
    return sim


@pytest.mark.usefixtures("quick_timeouts")
@pytest.mark.parametrize(
    "fault, seed",
    [(("drop", 0.3, 11), 1), (("corrupt", 0.03, 5), 0)],
    ids=["dropped replies are retried", "corrupted replies never pass as data"],
)
def test_faulty_replies_are_retried_and_values_stay_right(make_sim, fault, seed):
    sim = bus_of(make_sim, seed=seed)
    sim.bus.fault(*fault)
    failures = 0
    for k in range(16):
        dxl_id = 1 + k % 4
        value, failed = read_with_retries(sim, dxl_id)
        assert value == 1000 + dxl_id
        failures += failed
    assert failures > 0  # the fault did happen


@pytest.mark.usefixtures("quick_timeouts")
def test_corrupted_instructions_never_change_state(make_sim):
    sim = bus_of(make_sim, n=2)
    sim.bus.fault("corrupt", 0.03, 9, "rx")
    failures = 0
    previous = sim.servo(1).mem.get("Goal Position")
    other = bytes(sim.servo(2).mem.bytes)
    for goal in range(1500, 1514):
        for k in range(30):
            result, error = sim.ph.write4ByteTxRx(sim.port, 1, GOAL, goal)
            if result == COMM_SUCCESS:
                break
            failures += 1
            # a lost instruction left the old goal; a lost reply, the new one; nothing else
            assert sim.servo(1).mem.get("Goal Position") in (previous, goal)
        assert sim.servo(1).mem.get("Goal Position") == goal
        previous = goal
    assert bytes(sim.servo(2).mem.bytes) == other
    assert failures > 0


def wait_readable(port) -> None:
    """Until the bytes the server wrote reach the host's side of the pty (the kernel passes them on
    asynchronously); the limit only turns a hang into a failure, the bytes are due at once."""
    assert select.select([port.ser.fileno()], [], [], HANG_GUARD_S)[0], "the server wrote nothing"


def holding(sim, n: int) -> None:
    """Until the server has taken the ``n``-th request in (it then holds that reply for the clock):
    on a loaded machine it may do so only after the SDK gave up, and the clock must not move first."""
    wait_for(lambda: sim.server.packets >= n, f"the server takes request {n}")


def test_a_late_reply_is_flushed_not_taken_for_the_next_one(make_sim):
    clock = ManualClock()
    sim = bus_of(make_sim, n=2, server_clock=clock)
    sim.bus.fault("delay", 0.3)
    # the simulated time does not move while the SDK waits: the reply is still held when it gives up
    assert sim.ph.read4ByteTxRx(sim.port, 1, PRESENT)[1] == COMM_RX_TIMEOUT
    holding(sim, 1)
    assert sim.port.getBytesAvailable() == 0
    clock.advance(0.3)  # the late status now arrives
    wait_readable(sim.port)
    sim.bus.fault("clear")
    sim.servo(1).set_present_ticks(1234)
    assert sim.ph.read4ByteTxRx(sim.port, 1, PRESENT) == (1234, COMM_SUCCESS, 0)  # txPacket flushed it


def test_a_late_reply_arrives_during_the_next_transaction(make_sim):
    """What a careless host meets: the late status lands after it gave up and sent its next request."""
    clock = ManualClock()
    sim = bus_of(make_sim, n=1, server_clock=clock)
    sim.bus.fault("delay", 0.05)
    assert sim.ph.read4ByteTxRx(sim.port, 1, PRESENT)[1] == COMM_RX_TIMEOUT  # gave up before the 50 ms
    holding(sim, 1)
    assert sim.port.getBytesAvailable() == 0  # nothing yet to flush
    sim.servo(1).set_present_ticks(1500)  # the doll moved meanwhile
    assert sim.ph.read4ByteTx(sim.port, 1, PRESENT) == COMM_SUCCESS  # txPacket's flush finds nothing
    clock.advance(0.05)  # the first reply is due while the host waits for the second
    wait_readable(sim.port)  # (the SDK takes bytes already there whatever its timer says)
    value, result, _ = sim.ph.read4ByteRx(sim.port, 1)
    assert (value, result) == (1001, COMM_SUCCESS)  # the first request's late answer, taken as this one's
    holding(sim, 2)
    clock.advance(0.05)
    wait_readable(sim.port)
    assert sim.ph.read4ByteRx(sim.port, 1)[:2] == (1500, COMM_SUCCESS)  # and this request's own answer follows


def test_late_replies_in_one_sync_read_do_not_add_up(make_sim):
    """Every reply 50 ms late: the read ends 50 ms late, not 4 x 50 (the others wait behind, not after)."""
    clock = ManualClock(auto=True)  # simulated time jumps to each reply's time: the elapsed time is exact
    sim = bus_of(make_sim, n=4, server_clock=clock)
    read = GroupSyncRead(sim.port, sim.ph, PRESENT, 4)
    for i in (1, 2, 3, 4):
        read.addParam(i)
    sim.bus.fault("delay", 0.05)
    t0 = clock()
    assert read.txRxPacket() == COMM_SUCCESS
    assert [read.getData(i, PRESENT, 4) for i in (1, 2, 3, 4)] == [1001, 1002, 1003, 1004]
    assert clock() - t0 == pytest.approx(0.05, abs=1e-9)


def test_a_missing_servo_is_silent_and_breaks_a_sync_read(make_sim):
    sim = bus_of(make_sim, n=3)
    sim.bus.fault("missing", 2)
    assert sim.ph.ping(sim.port, 2)[1] == COMM_RX_TIMEOUT
    assert sim.ph.write1ByteTxRx(sim.port, 2, LED, 1)[0] == COMM_RX_TIMEOUT
    assert sim.servo(2).mem.get("LED") == 0  # unpowered: nothing happens
    read = GroupSyncRead(sim.port, sim.ph, PRESENT, 4)
    for i in (1, 2, 3):
        read.addParam(i)
    assert read.txRxPacket() == COMM_RX_TIMEOUT
    assert read_with_retries(sim, 3)[0] == 1003
    sim.bus.fault("clear")
    assert read.txRxPacket() == COMM_SUCCESS


def test_a_wrong_model_number(make_sim):
    sim = bus_of(make_sim, n=1)
    sim.bus.fault("model", 1, 1060)
    assert sim.ph.ping(sim.port, 1)[0] == 1060
    assert sim.ph.read2ByteTxRx(sim.port, 1, 0)[0] == 1060
    data, result, _ = sim.ph.readTxRx(sim.port, 1, 1, 6)
    assert result == COMM_SUCCESS and data[0] == 1060 >> 8 and data[5] == 52


def test_two_servos_with_one_id_collide(make_sim):
    sim = bus_of(make_sim, n=2)
    sim.bus.fault("duplicate", 1, 2)  # servo 2 now answers as 1 too
    assert sim.ph.ping(sim.port, 2)[1] == COMM_RX_TIMEOUT
    results = {sim.ph.read4ByteTxRx(sim.port, 1, PRESENT)[1] for _ in range(3)}
    assert results <= {COMM_RX_CORRUPT, COMM_RX_TIMEOUT}  # 1001 and 1002 ANDed: garbage
    sim.bus.servos[1].set_present_ticks(1001)  # identical replies: two clocks start them apart all the same
    results = [sim.ph.read4ByteTxRx(sim.port, 1, PRESENT)[1] for _ in range(12)]
    assert COMM_RX_CORRUPT in results or COMM_RX_TIMEOUT in results  # garbled in most tries
    assert results.count(COMM_SUCCESS) < len(results) / 2  # and clean only when they start within half a bit


def test_colliding_replies_read_as_a_uart_reads_them():
    from dxlsim import packet as P
    from dxlsim.bus import OVERSAMPLE, collide

    ping = P.encode_status(1, 0, bytes([0xB0, 0x04, 46]))
    assert collide([ping], [0]) == ping
    assert collide([ping, ping], [0, OVERSAMPLE // 2]) == ping  # within half a bit: sampled as one
    assert collide([ping, ping], [0, OVERSAMPLE]) != ping  # a bit apart: garbled
    other = P.encode_status(1, 0, bytes([0xB1, 0x04, 46]))
    merged = collide([ping, other], [0, 0])  # in step: the AND of the bytes (any 0 wins)
    assert merged == bytes(a & b for a, b in zip(ping, other))


def test_faults_are_reproducible_from_their_seed(make_sim):
    outcomes = []
    for _ in range(2):
        sim = bus_of(make_sim, n=1)
        sim.bus.fault("drop", 0.5, 42)
        outcomes.append([sim.ph.ping(sim.port, 1)[1] for _ in range(6)])
    assert outcomes[0] == outcomes[1] and COMM_SUCCESS in outcomes[0] and COMM_RX_TIMEOUT in outcomes[0]
