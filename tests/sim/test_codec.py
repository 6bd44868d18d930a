"""Packet codec: CRC, stuffing, the stream parser (incl. property tests)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from dxlsim import packet as P
from dxlsim.bus import Bus
from dxlsim.crc import crc16
from dxlsim.packet import StreamParser, encode, encode_status, stuff, unstuff

# The e-manual's example packets (docs/REFERENCE.md: each CRC recomputed and matching).
EXAMPLES = {
    "ping": ("ff ff fd 00 01 03 00 01", "19 4e"),
    "ping status": ("ff ff fd 00 01 07 00 55 00 06 04 26", "65 5d"),
    "read": ("ff ff fd 00 01 07 00 02 84 00 04 00", "1d 15"),
    "sync read": ("ff ff fd 00 fe 09 00 82 84 00 04 00 01 02", "ce fa"),
    "clear": ("ff ff fd 00 01 08 00 10 01 44 58 4c 22", "b1 dc"),
}


def test_crc_matches_the_e_manual_examples():
    for name, (body, crc) in EXAMPLES.items():
        value = crc16(bytes.fromhex(body))
        assert bytes([value & 0xFF, value >> 8]) == bytes.fromhex(crc), name


def test_encode_builds_the_e_manual_ping():
    assert encode(1, P.PING) == bytes.fromhex("ff ff fd 00 01 03 00 01 19 4e")
    assert encode_status(1, 0, bytes([6, 4, 0x26])) == bytes.fromhex("ff ff fd 00 01 07 00 55 00 06 04 26 65 5d")


def test_stuffing_adds_fd_and_len_counts_it():
    pkt = encode(1, P.WRITE, bytes([116, 0, 0xFF, 0xFF, 0xFD, 0xFF]))
    assert b"\xff\xff\xfd\xfd" in pkt[7:]
    assert pkt[5] | pkt[6] << 8 == len(pkt) - 7 == 3 + 6 + 1
    (got,) = StreamParser().feed(pkt)
    assert isinstance(got, P.Packet) and got.params == bytes([116, 0, 0xFF, 0xFF, 0xFD, 0xFF])


@given(st.binary(max_size=64))
def test_unstuff_inverts_stuff(body):
    assert unstuff(stuff(body)) == body


def test_parser_handles_garbage_partial_and_back_to_back():
    a, b = encode(1, P.PING), encode(2, P.READ, bytes([132, 0, 4, 0]))
    parser = StreamParser()
    out = parser.feed(b"\x00\xff\xfe" + a[:5])
    assert out == [] and parser.pending()
    out = parser.feed(a[5:] + b + b"\xff")
    assert [(p.id, p.instruction) for p in out] == [(1, P.PING), (2, P.READ)]


def test_parser_rejects_bad_crc_and_resynchronises_inside_it():
    good = encode(3, P.PING)
    # A bogus header whose LEN swallows the good packet: after its CRC fails the parser rescans.
    bogus = bytes.fromhex("ff ff fd 00 01 0c 00 03 00")
    out = StreamParser().feed(bogus + good + b"\x00" * 8)
    assert any(isinstance(p, P.Rejected) for p in out)
    assert [p.id for p in out if isinstance(p, P.Packet)] == [3]
    # A complete frame with a wrong CRC right before a good packet.
    bad = bytearray(encode(1, P.WRITE, bytes([65, 0, 1])))
    bad[-1] ^= 0x40
    out = StreamParser().feed(bytes(bad) + good)
    assert [type(p).__name__ for p in out] == ["Rejected", "Packet"] and out[0].reason == "crc"


def test_parser_gives_up_a_stalled_partial_packet():
    parser = StreamParser(gap_timeout_s=0.01)
    parser.feed(bytes.fromhex("ff ff fd 00 01 40 00"), now=1.0)  # claims 64 more bytes that never come
    good = encode(1, P.PING)
    assert parser.feed(good, now=1.001) == []  # still inside the bogus frame
    out = parser.expire(now=1.02)
    assert [p.id for p in out if isinstance(p, P.Packet)] == [1]


def test_parser_rejects_an_unstuffed_header_inside_params():
    """What the SDK's txPacket sends when a value needs stuffing (docs/REFERENCE.md): LEN unstuffed."""
    params = bytes([116, 0, 0xFF, 0xFF, 0xFD, 0x00])
    body = bytes([P.WRITE]) + params
    head = P.HEADER + bytes([0, 1, len(body) + 2, 0])
    crc = crc16(head + body)
    raw = head + body + bytes([crc & 0xFF, crc >> 8])
    out = StreamParser().feed(raw)
    assert not any(isinstance(p, P.Packet) for p in out)
    assert any(isinstance(p, P.Rejected) and p.reason == "stuffing" for p in out)


