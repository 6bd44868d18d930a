"""Raw devices beside the Python servos, doll descriptions, and the 26-servo doll read."""

from __future__ import annotations

import pytest
from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead

from dxlsim import Bus, Device, read_doll
from dxlsim import packet as P
from dxlsim.button_board import ButtonBoard

XL330 = "XL330-M288"


class EchoBoard(Device):
    """A test-local raw device: answers Ping and reads of 132..135 (press count, state) as ID 100."""

    def __init__(self, dxl_id=100):
        self.id = dxl_id
        self.press_count = 0
        self.seen: list[bytes] = []

    def feed(self, packet: bytes, now_s: float) -> bytes:
        self.seen.append(packet)
        (pkt,) = P.StreamParser().feed(packet)
        data = self.press_count.to_bytes(2, "little") + b"\x00\x00"
        if pkt.instruction == P.PING and pkt.id in (self.id, P.BROADCAST_ID):
            return P.encode_status(self.id, 0, bytes([0xEC, 0x13, 1]))
        if pkt.instruction == P.SYNC_READ and self.id in pkt.params[4:]:
            return P.encode_status(self.id, 0, data[:pkt.params[2]])
        return b""

    def press(self):
        self.press_count += 1

    def release(self):
        pass


def test_a_sync_read_of_26_servos_and_a_raw_board(make_sim):
    board = EchoBoard()
    sim = make_sim([(i, XL330) for i in range(1, 27)], board=board)
    for i in range(1, 27):
        sim.servo(i).set_present_ticks(2000 + i)
    assert sim.bus.press_button(hold_s=0, settle_s=0) == 1
    read = GroupSyncRead(sim.port, sim.ph, 132, 4)
    ids = [100] + list(range(26, 0, -1))  # the board first: replies follow the list
    for i in ids:
        read.addParam(i)
    assert read.txRxPacket() == COMM_SUCCESS
    assert read.getData(100, 132, 2) == 1
    assert [read.getData(i, 132, 4) for i in range(1, 27)] == [2000 + i for i in range(1, 27)]
    expected = P.encode(P.BROADCAST_ID, P.SYNC_READ, bytes([132, 0, 4, 0] + ids))
    assert board.seen[-1] == expected  # the raw device got the packet exactly as on the wire


def test_broadcast_ping_orders_raw_devices_by_id(make_sim):
    sim = make_sim([(101, XL330), (3, XL330)], board=EchoBoard(100))
    found, result = sim.ph.broadcastPing(sim.port)
    assert result == COMM_SUCCESS and list(found) == [3, 100, 101]
    assert found[100] == [5100, 1]


def test_snapshot_lists_every_device(make_sim):
    sim = make_sim([(1, XL330)], board=EchoBoard())
    snap = sim.bus.snapshot()
    assert snap[0] == {**snap[0], "id": 1, "model": XL330, "torque": 0, "present": 2048, "goal": 2048}
    assert snap[1]["id"] == 100 and snap[1]["model"] == "EchoBoard" and snap[1]["press_count"] == 0


def test_a_bus_from_a_doll_description(tmp_path):
    doll = tmp_path / "doll.toml"
    doll.write_text('[[servo]]\nid = 1\nmodel = "XL330-M288"\njoint = "hip_l"\n'
                    '[[servo]]\nid = 2\nmodel = "XL430-W250"\n[button]\nid = 100\n')
    assert read_doll(doll) == ([(1, XL330), (2, "XL430-W250")], 100)
    bus = Bus.from_doll(doll, button=False)
    assert [(s.id, s.model_number) for s in bus.servos] == [(1, 1200), (2, 1060)]


@pytest.mark.parametrize("text, message", [
    ('[[servo]]\nid = 1\n', "needs id and model"),
    ('[[servo]]\nid = 1\nmodel = "AX-12"\n', "unknown servo model 'AX-12'"),
    ('[[servo]\n', "cannot read the doll description"),
])
def test_bad_doll_descriptions_name_the_problem(tmp_path, text, message):
    doll = tmp_path / "doll.toml"
    doll.write_text(text)
    with pytest.raises(ValueError, match=message):
        Bus.from_doll(doll, button=False)


