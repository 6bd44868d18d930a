"""Protocol 2.0 packets: encoding, byte stuffing and a resynchronising stream parser.

Wire format (all multi-byte fields little-endian)::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | params... | CRC_L CRC_H

LEN counts INST, the (stuffed) params and the two CRC bytes.  Status packets
have INST 0x55 and their first param is the error byte.  Stuffing turns every
``FF FF FD`` between INST and the last param into ``FF FF FD FD`` so that a
receiver never meets a header inside a packet; the CRC is computed over the
stuffed bytes.  Fast Sync/Bulk Read status packets are the one exception: they
go out unstuffed (``stuff=False``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from dxlsim.crc import crc16

HEADER = b"\xff\xff\xfd"
BROADCAST_ID = 0xFE
MAX_ID = 252
STATUS = 0x55

# Instruction codes (docs/REFERENCE.md table).
PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
FACTORY_RESET = 0x06
REBOOT = 0x08
CLEAR = 0x10
SYNC_READ = 0x82
SYNC_WRITE = 0x83
FAST_SYNC_READ = 0x8A
BULK_READ = 0x92
BULK_WRITE = 0x93
FAST_BULK_READ = 0x9A

# Status error numbers (low 7 bits of the error byte) and the Alert bit.
ERR_RESULT_FAIL = 1
ERR_INSTRUCTION = 2
ERR_CRC = 3
ERR_DATA_RANGE = 4
ERR_DATA_LENGTH = 5
ERR_DATA_LIMIT = 6
ERR_ACCESS = 7
ALERT = 0x80

_STUFFED = b"\xff\xff\xfd\xfd"


def stuff(body: bytes) -> bytes:
    """Stuff INST + params: every FF FF FD gets an extra FD (the pattern cannot overlap itself)."""
    return body.replace(HEADER, _STUFFED)


def unstuff(body: bytes) -> bytes:
    """Inverse of :func:`stuff`."""
    return body.replace(_STUFFED, HEADER)


def encode(dxl_id: int, instruction: int, params: bytes = b"", *, stuff_params: bool = True) -> bytes:
    """A complete packet with header, LEN and CRC."""
    body = bytes([instruction]) + bytes(params)
    if stuff_params:
        body = stuff(body)
    length = len(body) + 2
    head = HEADER + bytes([0, dxl_id, length & 0xFF, length >> 8])
    crc = crc16(head + body)
    return head + body + bytes([crc & 0xFF, crc >> 8])


def encode_status(dxl_id: int, error: int, data: bytes = b"") -> bytes:
    """A status packet: INST 0x55, the error byte, then the data."""
    return encode(dxl_id, STATUS, bytes([error]) + bytes(data))


@dataclass(frozen=True)
class Packet:
    """A decoded, CRC-valid packet.

    ``params`` are unstuffed (for a status packet, params[0] is the error byte);
    ``raw`` is the packet exactly as it was on the wire.
    """

    id: int
    instruction: int
    params: bytes
    raw: bytes = field(repr=False, default=b"")

    @property
    def is_status(self) -> bool:
        return self.instruction == STATUS

    @property
    def error(self) -> int:
        return self.params[0] if self.is_status and self.params else 0

    @property
    def data(self) -> bytes:
        return self.params[1:] if self.is_status else self.params


@dataclass(frozen=True)
class Rejected:
    """Bytes that looked like a packet but are not one (``reason``: "crc", "stuffing")."""

    reason: str
    raw: bytes = field(repr=False)

    @property
    def id(self) -> int:
        return self.raw[4] if len(self.raw) > 4 else -1


class StreamParser:
    """Turns a byte stream into packets; survives garbage and resynchronises.

    ``feed(data, now)`` returns the packets (and :class:`Rejected` frames)
    completed by ``data``.  A frame is a header ``FF FF FD 00``, an ID (not
    0xFD/0xFF), a LEN between 3 and ``max_length`` and LEN more bytes.  A frame
    whose CRC fails, or that holds an unstuffed header inside (what the SDK's
    txPacket stuffing bug sends), is rejected and scanning restarts one byte
    after its first FF, so a packet hidden behind a corrupted LEN is still found.
    A partial frame that gets no byte for ``gap_timeout_s`` is given up by
    :meth:`expire` (a real servo resets its receiver the same way).

    With ``stuffed=False`` (decoding Fast Sync/Bulk Read status) params are
    taken as they are.
    """

    def __init__(self, max_length: int = 1024, gap_timeout_s: float = 0.02, stuffed: bool = True):
        self.max_length = max_length
        self.gap_timeout_s = gap_timeout_s
        self.stuffed = stuffed
        self._buf = bytearray()
        self._last_byte_s = 0.0

    def pending(self) -> bool:
        """True while a partial frame waits for more bytes."""
        return len(self._buf) > 0

    def deadline(self) -> float | None:
        """When :meth:`expire` would give up the partial frame (None: nothing pending)."""
        return self._last_byte_s + self.gap_timeout_s if self._buf else None

    def feed(self, data: bytes, now: float = 0.0) -> list[Packet | Rejected]:
        if data:
            self._buf += data
            self._last_byte_s = now
        return self._parse()

    def expire(self, now: float) -> list[Packet | Rejected]:
        """Drop a partial frame that has waited longer than the gap timeout."""
        out: list[Packet | Rejected] = []
        while self._buf and now - self._last_byte_s >= self.gap_timeout_s:
            del self._buf[:1]
            out += self._parse()
        return out

    def _parse(self) -> list[Packet | Rejected]:
        buf = self._buf
        out: list[Packet | Rejected] = []
        while True:
            i = buf.find(HEADER)
            if i < 0:
                # Keep a possible header start (FF or FF FF) at the end.
                keep = 2 if buf.endswith(b"\xff\xff") else 1 if buf.endswith(b"\xff") else 0
                del buf[: len(buf) - keep]
                return out
            if i:
                del buf[:i]
            if len(buf) < 7:
                return out
            length = buf[5] | (buf[6] << 8)
            if buf[3] != 0 or buf[4] in (0xFD, 0xFF) or not 3 <= length <= self.max_length:
                del buf[:1]
                continue
            total = 7 + length
            if len(buf) < total:
                return out
            raw = bytes(buf[:total])
            inner = self._inner_header(raw) if self.stuffed else -1
            if inner > 0:
                out.append(Rejected("stuffing", raw[:inner]))
                del buf[:inner]
                continue
            if crc16(raw[:-2]) != (raw[-2] | (raw[-1] << 8)):
                out.append(Rejected("crc", raw))
                del buf[:1]
                continue
            body = raw[7:-2]
            if self.stuffed:
                body = unstuff(body)
            out.append(Packet(raw[4], body[0], bytes(body[1:]), raw))
            del buf[:total]

    @staticmethod
    def _inner_header(raw: bytes) -> int:
        """Index of an unstuffed FF FF FD lying inside INST..params (0: none)."""
        end = len(raw) - 2  # first CRC byte
        j = raw.find(HEADER, 7, end)
        while j >= 0:
            if j + 3 >= end or raw[j + 3] != 0xFD:
                return j
            j = raw.find(HEADER, j + 4, end)
        return 0
