"""Every Protocol 2.0 instruction and error path, driven by the real dynamixel-sdk over the pty."""

from __future__ import annotations

import pytest
from dynamixel_sdk import (COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS, GroupBulkRead, GroupBulkWrite, GroupSyncRead,
                           GroupSyncWrite, port_handler)

from dxlsim import packet as P
from dxlsim.clock import ManualClock
from dxlsim.crc import crc16
from waiting import wait_for

XL330, XL430 = "XL330-M288", "XL430-W250"
ADDR_ID, ADDR_BAUD, ADDR_RDT, ADDR_MODE, ADDR_OFFSET = 7, 8, 9, 11, 20
ADDR_CURRENT_LIMIT, ADDR_MAX_POS, ADDR_MIN_POS = 38, 48, 52
ADDR_TORQUE, ADDR_LED, ADDR_SRL, ADDR_REG, ADDR_HWERR = 64, 65, 68, 69, 70
ADDR_GOAL_CURRENT, ADDR_PROFILE_VEL, ADDR_GOAL, ADDR_MOVING = 102, 112, 116, 122
ADDR_LOAD, ADDR_VELOCITY, ADDR_PRESENT = 126, 128, 132


def u32(v: int) -> int:
    return v & 0xFFFFFFFF


def s32(v: int) -> int:
    return v - (1 << 32) if v & 0x80000000 else v


def raw_txrx(sim, pkt: bytes, stuffed: bool = True):
    """Send our own (correctly stuffed) packet and read one status with the SDK's rxPacket."""
    sim.port.clearPort()
    sim.port.writePort(pkt)
    sim.port.setPacketTimeoutMillis(2 * port_handler.LATENCY_TIMER + 2)  # as the SDK budgets a status
    status, result = sim.ph.rxPacket(sim.port, not stuffed)
    assert result == COMM_SUCCESS, sim.ph.getTxRxResult(result)
    return status, result


# ------------------------------------------------------------------ ping
def test_ping_reports_model_number_and_firmware(sim):
    assert sim.ph.ping(sim.port, 1) == (1200, COMM_SUCCESS, 0)
    assert sim.ph.ping(sim.port, 4) == (1060, COMM_SUCCESS, 0)
    assert sim.ph.ping(sim.port, 9)[1] == COMM_RX_TIMEOUT
    assert sim.ph.read1ByteTxRx(sim.port, 1, 6) == (52, COMM_SUCCESS, 0)


def test_broadcast_ping_answers_every_device_in_id_order(make_sim):
    sim = make_sim([(9, XL330), (2, XL430), (5, XL330)])
    found, result = sim.ph.broadcastPing(sim.port)
    assert result == COMM_SUCCESS
    assert list(found) == [2, 5, 9]  # the SDK keeps wire order
    assert found[2] == [1060, 46] and found[9] == [1200, 52]


# ------------------------------------------------------------ read/write
def test_read_and_write_signed_items_in_twos_complement(sim):
    ph, port = sim.ph, sim.port
    assert ph.write4ByteTxRx(port, 1, ADDR_OFFSET, u32(-100)) == (COMM_SUCCESS, 0)
    offset, result, error = ph.read4ByteTxRx(port, 1, ADDR_OFFSET)
    assert (s32(offset), result, error) == (-100, COMM_SUCCESS, 0)
    assert s32(ph.read4ByteTxRx(port, 1, ADDR_PRESENT)[0]) == 2048 - 100


def test_read_spanning_items_and_gaps(sim):
    data, result, error = sim.ph.readTxRx(sim.port, 1, 0, 20)
    assert (result, error) == (COMM_SUCCESS, 0)
    assert data[0] | data[1] << 8 == 1200 and data[7] == 1 and data[11] == 3 and data[14:20] == [0] * 6


