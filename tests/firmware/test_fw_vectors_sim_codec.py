"""The same shared vectors through the simulator's Python codec (sim/dxlsim/packet.py).

One set of vectors, two implementations: the C core passes them in
test_fw_vectors_c.py; here the simulator's encoder and StreamParser must give
the same bytes and fields.
"""

import pytest

from dxlsim import packet as P

from fw_vectors import cases, unhex



def only_packets(raw: bytes) -> list:
    return [f for f in P.StreamParser().feed(raw) if isinstance(f, P.Packet)]


@pytest.mark.parametrize("v", cases("codec.json", "packets"))
def test_sim_encoder_gives_the_vector_bytes(v):
    assert P.encode(v["id"], v["instruction"], unhex(v["params"])).hex(" ").upper() == v["raw"]


@pytest.mark.parametrize("v", cases("codec.json", "packets"))
def test_sim_parser_gives_the_vector_fields(v):
    (pkt,) = only_packets(unhex(v["raw"]))
    assert (pkt.id, pkt.instruction, pkt.params) == (v["id"], v["instruction"], unhex(v["params"]))


@pytest.mark.parametrize("v", cases("codec.json", "rejected"))
def test_sim_parser_rejects(v):
    assert only_packets(unhex(v["raw"])) == []


@pytest.mark.parametrize("exchange", cases("board.json", "exchanges"))
def test_sim_codec_reproduces_the_board_exchange_bytes(exchange):
    """Every instruction and every reply of the C core re-encodes byte-identically in Python."""
    for step in exchange["steps"]:
        if "in" not in step:
            continue
        if step.get("valid") is False:
            assert only_packets(unhex(step["in"])) == [] and step["out"] == ""
            continue
        (inst,) = only_packets(unhex(step["in"]))
        assert P.encode(inst.id, inst.instruction, inst.params).hex(" ").upper() == step["in"]
        if step["out"]:
            (st,) = only_packets(unhex(step["out"]))
            assert st.is_status
            assert P.encode_status(st.id, st.error, st.data).hex(" ").upper() == step["out"]


# Beyond the fixed vectors: random packets, heavy in FF and FD so stuffing is
# exercised, must come out byte-identical from both encoders and decode the
# same way in both parsers.
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from dxlsim import button_board as bb  # noqa: E402

_bytes = st.lists(st.sampled_from([0x00, 0x01, 0xFD, 0xFF, 0x55, 0x84]) | st.integers(0, 255),
                  max_size=120).map(bytes)


@settings(max_examples=300, deadline=None)
@given(dxl_id=st.integers(0, 0xFE).filter(lambda i: i != 0xFD), inst=st.integers(0, 255), params=_bytes)
def test_c_and_python_codecs_agree(dxl_id, inst, params):
    raw = P.encode(dxl_id, inst, params)
    assert bb.encode(dxl_id, inst, params) == raw
    assert bb.decode(raw) == (dxl_id, inst, params)
    (pkt,) = only_packets(raw)
    assert (pkt.id, pkt.instruction, pkt.params) == (dxl_id, inst, params)


@settings(max_examples=200, deadline=None)
@given(raw=st.binary(max_size=40), flip=st.integers(0, 1000))
def test_c_and_python_parsers_agree_on_damaged_packets(raw, flip):
    """One flipped bit anywhere (header, ID, LEN, stuffing, CRC): neither parser accepts it.

    CRC-16 catches every single-bit error, stuffing never leaves a header inside
    a packet, and both reject IDs FD/FF and a reserved byte other than 0.
    """
    bad = bytearray(P.encode(1, 0x03, raw))
    bad[flip % len(bad)] ^= 1 << (flip % 8)
    assert only_packets(bytes(bad)) == []
    assert bb.decode(bytes(bad)) is None
