"""The bus: devices on one Protocol 2.0 line, instruction dispatch and reply order.

``Bus.process(packet)`` gives one complete, CRC-valid instruction packet to
every device and returns the replies as they go on the wire, in order:

- a broadcast Ping: every device, by ID;
- Sync Read: in the order of the packet's ID list; Bulk Read: in the order of
  its groups;
- Fast Sync/Bulk Read: one status packet with ID 0xFE whose params are, per
  listed device, ``ERR ID DATA CRC_L CRC_H`` (each CRC a running CRC over the
  packet so far, the last one being the packet's CRC; not stuffed).  A listed
  device that does not answer breaks the chain there, as on a real bus;
- anything else: the addressed device.  Two devices answering in one slot
  (the duplicate-ID fault, two factory servos plugged at once) collide: each
  starts after its own clock's Return Delay, a random fraction of a bit to a
  few bits apart, and the line carries the AND of both (idle high, any 0
  wins), read back as a UART does (see :func:`collide`). Identical replies
  less than half a bit apart still read clean; most collisions come out
  garbled, so the host sees a CRC error or garbage.

Each reply carries its device's Return Delay Time (2 us units) as the delay
after the previous reply.  Python servos (:class:`dxlsim.servo.Servo`) get the
decoded packet; raw devices (:mod:`dxlsim.device`) get the raw bytes.

Thread safety: ``bus.lock`` (an RLock) guards every device; the pty thread
holds it while processing a packet, and every embedding method takes it.
"""

from __future__ import annotations

import threading
import time
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from dxlsim import packet as P
from dxlsim.crc import crc16
from dxlsim.faults import Faults
from dxlsim.servo import Response, Servo

_READS = (P.SYNC_READ, P.FAST_SYNC_READ, P.BULK_READ, P.FAST_BULK_READ)


@dataclass
class Supply:
    """The supply the bus shares (``dxlsim/data/supply.toml``): volts, and the resistance its current crosses."""

    voltage_v: float
    resistance_ohm: float

    @classmethod
    def load(cls) -> "Supply":
        spec = tomllib.loads(resources.files("dxlsim").joinpath("data", "supply.toml").read_text())
        return cls(float(spec["voltage_v"]), float(spec["resistance_ohm"]))


@dataclass(frozen=True)
class Reply:
    """Bytes to send ``delay_s`` after the previous reply (or the instruction) ended; ``late_s``
    (the delay fault) holds them back further without moving the replies after them, which
    still cannot overtake them."""

    delay_s: float
    data: bytes
    late_s: float = 0.0