def test_eeprom_is_locked_while_torque_is_on(sim):
    ph, port = sim.ph, sim.port
    assert ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, ADDR_MODE, 4) == (COMM_SUCCESS, P.ERR_ACCESS)
    assert ph.write1ByteTxRx(port, 1, ADDR_ID, 7) == (COMM_SUCCESS, P.ERR_ACCESS)
    assert ph.read1ByteTxRx(port, 1, ADDR_MODE)[0] == 3
    assert ph.write1ByteTxRx(port, 1, ADDR_LED, 1) == (COMM_SUCCESS, 0)  # RAM stays writable
    assert ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 0) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, ADDR_MODE, 4) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, ADDR_MODE)[0] == 4


@pytest.mark.parametrize("address, data, error", [
    (ADDR_PRESENT, [0, 8, 0, 0], P.ERR_ACCESS),          # read-only item
    (14, [0], P.ERR_ACCESS),                              # undefined address
    (ADDR_LED, [1, 0, 0], P.ERR_ACCESS),                  # runs into the gap 66..67
    (300, [0], P.ERR_DATA_RANGE),                         # past the end of the table
    (ADDR_GOAL + 1, [0, 8], P.ERR_DATA_LENGTH),           # starts inside an item
    (ADDR_GOAL, [0, 8], P.ERR_DATA_LENGTH),               # half an item
    (ADDR_MODE, [2], P.ERR_DATA_RANGE),                   # not an operating mode
    (ADDR_TORQUE, [2], P.ERR_DATA_RANGE),
    (ADDR_GOAL_CURRENT, [0x10, 0x27], P.ERR_DATA_RANGE),  # 10000 mA
    (ADDR_GOAL, [0x00, 0x10, 0, 0], P.ERR_DATA_LIMIT),    # 4096 > Max Position Limit
])
def test_write_errors_and_nothing_is_written(sim, address, data, error):
    before = bytes(sim.servo(1).mem.bytes)
    assert sim.ph.writeTxRx(sim.port, 1, address, len(data), data) == (COMM_SUCCESS, error)
    assert bytes(sim.servo(1).mem.bytes) == before


def test_data_limit_follows_the_configured_limits(sim):
    ph, port = sim.ph, sim.port
    assert ph.write2ByteTxRx(port, 1, ADDR_CURRENT_LIMIT, 500) == (COMM_SUCCESS, 0)
    assert ph.write2ByteTxRx(port, 1, ADDR_GOAL_CURRENT, 600) == (COMM_SUCCESS, P.ERR_DATA_LIMIT)
    assert ph.write2ByteTxRx(port, 1, ADDR_GOAL_CURRENT, u32(-400) & 0xFFFF) == (COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, ADDR_MAX_POS, 3000) == (COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, ADDR_GOAL, 3001) == (COMM_SUCCESS, P.ERR_DATA_LIMIT)
    assert ph.write4ByteTxRx(port, 1, ADDR_GOAL, 3000) == (COMM_SUCCESS, 0)


def test_models_differ_at_38_102_and_126(sim):
    ph, port = sim.ph, sim.port
    assert ph.read2ByteTxRx(port, 1, ADDR_CURRENT_LIMIT) == (1750, COMM_SUCCESS, 0)
    assert ph.read2ByteTxRx(port, 4, ADDR_CURRENT_LIMIT) == (0, COMM_SUCCESS, 0)  # a gap on the XL430
    assert ph.write2ByteTxRx(port, 4, ADDR_CURRENT_LIMIT, 100) == (COMM_SUCCESS, P.ERR_ACCESS)
    assert ph.write2ByteTxRx(port, 4, ADDR_GOAL_CURRENT, 100) == (COMM_SUCCESS, P.ERR_ACCESS)
    assert ph.write2ByteTxRx(port, 1, ADDR_GOAL_CURRENT, 100) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 4, ADDR_MODE, 5) == (COMM_SUCCESS, P.ERR_DATA_RANGE)  # XL330 only
    assert sim.servo(1).table.owner(126).name == "Present Current"
    assert sim.servo(4).table.owner(126).name == "Present Load"