def test_parser_accepts_ff_ff_then_fd_in_the_crc():
    """Stuffing covers INST..params only: an FD CRC byte after FF FF params is no header."""
    for n in range(200):
        pkt = encode(1, P.WRITE, bytes([n, 0, 0xFF, 0xFF]))
        (got,) = StreamParser().feed(pkt)
        assert isinstance(got, P.Packet)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(max_size=40), max_size=12))
def test_random_byte_streams_never_crash_and_only_yield_valid_packets(chunks):
    parser = StreamParser(max_length=256)
    for k, chunk in enumerate(chunks):
        for frame in parser.feed(chunk, now=k * 0.001):
            if isinstance(frame, P.Packet):
                assert crc16(frame.raw[:-2]) == frame.raw[-2] | frame.raw[-1] << 8
    parser.expire(now=1e9)
    assert not parser.pending() or parser.deadline() is not None


headerless = st.binary(max_size=30).filter(lambda b: b"\xff\xff\xfd" not in b)


@settings(max_examples=200, deadline=None)
@given(headerless, st.integers(0, 252), st.sampled_from([P.PING, P.READ, P.WRITE, P.SYNC_READ]),
       st.binary(max_size=20), headerless)
def test_a_packet_in_garbage_is_found(before, dxl_id, inst, params, after):
    pkt = encode(dxl_id, inst, params)
    parser = StreamParser()
    out = parser.feed(before + pkt + after)
    out += parser.expire(now=1e9)
    found = [p for p in out if isinstance(p, P.Packet)]
    assert any(p.raw == pkt for p in found)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 0xFE), st.integers(0, 255), st.binary(max_size=24))
def test_random_instructions_never_crash_the_bus(dxl_id, inst, params):
    bus = Bus.from_models([(1, "XL330-M288"), (2, "XL430-W250")], clock=lambda: 5.0)
    if dxl_id in (0xFD, 0xFF):
        return
    (pkt,) = StreamParser().feed(encode(dxl_id, inst, params))
    for reply in bus.process(pkt):
        frames = StreamParser(stuffed=inst not in (P.FAST_SYNC_READ, P.FAST_BULK_READ)).feed(reply.data)
        assert frames and all(isinstance(f, P.Packet) and f.is_status for f in frames)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([1, 2, 0xFE]), st.sampled_from([P.WRITE, P.REG_WRITE, P.FACTORY_RESET, P.REBOOT,
                                                        P.SYNC_WRITE, P.BULK_WRITE, P.CLEAR, P.ACTION]),
       st.binary(min_size=1, max_size=24), st.integers(1, 0xFFFF))
def test_a_wrong_crc_never_reaches_a_device(dxl_id, inst, params, crc_flip):
    """No frame with a wrong CRC comes out of the parser, so no device can act on it."""
    raw = bytearray(encode(dxl_id, inst, params))
    raw[-2] ^= crc_flip & 0xFF
    raw[-1] ^= crc_flip >> 8
    parser = StreamParser()
    out = parser.feed(bytes(raw)) + parser.expire(now=1e9)
    assert not any(isinstance(p, P.Packet) for p in out)


# ------------------------------------------------ end to end over the pty
from dynamixel_sdk import COMM_SUCCESS, port_handler  # noqa: E402


@settings(max_examples=25, deadline=None)
@given(st.sampled_from([1, 2, 0xFE]),
       st.sampled_from([P.WRITE, P.REG_WRITE, P.FACTORY_RESET, P.REBOOT, P.SYNC_WRITE, P.BULK_WRITE, P.CLEAR,
                        P.ACTION, P.READ, P.PING]),
       st.binary(min_size=0, max_size=12), st.integers(1, 0xFFFF))
def test_a_wrong_crc_on_the_wire_changes_nothing_and_gets_no_reply(pty_sim, dxl_id, inst, params, crc_flip):
    sim = pty_sim
    before = [bytes(s.mem.bytes) for s in sim.bus.servos]
    raw = bytearray(encode(dxl_id, inst, params))
    raw[-2] ^= crc_flip & 0xFF
    raw[-1] ^= crc_flip >> 8
    sim.port.clearPort()
    sim.port.writePort(bytes(raw) + encode(1, P.PING))
    sim.port.setPacketTimeoutMillis(2 * port_handler.LATENCY_TIMER + 2)
    # Replies come in order: anything answering the bad packet would precede the ping's status.
    status, result = sim.ph.rxPacket(sim.port, False)
    assert result == COMM_SUCCESS and status[4] == 1 and status[7] == P.STATUS and status[9:11] == [0xB0, 0x04]
    assert sim.port.getBytesAvailable() == 0
    assert [bytes(s.mem.bytes) for s in sim.bus.servos] == before