def test_the_firmware_button_board_in_a_26_servo_sync_read(make_sim, clock):
    """The real board (the firmware's C core via ctypes) answers beside 26 servos at 132/4."""
    board = ButtonBoard(100, now_s=clock())
    sim = make_sim([(i, XL330) for i in range(1, 27)], board=board, clock=clock)
    for i in range(1, 27):
        sim.servo(i).set_present_ticks(100 * i)
    read = GroupSyncRead(sim.port, sim.ph, 132, 4)
    for i in list(range(1, 27)) + [100]:
        read.addParam(i)
    assert read.txRxPacket() == COMM_SUCCESS
    assert read.getData(100, 132, 4) == 0
    board.press(clock())
    clock.advance(0.05)
    board.tick(clock())
    assert read.txRxPacket() == COMM_SUCCESS
    assert (read.getData(100, 132, 2), read.getData(100, 134, 1)) == (1, 1)  # counted, held
    board.release(clock())
    clock.advance(0.05)
    assert read.txRxPacket() == COMM_SUCCESS  # the bus ticks the board before each packet
    assert (read.getData(100, 132, 2), read.getData(100, 134, 1)) == (1, 0)
    assert [read.getData(i, 132, 4) for i in range(1, 27)] == [100 * i for i in range(1, 27)]
    found, result = sim.ph.broadcastPing(sim.port)
    assert result == COMM_SUCCESS and list(found) == list(range(1, 27)) + [100]
    assert found[100][0] == 5100


def test_a_doll_description_brings_the_button_board(tmp_path):
    doll = tmp_path / "doll.toml"
    doll.write_text("".join(f'[[servo]]\nid = {i}\nmodel = "XL330-M288"\n' for i in (1, 2)) + "[button]\nid = 42\n")
    bus = Bus.from_doll(doll)
    assert [d.id for d in bus.devices] == [1, 2, 42]
    assert bus.snapshot()[2]["model_number"] == 5100
    assert bus.press_button(hold_s=0.05, settle_s=0.03) == 1
    assert bus.snapshot()[2]["press_count"] == 1


def test_a_configured_doll_holds_its_eeprom_values(tmp_path):
    bus = Bus.from_models([(1, XL330), (2, "XL430-W250")], eeprom={"Return Delay Time": 0, "Baud Rate": 3})
    assert [(s.mem.get("Return Delay Time"), s.mem.get("Baud Rate")) for s in bus.servos] == [(0, 3), (0, 3)]
    with pytest.raises(ValueError, match="Baud Rate: 9 is outside its range"):
        Bus.from_models([(1, XL330)], eeprom={"Baud Rate": 9})


def test_a_board_without_fast_sync_read_breaks_the_chain(make_sim, clock):
    sim = make_sim([(1, XL330), (2, XL330)], board=ButtonBoard(100, now_s=clock()), clock=clock)
    read = GroupSyncRead(sim.port, sim.ph, 132, 4)
    for i in (1, 2):
        read.addParam(i)
    assert read.fastSyncRead() == COMM_SUCCESS
    read.addParam(100)
    assert read.fastSyncRead() != COMM_SUCCESS  # the board answers Fast Sync Read with an instruction error
    assert read.txRxPacket() == COMM_SUCCESS  # a plain Sync Read includes it


def test_a_servo_is_also_a_raw_device():
    from dxlsim import Servo

    servo = Servo(1, XL330, clock=lambda: 0.0)
    status = servo.feed(P.encode(1, P.PING), 0.0)
    assert status == P.encode_status(1, 0, bytes([0xB0, 0x04, 52]))
    assert servo.feed(P.encode(2, P.PING), 0.0) == b""


def test_a_whole_pose_by_hand_is_all_or_nothing():
    from dxlsim import TorqueOnError

    bus = Bus.from_models([(1, XL330), (2, XL330), (3, XL330)])
    bus.hand_set_present({1: 1000, 2: 3000})
    assert [s.present_ticks() for s in bus.servos] == [1000, 3000, 2048]
    (torque_on,) = P.StreamParser().feed(P.encode(3, P.WRITE, bytes([64, 0, 1])))
    bus.process(torque_on)  # servo 3 holds torque
    with pytest.raises(TorqueOnError, match="servo 3"):
        bus.hand_set_angles({1: 0.0, 3: 0.5})
    assert [s.present_ticks() for s in bus.servos] == [1000, 3000, 2048]  # nothing moved
    with pytest.raises(KeyError, match="no servo with ID 9"):
        bus.hand_set_present({9: 0})


class BrokenDevice(Device):
    """A raw device with a bug: it raises on every packet."""

    id = 50

    def feed(self, packet: bytes, now_s: float) -> bytes:
        raise RuntimeError("bug in a device model")


def test_a_device_bug_costs_one_packet_not_the_bus(make_sim, capfd):
    sim = make_sim([(1, XL330)], board=BrokenDevice())
    assert sim.ph.ping(sim.port, 1)[1] != COMM_SUCCESS  # the packet that met the bug goes unanswered
    assert sim.server.errors and "bug in a device model" in sim.server.errors[0]
    assert "dxlsim: error serving a packet" in capfd.readouterr().err
    sim.bus.remove(sim.bus.devices[1])
    assert sim.ph.ping(sim.port, 1)[:2] == (1200, COMM_SUCCESS)  # the server goes on