def test_read_error_has_no_data_and_the_sdk_helpers_raise(sim):
    data, result, error = sim.ph.readTxRx(sim.port, 1, 250, 4)
    assert (result, error) == (COMM_SUCCESS, P.ERR_DATA_RANGE)
    assert len(data) == 2  # SDK fault: with no data its slice returns the status's two CRC bytes
    with pytest.raises(IndexError):  # SDK fault (docs/REFERENCE.md): readNByteTxRx indexes missing data
        sim.ph.read4ByteTxRx(sim.port, 1, 250)


def test_unknown_instruction_is_an_instruction_error(sim):
    status, result = raw_txrx(sim, P.encode(1, 0x07))
    assert result == COMM_SUCCESS and status[8] == P.ERR_INSTRUCTION


def test_broadcast_write_applies_to_all_without_reply(sim):
    assert sim.ph.write1ByteTxRx(sim.port, P.BROADCAST_ID, ADDR_LED, 1)[0] == COMM_SUCCESS
    sim.served()
    assert sim.port.getBytesAvailable() == 0
    assert [sim.ph.read1ByteTxRx(sim.port, i, ADDR_LED)[0] for i in (1, 2, 3, 4)] == [1, 1, 1, 1]


def test_the_sdk_stuffing_bug_reaches_no_device_but_a_stuffed_packet_does(sim):
    ph, port = sim.ph, sim.port
    ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 0)
    assert ph.write1ByteTxRx(port, 1, ADDR_MODE, 4) == (COMM_SUCCESS, 0)  # extended position: any goal
    value = 0xFFFDFFFF  # -131073: little-endian bytes FF FF FD FF need stuffing
    result, _ = ph.write4ByteTxRx(port, 1, ADDR_GOAL, value)
    assert result != COMM_SUCCESS  # the SDK sent it unstuffed (docs/REFERENCE.md): the servo dropped it
    assert sim.servo(1).mem.get("Goal Position") != -131073
    status, result = raw_txrx(sim, P.encode(1, P.WRITE, bytes([ADDR_GOAL, 0]) + value.to_bytes(4, "little")))
    assert result == COMM_SUCCESS and status[8] == 0
    assert sim.servo(1).mem.get("Goal Position") == -131073


# ------------------------------------------------------- reg write/action
def test_reg_write_waits_for_action(sim):
    ph, port = sim.ph, sim.port
    assert ph.regWriteTxRx(port, 1, ADDR_LED, 1, [1]) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, ADDR_LED)[0] == 0
    assert ph.read1ByteTxRx(port, 1, ADDR_REG)[0] == 1
    assert ph.action(port, 1) == COMM_SUCCESS
    status, result = ph.rxPacket(port, False)  # SDK fault: action() leaves its status unread; drain it
    assert result == COMM_SUCCESS and status[4] == 1 and status[8] == 0
    assert ph.read1ByteTxRx(port, 1, ADDR_LED) == (1, COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, ADDR_REG)[0] == 0


def test_broadcast_action_and_action_without_reg_write(sim):
    ph, port = sim.ph, sim.port
    for i in (1, 2):
        ph.regWriteTxRx(port, i, ADDR_LED, 1, [1])
    assert ph.action(port, P.BROADCAST_ID) == COMM_SUCCESS
    sim.served()
    assert port.getBytesAvailable() == 0  # broadcast: no replies
    assert [ph.read1ByteTxRx(port, i, ADDR_LED)[0] for i in (1, 2, 3)] == [1, 1, 0]
    ph.action(port, 3)
    status, result = ph.rxPacket(port, False)
    assert result == COMM_SUCCESS and status[8] == P.ERR_INSTRUCTION


def test_reg_write_checks_like_write(sim):
    assert sim.ph.regWriteTxRx(sim.port, 1, ADDR_MODE, 1, [2]) == (COMM_SUCCESS, P.ERR_DATA_RANGE)
    assert sim.ph.read1ByteTxRx(sim.port, 1, ADDR_REG)[0] == 0