class Bus:
    def __init__(self, devices=(), *, clock=time.monotonic, seed: int = 0):
        self.lock = threading.RLock()
        self.clock = clock
        self.devices: list = []
        self.faults = Faults(seed)
        self.supply = Supply.load()
        self.doll_devices: list = []  # from_models/from_doll: every device built, in order, plugged or not
        self.unplugged: list = []  # devices still in the box, in the order `plug` connects them
        for dev in devices:
            self.add(dev)

    # ----------------------------------------------------------- building
    @classmethod
    def from_models(cls, servos, *, board=None, eeprom: dict[str, int] | None = None, factory: bool = False,
                    **kw) -> "Bus":
        """A bus of servos from ``[(id, model), ...]``; ``board``: an extra raw device (the button).

        ``eeprom``: control-table values every servo already holds, as on a
        configured doll, e.g. ``{"Return Delay Time": 0, "Baud Rate": 3}``.
        ``factory``: the servos as shipped (ID 1, the table's defaults: 57600
        bps, Return Delay Time 250), still off the bus: they wait in
        ``unplugged``, in this order, for :meth:`plug` (``eeprom`` is ignored).
        """
        bus = cls(**kw)
        for dxl_id, model in servos:
            servo = Servo(FACTORY_ID if factory else int(dxl_id), model, clock=bus.clock, lock=bus.lock)
            if factory:
                bus.unplugged.append(servo)
                continue
            for name, value in (eeprom or {}).items():
                servo.configure(name, value)
            bus.add(servo)
        if board is not None:
            (bus.unplugged.append if factory else bus.add)(board)
        bus.doll_devices = list(bus.unplugged or bus.devices)
        return bus

    @classmethod
    def from_doll(cls, path, *, button: bool = True, factory: bool = False, **kw) -> "Bus":  # kw: eeprom=, seed=, clock=
        """A bus from a doll description TOML: its ``[[servo]]`` (id, model) and ``[button]`` (id).

        The button is :class:`dxlsim.button_board.ButtonBoard` (the firmware's
        C core); ``button=False`` leaves it out.
        ``factory``: every device as shipped and still off the bus, waiting in
        ``unplugged`` for :meth:`plug` (servos: ID 1, the control table's
        defaults, i.e. 57600 bps and Return Delay Time 250; the board: blank
        EEPROM, i.e. the firmware's defaults); ``eeprom`` is then ignored.
        """
        servos, button_id = read_doll(path)
        bus = cls.from_models(servos, factory=factory, **kw)
        if button and button_id is not None:
            board = make_button_board(None if factory else button_id, bus.clock())
            (bus.unplugged.append if factory else bus.add)(board)
            bus.doll_devices.append(board)
        return bus

    def plug(self, slot: int | None = None) -> dict:
        """Connect a device of the doll to the bus: the next one from the box (``from_doll(factory=True)``),
        or the one in ``slot`` (1 = the first ``[[servo]]``; the button board comes last), e.g. one
        taken off with :meth:`unplug`.

        Returns ``{"event": "plugged", "slot": k, "model", "id", "left"}``: ``id`` is the ID it answers
        to now, ``left`` how many are still in the box.
        """
        with self.lock:
            if slot is None:
                if not self.unplugged:
                    raise RuntimeError("nothing left to plug: every device of the doll has been plugged in")
                dev = self.unplugged[0]
            else:
                dev = self._slot(slot)
                if dev in self.devices:
                    raise RuntimeError(f"slot {slot} is already on the bus")
            if dev in self.unplugged:
                self.unplugged.remove(dev)
            self.add(dev)
            return {"event": "plugged", "slot": self.doll_devices.index(dev) + 1,
                    "model": getattr(dev, "model", type(dev).__name__), "id": dev.id, "left": len(self.unplugged)}

    def unplug(self, slot: int) -> dict:
        """Take the device in ``slot`` off the bus; it keeps its settings (``plug(slot)`` brings it back)."""
        with self.lock:
            dev = self._slot(slot)
            if dev not in self.devices:
                raise RuntimeError(f"slot {slot} is not on the bus")
            self.remove(dev)
            return {"event": "unplugged", "slot": slot, "id": dev.id}

    def _slot(self, slot: int):
        if not 1 <= slot <= len(self.doll_devices):
            raise ValueError(f"no slot {slot}: the doll has slots 1..{len(self.doll_devices)}")
        return self.doll_devices[slot - 1]

    def add(self, dev) -> None:
        with self.lock:
            if isinstance(dev, Servo):
                dev.lock = self.lock
                dev.supply = self.input_voltage
                if dev.clock is not self.clock:
                    dev.set_clock(self.clock)
            self.devices.append(dev)

    def remove(self, dev) -> None:
        """Take a device off the bus (unplugged)."""
        with self.lock:
            self.devices.remove(dev)

    def input_voltage(self) -> float:
        """Volts at the servos' connectors: the supply less what the bus's total current drops across it."""
        with self.lock:
            amps = sum(s.drawn_ma() for s in self.servos) / 1000.0
            return self.supply.voltage_v - self.supply.resistance_ohm * amps

    @property
    def servos(self) -> list[Servo]:
        return [d for d in self.devices if isinstance(d, Servo)]

    @property
    def raw_devices(self) -> list:
        return [d for d in self.devices if not isinstance(d, Servo)]

    def servo(self, dxl_id: int) -> Servo:
        for dev in self.servos:
            if dev.id == dxl_id:
                return dev
        raise KeyError(f"no servo with ID {dxl_id} on the bus (IDs: {sorted(d.id for d in self.servos)})")

    def device(self, dxl_id: int):
        for dev in self.devices:
            if dev.id == dxl_id:
                return dev
        raise KeyError(f"no device with ID {dxl_id} on the bus")

    # ---------------------------------------------------------- dispatch
    def process(self, pkt: P.Packet, now: float | None = None, baud: int | None = None) -> list[Reply]:
        """Every device acts on ``pkt``; returns the replies in wire order (faults applied).

        ``baud``: the line speed the client uses; when given, a device set to
        another Baud Rate hears only noise and neither acts nor answers.
        """
        with self.lock:
            now = self.clock() if now is None else now
            answers = self._collect(pkt, now, baud)
            if pkt.instruction in (P.FAST_SYNC_READ, P.FAST_BULK_READ):
                replies = self._fast_reply(pkt, answers)
            else:
                replies = self._ordered(pkt, answers)
        return self._with_faults(replies)

    def _collect(self, pkt: P.Packet, now: float, baud: int | None = None) -> list[tuple[int, float, Response | bytes]]:
        """[(reply ID, return delay s, Response or raw status bytes)] from every device."""
        out = []
        for dev in self.devices:
            if baud is not None and device_baud(dev) not in (None, baud):
                continue
            if isinstance(dev, Servo):
                r = dev.handle(pkt, now)
                if r is not None:
                    out.append((r.id, dev.mem.bytes[9] * 2e-6, r))
                continue
            if getattr(dev, "powered", True) is False:
                continue
            tick = getattr(dev, "tick", None)
            if tick is not None:
                tick(now)
            raw = dev.feed(pkt.raw, now)
            if raw:
                frames = [f for f in P.StreamParser().feed(raw) if isinstance(f, P.Packet)]
                rid = frames[0].id if frames else dev.id
                out.append((rid, getattr(dev, "return_delay_s", 0.0), bytes(raw)))
        return out

    @staticmethod
    def _slot_key(pkt: P.Packet):
        """Function reply-ID -> position on the wire (None: not expected)."""
        inst, params = pkt.instruction, pkt.params
        if inst in (P.SYNC_READ, P.FAST_SYNC_READ):
            ids = list(params[4:])
            return lambda i: ids.index(i) if i in ids else None
        if inst in (P.BULK_READ, P.FAST_BULK_READ):
            ids = [params[k] for k in range(0, len(params) - 4, 5)]
            return lambda i: ids.index(i) if i in ids else None
        if pkt.id == P.BROADCAST_ID and inst == P.PING:
            return lambda i: i
        return lambda i: 0

    def _ordered(self, pkt: P.Packet, answers) -> list[Reply]:
        key = self._slot_key(pkt)
        slots: dict[int, list[tuple[float, bytes]]] = {}
        for rid, delay, ans in answers:
            k = key(rid)
            if k is None:
                k = 1 << 16  # answered out of turn: after everyone else
            data = P.encode_status(ans.id, ans.error, ans.data) if isinstance(ans, Response) else ans
            slots.setdefault(k, []).append((delay, data))
        replies = []
        for k in sorted(slots):
            group = slots[k]
            datas = [d for _, d in group]
            skews = [0] + [self.faults.rng.randint(1, MAX_SKEW) for _ in datas[1:]]
            replies.append(Reply(group[0][0], collide(datas, skews)))
        return replies

    def _fast_reply(self, pkt: P.Packet, answers) -> list[Reply]:
        """Fast Sync/Bulk Read: one chained status packet (see the module docstring)."""
        params = pkt.params
        if pkt.instruction == P.FAST_SYNC_READ:
            if len(params) < 5:
                return []
            length = int.from_bytes(params[2:4], "little")
            wanted = [(i, length) for i in params[4:]]
        else:
            wanted = [(params[k], int.from_bytes(params[k + 3:k + 5], "little")) for k in range(0, len(params) - 4, 5)]
        lengths = dict(wanted)
        by_id: dict[int, tuple[float, Response]] = {}
        strays: list[Reply] = []  # raw devices that answered on their own: they break the chain
        for rid, delay, ans in answers:
            if not isinstance(ans, Response):
                frames = [f for f in P.StreamParser().feed(ans) if isinstance(f, P.Packet) and f.is_status]
                plain = frames and frames[0].error & 0x7F == 0 and len(frames[0].data) == lengths.get(rid)
                if not plain:
                    strays.append(Reply(delay, ans))
                    continue
                ans = Response(frames[0].id, frames[0].error, frames[0].data)
            by_id.setdefault(rid, (delay, ans))
        total = 1 + sum(4 + n for _, n in wanted)
        if not wanted or wanted[0][0] not in by_id or total > 0xFFFF:
            return strays  # a reply too long for its LEN field cannot be framed: the first device stays silent
        out = bytearray(P.HEADER + bytes([0, P.BROADCAST_ID, total & 0xFF, total >> 8, P.STATUS]))
        crc = crc16(out)
        for dxl_id, n in wanted:
            if dxl_id not in by_id:
                break  # the chain breaks at a silent device
            ans = by_id[dxl_id][1]
            seg = bytes([ans.error, dxl_id]) + bytes(ans.data[:n]).ljust(n, b"\0")
            crc = crc16(seg, crc)
            out += seg + bytes([crc & 0xFF, crc >> 8])
            crc = crc16(out[-2:], crc)
        return [Reply(by_id[wanted[0][0]][0], bytes(out))] + strays

    def _with_faults(self, replies: list[Reply]) -> list[Reply]:
        f = self.faults
        if not f.active:
            return replies
        out = []
        for r in replies:
            data, extra = f.on_reply(r.data)
            if data is not None:
                out.append(Reply(r.delay_s, data, extra))
        return out

    # -------------------------------------------------------- embedding
    def snapshot(self, now: float | None = None) -> list[dict]:
        """One dict per device, bus order: servos give id, model, torque, present, goal (+ extras)."""
        with self.lock:
            now = self.clock() if now is None else now
            out = []
            for dev in self.devices:
                if isinstance(dev, Servo):
                    out.append(dev.snapshot(now))
                else:
                    if hasattr(dev, "tick"):
                        dev.tick(now)
                    d = {"id": dev.id, "model": getattr(dev, "model", type(dev).__name__)}
                    for attr in ("model_number", "led_mode", "press_count"):
                        if hasattr(dev, attr):
                            d[attr] = getattr(dev, attr)
                    out.append(d)
            return out

    def hand_set_present(self, ticks_by_id: dict[int, float]) -> None:
        """A hand poses several joints at once: each servo ID -> Present Position ticks.

        All or nothing: raises TorqueOnError (naming the servo) before moving
        any joint if one of them holds torque, KeyError for an unknown ID.
        """
        with self.lock:
            servos = [(self.servo(int(i)), t) for i, t in ticks_by_id.items()]
            self._hand_check_all(s for s, _ in servos)
            for servo, ticks in servos:
                servo.set_present_ticks(ticks)

    def hand_set_angles(self, rad_by_id: dict[int, float]) -> None:
        """Like :meth:`hand_set_present` with physical shaft angles (rad, 0 = 2048 shaft ticks)."""
        with self.lock:
            servos = [(self.servo(int(i)), a) for i, a in rad_by_id.items()]
            self._hand_check_all(s for s, _ in servos)
            for servo, angle in servos:
                servo.hand_set_angle(angle)

    def _hand_check_all(self, servos) -> None:
        now = self.clock()
        for servo in servos:
            servo._hand_check(now)

    def press_button(self, hold_s: float = 0.1, settle_s: float = 0.1, step_s: float = 0.005) -> int:
        """Press and release every device that has ``press()`` (the button), in real time.

        Ticks the devices while the button is held and after release so their
        debounce sees it.  Returns how many devices were pressed.
        """
        boards = [d for d in self.raw_devices if hasattr(d, "press")]
        if not boards:
            return 0
        self._tick_for(boards, 0.0, step_s)  # each board's clock to now before the edge
        with self.lock:
            for b in boards:
                b.press()
        self._tick_for(boards, hold_s, step_s)
        with self.lock:
            for b in boards:
                b.release()
        self._tick_for(boards, settle_s, step_s)
        return len(boards)

    def _tick_for(self, boards, seconds: float, step_s: float) -> None:
        end = time.monotonic() + seconds
        while True:
            with self.lock:
                now = self.clock()
                for b in boards:
                    if hasattr(b, "tick"):
                        b.tick(now)
            if time.monotonic() >= end:
                return
            time.sleep(step_s)

    def fault(self, kind: str, *args) -> dict:
        """Switch a fault on (see :mod:`dxlsim.faults` for kinds and arguments)."""
        with self.lock:
            return self._fault(kind, [str(a) for a in args])

    def _fault(self, kind: str, a: list[str]) -> dict:
        f = self.faults
        num = lambda k, default=None: (float(a[k]) if len(a) > k else default)  # noqa: E731
        integer = lambda k, default=None: (int(a[k], 0) if len(a) > k else default)  # noqa: E731
        if kind == "corrupt":
            fraction, direction = num(0), (a[2] if len(a) > 2 else "tx")
            if len(a) > 1:
                f.reseed(integer(1))
            if direction not in ("tx", "rx", "both"):
                raise ValueError("corrupt direction must be tx, rx or both")
            if direction in ("tx", "both"):
                f.corrupt_tx = fraction
            if direction in ("rx", "both"):
                f.corrupt_rx = fraction
        elif kind == "drop":
            f.drop = num(0)
            if len(a) > 1:
                f.reseed(integer(1))
        elif kind == "delay":
            f.delay_s, f.delay_fraction = num(0), num(1, 1.0)
            if len(a) > 2:
                f.reseed(integer(2))
        elif kind == "missing":
            self.device(integer(0)).powered = False
        elif kind == "model":
            self.servo(integer(0)).model_number_override = integer(1)
        elif kind == "position":
            self.servo(integer(0)).wrong_position = [integer(1), integer(2, 1)]
        elif kind == "duplicate":
            self.servo(integer(1)).mem.set("ID", integer(0))
        elif kind == "hwerror":
            self.servo(integer(0)).shutdown(integer(1, 0x20))
        elif kind == "supply":
            self.supply = Supply(num(0), num(1, self.supply.resistance_ohm))
        elif kind == "clear":
            f.clear()
            self.supply = Supply.load()
            for dev in self.devices:
                if isinstance(dev, Servo):
                    if not dev.powered:
                        dev.power_on(self.clock())
                    dev.model_number_override = dev.wrong_position = None
                elif hasattr(dev, "powered"):
                    dev.powered = True
        else:
            raise ValueError(f"unknown fault {kind!r}; known: corrupt, drop, delay, missing, model, position, duplicate, "
                             "hwerror, supply, clear")
        return {"event": "fault", "kind": kind, "args": a}


