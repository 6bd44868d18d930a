"""A million mutated instruction packets, every instruction, straight into the bus's packet handler
(in-process, no pty): the simulator answers each as a device would (a status packet, with its
error bits where the packet is wrong, or silence) and never raises. A fixed seed: the same packets
every run. (Fast Sync Read and Fast Bulk Read with long lengths raised ValueError in the
simulator; 0 of the host's parser's and the SDK's tries failed, see issue 18.)"""

from __future__ import annotations

import random
from collections import Counter

import pytest

from dxlsim import Bus
from dxlsim import packet as P
from dxlsim.bus import make_button_board

PACKETS = 1_000_000
REBUILD_EVERY = 20_000  # factory resets and ID writes drift the bus; start again from the doll
INSTRUCTIONS = (P.PING, P.READ, P.WRITE, P.REG_WRITE, P.ACTION, P.FACTORY_RESET, P.REBOOT, P.CLEAR,
                P.SYNC_READ, P.SYNC_WRITE, P.FAST_SYNC_READ, P.BULK_READ, P.BULK_WRITE, P.FAST_BULK_READ,
                0x00, P.STATUS, 0x7F, 0xFF)  # and some that are no instruction
IDS = (1, 2, 100, P.BROADCAST_ID)
NOW = 100.0
LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 14, 20, 29, 0, 0)  # 0 at the end: a random length


def _bus() -> Bus:
    bus = Bus.from_models([(1, "XL330-M288"), (2, "XL430-W250")], clock=lambda: NOW)
    bus.add(make_button_board(100, NOW))
    return bus


def _params(rng: random.Random) -> bytes:
    """Random bytes, or the shape of a read/write (a real address, a small length, real IDs) with
    some of it wrong: most packets then get past the first check."""
    n = LENGTHS[rng.getrandbits(4)] or rng.getrandbits(6)
    params = bytearray(rng.randbytes(n))
    if n >= 4 and rng.random() < 0.6:
        params[0], params[1] = rng.getrandbits(7), 0
        if rng.random() < 0.5:
            params[2], params[3] = rng.getrandbits(3), 0
        for j in range(4, n, 2):
            params[j] = IDS[params[j] & 3]
    return bytes(params)


@pytest.mark.slow
def test_a_million_malformed_packets_are_answered_or_ignored_never_raised():
    rng = random.Random(18)
    sent, answered, flagged = Counter(), Counter(), Counter()
    bus = None
    for k in range(PACKETS):
        if k % REBUILD_EVERY == 0:
            bus = _bus()
        inst = INSTRUCTIONS[k % len(INSTRUCTIONS)]
        pkt = P.Packet(IDS[k % 5 & 3] if k % 10 else rng.getrandbits(8), inst, _params(rng))
        replies = bus.process(pkt, now=NOW)
        sent[inst] += 1
        distinct = len({d.id for d in bus.devices}) == len(bus.devices)  # else replies may collide: garbage
        for reply in replies:
            assert isinstance(reply.data, bytes) and (reply.data[:3] == P.HEADER or not distinct), (pkt, reply)
            answered[inst] += 1
            if len(replies) == 1 and k % 7 == 0:  # a sample: the parse costs more than the handling
                frames = P.StreamParser(stuffed=inst not in (P.FAST_SYNC_READ, P.FAST_BULK_READ)).feed(reply.data)
                flagged[inst] += any(isinstance(f, P.Packet) and f.error & 0x7F for f in frames)
    assert set(sent) == set(INSTRUCTIONS)
    for inst in (P.PING, P.READ, P.WRITE, P.SYNC_READ, P.FAST_SYNC_READ, P.BULK_READ, P.FAST_BULK_READ):
        assert answered[inst] > 0, hex(inst)
    for inst in (P.READ, P.WRITE, P.REG_WRITE, P.CLEAR, P.FACTORY_RESET, 0x00):  # wrong ones get their error
        assert flagged[inst] > 0, hex(inst)
    assert answered[P.SYNC_WRITE] == answered[P.BULK_WRITE] == 0  # never answered, however wrong