# ---------------------------------------------------- reset/reboot/clear
def _configure(sim, dxl_id=1):
    ph, port = sim.ph, sim.port
    assert ph.write1ByteTxRx(port, dxl_id, ADDR_BAUD, 3) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, dxl_id, ADDR_MODE, 4) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, dxl_id, ADDR_ID, 7) == (COMM_SUCCESS, 0)


@pytest.mark.parametrize("option, expect_id, expect_baud", [(0x02, 7, 3), (0x01, 7, 1), (0xFF, 1, 1)])
def test_factory_reset_options(sim, option, expect_id, expect_baud):
    ph, port = sim.ph, sim.port
    sim.servo(1).mem.set("ID", 9)  # keep ID 1 free for the 0xFF case
    _configure(sim, 9)
    assert ph.factoryReset(port, 7, option) == (COMM_SUCCESS, 0)
    servo = sim.bus.servos[0]
    assert (servo.id, servo.mem.get("Baud Rate"), servo.mode) == (expect_id, expect_baud, 3)
    assert servo.mem.get("Return Delay Time") == 250
    assert ph.ping(port, expect_id)[1] == COMM_SUCCESS


def test_broadcast_factory_reset_all_is_refused(sim):
    _configure(sim, 1)
    assert sim.ph.factoryReset(sim.port, P.BROADCAST_ID, 0xFF)[0] == COMM_SUCCESS
    sim.served()
    assert sim.bus.servos[0].id == 7  # unchanged: resetting every ID to 1 at once would collide
    sim.ph.factoryReset(sim.port, P.BROADCAST_ID, 0x01)
    sim.served()
    assert sim.bus.servos[0].id == 7 and sim.bus.servos[0].mode == 3


def test_reboot_resets_ram_and_single_turn(sim):
    ph, port = sim.ph, sim.port
    servo = sim.servo(1)
    ph.write1ByteTxRx(port, 1, ADDR_LED, 1)
    servo.hand_set_shaft_ticks(2048 + 2 * 4096 + 100)  # two turns by hand, torque off
    assert s32(ph.read4ByteTxRx(port, 1, ADDR_PRESENT)[0]) == 2048 + 2 * 4096 + 100
    assert ph.reboot(port, 1) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, ADDR_LED)[0] == 0
    assert s32(ph.read4ByteTxRx(port, 1, ADDR_PRESENT)[0]) == 2148


def test_clear_multi_turn_and_its_refusal_while_moving(sim, clock):
    ph, port = sim.ph, sim.port
    sim.servo(1).hand_set_shaft_ticks(2048 - 4096 - 48)
    assert s32(ph.read4ByteTxRx(port, 1, ADDR_PRESENT)[0]) == -2096
    assert ph.clearMultiTurn(port, 1) == (COMM_SUCCESS, 0)
    assert s32(ph.read4ByteTxRx(port, 1, ADDR_PRESENT)[0]) == 2000
    ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 1)
    ph.write4ByteTxRx(port, 1, ADDR_PROFILE_VEL, 20)
    ph.write4ByteTxRx(port, 1, ADDR_GOAL, 4000)
    assert ph.read1ByteTxRx(port, 1, ADDR_MOVING)[0] == 1
    assert ph.clearMultiTurn(port, 1) == (COMM_SUCCESS, P.ERR_RESULT_FAIL)
    status, result = raw_txrx(sim, P.encode(1, P.CLEAR, bytes([1, 2, 3, 4, 5])))
    assert status[8] == P.ERR_DATA_RANGE