FACTORY_ID = 1  # every X-series servo ships as ID 1 (e-manual, ID item 7)

# X-series Baud Rate codes (item 8), also used by the button board.
BAUD_CODES = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000, 6: 4_000_000, 7: 4_500_000}


def baud_code(baud: int) -> int:
    """The Baud Rate code of a line speed in baud (ValueError if there is none)."""
    for code, speed in BAUD_CODES.items():
        if speed == baud:
            return code
    raise ValueError(f"{baud} baud is not a Dynamixel X-series baud rate ({', '.join(map(str, BAUD_CODES.values()))})")


def device_baud(dev) -> int | None:
    """A device's line speed in baud from its Baud Rate code (None: unknown, hears everything)."""
    if isinstance(dev, Servo):
        return dev.table.baud_codes.get(dev.mem.get("Baud Rate"))
    code = getattr(dev, "baud_code", None)
    return BAUD_CODES.get(code) if code is not None else None


# Collisions are timed in sixteenths of a bit, as a UART samples the line.
OVERSAMPLE = 16
MAX_SKEW = 3 * OVERSAMPLE  # how far apart two devices start the same reply: up to 3 bits


def collide(datas: list[bytes], skews: list[int]) -> bytes:
    """What a UART reads when the replies ``datas`` go on the line at once, each starting
    ``skews`` sixteenths of a bit late: the line is the AND of the senders (it idles high; any 0
    wins), each byte a start bit, 8 data bits (LSB first) and a stop bit, sampled mid-bit."""
    if len(datas) == 1:
        return datas[0]
    frames = [(skew, [bit for b in data for bit in (0, *((b >> i) & 1 for i in range(8)), 1)])
              for data, skew in zip(datas, skews)]

    def level(t: int) -> int:
        for skew, bits in frames:
            k = (t - skew) // OVERSAMPLE
            if 0 <= k < len(bits) and not bits[k]:
                return 0
        return 1

    end = max(skew + len(bits) * OVERSAMPLE for skew, bits in frames)
    out, t, half = bytearray(), 0, OVERSAMPLE // 2
    while t < end:
        if level(t) or level(t + half):  # no start bit here (or only a glitch)
            t += 1
            continue
        out.append(sum(level(t + half + OVERSAMPLE * (i + 1)) << i for i in range(8)))
        t += half + 9 * OVERSAMPLE  # the middle of the stop bit: look for the next start from there
    return bytes(out)


def read_doll(path) -> tuple[list[tuple[int, str]], int | None]:
    """([(id, model)], button id or None) from a doll description TOML."""
    path = Path(path)
    try:
        spec = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"{path}: cannot read the doll description ({e})") from None
    servos = []
    for k, s in enumerate(spec.get("servo", [])):
        if "id" not in s or "model" not in s:
            raise ValueError(f"{path}: [[servo]] #{k + 1} needs id and model")
        servos.append((int(s["id"]), str(s["model"])))
    button = spec.get("button", {}).get("id")
    return servos, (int(button) if button is not None else None)


def make_button_board(dxl_id: int | None, now_s: float = 0.0):
    """The button board (dxlsim.button_board, the firmware's C core) with ID ``dxl_id``
    (None: as shipped, blank EEPROM).

    Raises its FirmwareBuildError when the C core cannot be built.
    """
    from dxlsim.button_board import ButtonBoard  # ctypes and the build: only when a board is wanted

    return ButtonBoard(dxl_id, now_s=now_s)