# ------------------------------------------------------------ group I/O
def test_sync_read_and_sync_write_of_26_servos(make_sim, clock):
    sim = make_sim([(i, XL330) for i in range(1, 27)], clock=clock)
    ph, port = sim.ph, sim.port
    write = GroupSyncWrite(port, ph, ADDR_TORQUE, 1)
    for i in range(1, 27):
        write.addParam(i, [1])
    assert write.txPacket() == COMM_SUCCESS
    goals = GroupSyncWrite(port, ph, ADDR_GOAL, 4)
    for i in range(1, 27):
        goals.addParam(i, list((1000 + 100 * i).to_bytes(4, "little")))
    assert goals.txPacket() == COMM_SUCCESS
    sim.served()
    clock.advance(5.0)
    read = GroupSyncRead(port, ph, ADDR_PRESENT, 4)
    for i in range(1, 27):
        read.addParam(i)
    assert read.txRxPacket() == COMM_SUCCESS
    assert [read.getData(i, ADDR_PRESENT, 4) for i in range(1, 27)] == [1000 + 100 * i for i in range(1, 27)]
    assert read.fastSyncRead() == COMM_SUCCESS
    assert [read.getData(i, ADDR_PRESENT, 4) for i in range(1, 27)] == [1000 + 100 * i for i in range(1, 27)]


def test_sync_read_replies_in_the_order_of_the_id_list(make_sim):
    sim = make_sim([(1, XL330), (2, XL330), (3, XL330)])
    for i in (1, 2, 3):
        sim.servo(i).set_present_ticks(100 * i)
    sim.port.clearPort()
    sim.port.writePort(P.encode(P.BROADCAST_ID, P.SYNC_READ, bytes([ADDR_PRESENT, 0, 4, 0, 3, 1, 2])))
    wait_for(lambda: sim.port.getBytesAvailable() >= 3 * 15, "three 15-byte statuses")
    frames = P.StreamParser().feed(sim.port.readPort(1000))
    assert [(f.id, int.from_bytes(f.data, "little")) for f in frames] == [(3, 300), (1, 100), (2, 200)]


def test_fast_sync_read_is_one_chained_packet(make_sim):
    """One status (ID 0xFE, unstuffed): per device ERR ID DATA CRC, each CRC running over the packet so far."""
    sim = make_sim([(3, XL330), (7, XL330)])
    sim.servo(3).set_present_ticks(166)
    sim.servo(7).set_present_ticks(2079)
    status, result = raw_txrx(sim, P.encode(P.BROADCAST_ID, P.FAST_SYNC_READ, bytes([ADDR_PRESENT, 0, 4, 0, 3, 7])),
                              stuffed=False)
    assert result == COMM_SUCCESS  # the SDK checked the last CRC over the whole packet
    raw = bytes(status)
    assert raw[:8].hex(" ") == "ff ff fd 00 fe 11 00 55"
    assert raw[8:14] == bytes([0, 3, 0xA6, 0, 0, 0]) and raw[16:22] == bytes([0, 7, 0x1F, 0x08, 0, 0])
    first = crc16(raw[:14])
    assert raw[14:16] == bytes([first & 0xFF, first >> 8])


def test_bulk_read_bulk_write_and_fast_bulk_read(sim, clock):
    ph, port = sim.ph, sim.port
    bw = GroupBulkWrite(port, ph)
    assert bw.addParam(1, ADDR_LED, 1, [1])
    assert bw.addParam(4, ADDR_OFFSET, 4, list(u32(-50).to_bytes(4, "little")))
    assert bw.txPacket() == COMM_SUCCESS
    sim.served()
    br = GroupBulkRead(port, ph)
    assert br.addParam(1, ADDR_LED, 1)
    assert br.addParam(4, ADDR_PRESENT, 4)
    assert br.addParam(2, 0, 2)
    assert br.txRxPacket() == COMM_SUCCESS
    assert br.getData(1, ADDR_LED, 1) == 1
    assert s32(br.getData(4, ADDR_PRESENT, 4)) == 1998
    assert br.getData(2, 0, 2) == 1200
    assert br.fastBulkRead() == COMM_SUCCESS
    assert (br.getData(1, ADDR_LED, 1), s32(br.getData(4, ADDR_PRESENT, 4)), br.getData(2, 0, 2)) == (1, 1998, 1200)


def test_sync_and_bulk_writes_skip_unlisted_and_erroneous_servos(sim):
    w = GroupSyncWrite(sim.port, sim.ph, ADDR_MODE, 1)
    w.addParam(1, [2])  # out of range: silently refused (sync write has no status)
    w.addParam(2, [4])
    assert w.txPacket() == COMM_SUCCESS
    sim.served()
    assert [sim.servo(i).mode for i in (1, 2, 3)] == [3, 4, 3]
    # Bulk write: each listed servo its own item; an erroneous group is refused alone.
    offsets = [sim.servo(i).mem.get("Homing Offset") for i in (1, 2, 3)]
    bw = GroupBulkWrite(sim.port, sim.ph)
    assert bw.addParam(1, ADDR_MODE, 1, [2])  # out of range again
    assert bw.addParam(3, ADDR_OFFSET, 4, list(u32(-70).to_bytes(4, "little")))
    assert bw.txPacket() == COMM_SUCCESS
    sim.served()
    assert [sim.servo(i).mode for i in (1, 2, 3)] == [3, 4, 3]
    assert [sim.servo(i).mem.get("Homing Offset") for i in (1, 2, 3)] == [offsets[0], offsets[1], -70]


# ------------------------------------------------ status return level
def test_status_return_level_0_answers_only_ping(sim):
    ph, port = sim.ph, sim.port
    assert ph.write1ByteTxRx(port, 1, ADDR_SRL, 0) == (COMM_SUCCESS, 0)
    assert ph.ping(port, 1)[1] == COMM_SUCCESS
    assert ph.read1ByteTxRx(port, 1, ADDR_LED)[1] == COMM_RX_TIMEOUT
    assert ph.write1ByteTxRx(port, 1, ADDR_LED, 1)[0] == COMM_RX_TIMEOUT
    assert sim.servo(1).mem.get("LED") == 1  # applied all the same
    read = GroupSyncRead(port, ph, ADDR_LED, 1)
    read.addParam(1)
    assert read.txRxPacket() == COMM_RX_TIMEOUT


def test_status_return_level_1_answers_ping_and_reads(sim):
    ph, port = sim.ph, sim.port
    assert ph.write1ByteTxRx(port, 2, ADDR_SRL, 1) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 2, ADDR_SRL) == (1, COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 2, ADDR_LED, 1)[0] == COMM_RX_TIMEOUT
    assert ph.read1ByteTxRx(port, 2, ADDR_LED) == (1, COMM_SUCCESS, 0)
    read = GroupSyncRead(port, ph, ADDR_LED, 1)
    read.addParam(2)
    assert read.txRxPacket() == COMM_SUCCESS and read.getData(2, ADDR_LED, 1) == 1
    assert ph.reboot(port, 2)[0] == COMM_RX_TIMEOUT


def test_return_delay_time_orders_and_delays_replies(make_sim):
    """Each status waits its device's Return Delay Time, in the order of the ID list (3, 1, 2: the
    SDK reads the replies in that order and fails otherwise), on simulated time: exact."""
    def exchange_s(rdt: int) -> float:
        clock = ManualClock(auto=True)
        sim = make_sim([(1, XL330), (2, XL330), (3, XL330)], rdt=rdt, server_clock=clock)
        read = GroupSyncRead(sim.port, sim.ph, ADDR_PRESENT, 4)
        for i in (3, 1, 2):
            read.addParam(i)
        t0 = clock()
        assert read.txRxPacket() == COMM_SUCCESS
        return clock() - t0

    assert exchange_s(250) == pytest.approx(3 * 500e-6, abs=1e-12)  # 250 x 2 us each, the factory default
    assert exchange_s(0) == 0.0


# ------------------------------------------------- hardware error/alert
def test_alert_bit_and_shutdown_held_until_reboot(sim):
    ph, port = sim.ph, sim.port
    ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 1)
    sim.bus.fault("hwerror", 1, 0x20)
    model, result, error = ph.ping(port, 1)
    assert (model, result) == (1200, COMM_SUCCESS) and error & P.ALERT
    assert ph.read1ByteTxRx(port, 1, ADDR_HWERR) == (0x20, COMM_SUCCESS, P.ALERT)
    assert ph.read1ByteTxRx(port, 1, ADDR_TORQUE)[0] == 0
    assert ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 1) == (COMM_SUCCESS, P.ALERT)
    assert ph.read1ByteTxRx(port, 1, ADDR_TORQUE)[0] == 0  # held off
    assert ph.reboot(port, 1) == (COMM_SUCCESS, P.ALERT)  # the reply goes out before the reboot
    assert ph.read1ByteTxRx(port, 1, ADDR_HWERR) == (0, COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 1) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, ADDR_TORQUE)[0] == 1


def test_byte_time_paces_replies_at_the_baud_rate(make_sim):
    clock = ManualClock(auto=True)
    sim = make_sim([(i, XL330) for i in range(1, 11)], byte_time=True, server_clock=clock)
    assert sim.port.setBaudRate(115200)  # the client's baud on the slave side is accepted
    read = GroupSyncRead(sim.port, sim.ph, ADDR_PRESENT, 4)
    for i in range(1, 11):
        read.addParam(i)
    t0 = clock()
    assert read.txRxPacket() == COMM_SUCCESS
    request = 14 + 10  # a Sync Read's header, start and length, CRC, and one byte per ID
    assert clock() - t0 == pytest.approx((request + 10 * 15) * 10 / 115200)  # then ten 15-byte statuses


def test_enforced_baud_rates_as_a_scan_meets_them(make_sim):
    sim = make_sim([(1, XL330), (2, XL330)])
    sim.server.enforce_baud = True
    sim.servo(2).mem.set("Baud Rate", 3)  # 1 Mbps; servo 1 keeps the factory 57600
    ph, port = sim.ph, sim.port
    assert port.setBaudRate(1000000)
    assert ph.ping(port, 2)[1] == COMM_SUCCESS and ph.ping(port, 1)[1] == COMM_RX_TIMEOUT
    assert port.setBaudRate(57600)
    assert ph.ping(port, 1)[1] == COMM_SUCCESS and ph.ping(port, 2)[1] == COMM_RX_TIMEOUT
    assert ph.write1ByteTxRx(port, 1, ADDR_BAUD, 3) == (COMM_SUCCESS, 0)  # answered at the old speed
    assert ph.ping(port, 1)[1] == COMM_RX_TIMEOUT
    assert port.setBaudRate(1000000)
    assert ph.ping(port, 1)[1] == COMM_SUCCESS


def test_clients_may_reopen_the_port_and_stop_reading(make_sim):
    sim = make_sim([(1, XL330)])
    for _ in range(600):  # 90 kB of statuses nobody reads: more than the pty holds
        sim.port.writePort(P.encode(1, P.READ, bytes([0, 0, 140, 0])))
    wait_for(lambda: sim.server.packets == 600, "the server serves every request")
    assert sim.server.packets == 600 and sim.server.dropped_bytes > 0  # it flushed instead of blocking
    sim.port.closePort()
    assert sim.port.openPort()  # a new client flushes what is left
    assert sim.ph.ping(sim.port, 1)[:2] == (1200, COMM_SUCCESS)


def test_secondary_id_is_obeyed_without_a_status(sim):
    ph, port = sim.ph, sim.port
    for i in (1, 2):
        assert ph.write1ByteTxRx(port, i, 12, 30) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 30, ADDR_LED, 1)[0] == COMM_RX_TIMEOUT  # no status for a secondary ID
    assert [sim.servo(i).mem.get("LED") for i in (1, 2, 3)] == [1, 1, 0]
    assert ph.ping(port, 30)[1] == COMM_RX_TIMEOUT


def test_protocol_type_1_stops_protocol_2_replies(sim):
    assert sim.ph.write1ByteTxRx(sim.port, 3, 13, 1) == (COMM_SUCCESS, 0)
    assert sim.ph.ping(sim.port, 3)[1] == COMM_RX_TIMEOUT


def test_indirect_addressing_reads_and_writes_through(sim):
    """Map Indirect Data 1..5 to Torque Enable and Present Position, as hosts do for one-read polling."""
    ph, port = sim.ph, sim.port
    sim.servo(1).set_present_ticks(0x1234)
    targets = [ADDR_TORQUE] + [ADDR_PRESENT + k for k in range(4)]
    for k, target in enumerate(targets):
        assert ph.write2ByteTxRx(port, 1, 168 + 2 * k, target) == (COMM_SUCCESS, 0)
    data, result, error = ph.readTxRx(port, 1, 224, 5)
    assert (result, error) == (COMM_SUCCESS, 0) and data == [0, 0x34, 0x12, 0, 0]
    assert ph.write1ByteTxRx(port, 1, 224, 1) == (COMM_SUCCESS, 0)  # torque on through Indirect Data 1
    assert sim.servo(1).torque_on
    assert ph.writeTxRx(port, 1, 225, 2, [0, 0]) == (COMM_SUCCESS, P.ERR_ACCESS)  # Present Position is read-only
    assert ph.write2ByteTxRx(port, 1, 170, 60) == (COMM_SUCCESS, P.ERR_DATA_RANGE)  # below 64


def test_indirect_writes_need_whole_items(sim):
    ph, port = sim.ph, sim.port
    for k in range(4):
        ph.write2ByteTxRx(port, 1, 168 + 2 * k, ADDR_GOAL + k)
    assert ph.writeTxRx(port, 1, 224, 2, [0x00, 0x09]) == (COMM_SUCCESS, P.ERR_DATA_LENGTH)
    assert ph.writeTxRx(port, 1, 224, 4, [0x00, 0x09, 0, 0]) == (COMM_SUCCESS, 0)
    assert sim.servo(1).mem.get("Goal Position") == 0x900


def test_the_sdk_fast_bulk_read_misreads_when_a_parameter_byte_equals_an_id(sim):
    """SDK fault: fastBulkReadRx finds each ID with param.index() over the flat (ID, addr, len) list."""
    br = GroupBulkRead(sim.port, sim.ph)
    assert br.addParam(3, ADDR_LED, 1)  # its length byte, 1, is also the next group's ID
    assert br.addParam(1, 2, 4)  # so the SDK takes this group's address (2) for its length
    assert br.fastBulkRead() == COMM_RX_CORRUPT
    assert br.txRxPacket() == COMM_SUCCESS  # the plain Bulk Read is fine
    params = bytes([3, ADDR_LED, 0, 1, 0, 1, 2, 0, 4, 0])
    status, result = raw_txrx(sim, P.encode(P.BROADCAST_ID, P.FAST_BULK_READ, params), stuffed=False)
    raw = bytes(status)  # ... and the wire carried the right bytes
    assert raw[8:11] == bytes([0, 3, 0]) and raw[13:19] == bytes([0, 1, 0, 0, 0, 0])


def test_broadcast_reg_write_then_one_action(sim):
    ph, port = sim.ph, sim.port
    assert ph.regWriteTxOnly(port, P.BROADCAST_ID, ADDR_LED, 1, [1]) == COMM_SUCCESS
    sim.served()
    assert [sim.servo(i).mem.get("Registered Instruction") for i in (1, 2, 3, 4)] == [1, 1, 1, 1]
    assert [sim.servo(i).mem.get("LED") for i in (1, 2, 3, 4)] == [0, 0, 0, 0]
    assert ph.action(port, P.BROADCAST_ID) == COMM_SUCCESS
    sim.served()
    assert [sim.servo(i).mem.get("LED") for i in (1, 2, 3, 4)] == [1, 1, 1, 1]
