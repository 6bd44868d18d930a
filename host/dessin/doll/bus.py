"""The bus client: the doll's servos and button board over dynamixel-sdk.

One :class:`Bus` owns one serial port (a U2D2, or the simulator's pty) and
speaks Protocol 2.0 through the real SDK (``PortHandler`` and
``Protocol2PacketHandler``). Control-table addresses come from the servo
models' table (:mod:`dessin.servo_models`).

Reading is careful about freshness. The SDK's ``GroupSyncRead`` keeps the
data of a previous round for the IDs after the first one that failed and
drops each reply's error byte, so this module drives the same SDK calls
(``syncReadTx`` then ``readRx`` per ID, in ID order) itself: every value it
returns was answered to a request sent during that call, IDs that did not
answer are asked again (alone or in smaller groups) a bounded number of
times, and a servo that still does not answer is an error, never an old
value.

A reply that missed its request's timeout may still arrive later, during
the next transaction, and look exactly like that transaction's answer (same
instruction, ID and length). The bus is first in, first out (a servo answers
only after it heard the request, and the U2D2 delivers bytes in order), so
after any transaction that ended with a reply missing, the next one first
*settles* the line: it sends a marker (a read of an odd length nothing else
reads, different each time) and discards every packet until the marker's
reply comes back. Whatever arrives after that answers a request sent after
the marker: a packet older than its request cannot pass for fresh. Replies
are also matched by ID and length. The error bytes are kept: an Alert bit (a latched hardware error)
is decoded by reading Hardware Error Status and named with the servo's joint.

Errors: :class:`~dessin.errors.UserError` for set-up problems the user fixes
(no port, missing or wrong servos); :class:`DollFault` for faults while the
doll runs (lost servo, hardware error), which the caller answers by turning
torque off.
"""

from __future__ import annotations

import fcntl
import os
import time
from dataclasses import dataclass
from pathlib import Path

import dynamixel_sdk as sdk

from dessin import servo_models
from dessin.doll.description import Doll
from dessin.servo_models import a_model, model_name
from dessin.errors import UserError

ALERT_BIT = 0x80
LATE_REPLY_GRACE_S = 0.03  # quiet time that ends the wait for stragglers when no marker device is known
MARKER_SIZES = (5, 6, 7, 9, 10)  # bytes the settling marker reads at address 0: lengths no other read uses
MAX_ROUND_STRETCH = 4  # the first two retried rounds wait this many times the SDK's timeout for slow replies
MARKER_TRIES = 5  # marker round trips before settling falls back to a timed drain
MARKER_WAIT_S = 3.0  # at most this long behind a stream of older replies for one marker
MARKER_QUIET_S = 0.15  # a line quiet this long after a marker went out has lost it: send another
READ_WAIT_S = 0.001  # a read of the port waits this long for its bytes (see Bus.set_baud)


class DollFault(Exception):
    """A fault while the doll is connected: the caller turns torque off and exits non-zero."""


class LostDevices(DollFault):
    """Devices that stopped answering; ``ids`` names them."""

    def __init__(self, message: str, ids: list[int]):
        super().__init__(message)
        self.ids = ids


def item(model: str, name: str) -> tuple[int, int]:
    """(address, size) of a control-table item of a model ("XL330-M288", "button")."""
    return servo_models.model(model).item(name)


def in_eeprom(model: str, name: str) -> bool:
    """Whether an item lies in the model's EEPROM area (kept through power-off; torque off to write)."""
    return servo_models.model(model).in_eeprom(name)


def decode_hardware_error(bits: int) -> list[str]:
    names = servo_models.protocol()["hardware_error_bits"]
    return [names.get(str(b), f"hardware error bit {b}") for b in range(8) if bits >> b & 1]


def decode_status_error(err: int) -> str:
    return servo_models.protocol()["status_errors"].get(str(err & 0x7F), f"error {err & 0x7F}")


def to_signed(value: int, size: int) -> int:
    """Two's complement: positions decoded as unsigned make servos swing violently."""
    bits = 8 * size
    return value - (1 << bits) if value >= 1 << (bits - 1) else value


def to_bytes(value: int, size: int) -> list[int]:
    return list(int(value & ((1 << 8 * size) - 1)).to_bytes(size, "little"))


def check_unstuffed(params: list[int], what: str) -> None:
    """dynamixel-sdk 4.1 sends packets needing byte stuffing unstuffed (docs/REFERENCE.md): refuse them."""
    for i in range(len(params) - 2):
        if params[i] == 0xFF and params[i + 1] == 0xFF and params[i + 2] == 0xFD:
            raise DollFault(f"{what}: the value would put FF FF FD on the wire, which dynamixel-sdk sends malformed")


# ---------------------------------------------------------------- ports


def u2d2_ports() -> list[str]:
    """Serial devices with the U2D2's USB IDs (pyserial's list_ports)."""
    from serial.tools import list_ports

    ids = servo_models.protocol()["u2d2"]
    return sorted(p.device for p in list_ports.comports() if p.vid == ids["vid"] and p.pid == ids["pid"])


def find_port(port: str | None) -> str:
    """``--port``, or the one U2D2 plugged in."""
    if port:
        if not Path(port).exists():
            raise UserError(f"--port {port}: no such device; plug the U2D2 in or leave --port out to find it")
        return port
    found = u2d2_ports()
    if not found:
        ids = servo_models.protocol()["u2d2"]
        raise UserError(f"no U2D2 found (USB {ids['vid']:04x}:{ids['pid']:04x}); plug it in or pass --port PORT")
    if len(found) > 1:
        raise UserError(f"several U2D2s found ({', '.join(found)}); pass --port PORT")
    return found[0]


def _hold(port: str) -> int:
    """An flock on the device, one process's at a time; its own descriptor, since the SDK closes
    and reopens the port at every baud rate change. Returns the descriptor (closing frees it)."""
    try:
        fd = os.open(port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except OSError as e:
        raise UserError(f"cannot open ({e.strerror}); is it the U2D2's serial device?", where=port) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise UserError(f"in use by {port_holder(port)}; one process drives a bus at a time: stop that one first",
                        where=port) from None
    return fd


def port_holder(port: str) -> str:
    """Who holds ``port``'s lock (every :class:`Bus` holds its port's: an flock on the device),
    from /proc/locks: "process 1234 (dessin run --once)", or "another process"."""
    try:
        st = os.stat(port)
        locks = Path("/proc/locks").read_text().splitlines()
    except OSError:
        return "another process"
    for line in locks:
        fields = line.split()
        if len(fields) > 5 and fields[1] == "FLOCK" and fields[5].endswith(f":{st.st_ino}"):
            pid = fields[4]
            try:
                args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
                command = " ".join(a.decode(errors="replace") for a in args if a)
            except OSError:
                command = ""
            return f"process {pid}" + (f" ({_short(command)})" if command else "")
    return "another process"


def _short(command: str) -> str:
    """A command line as a person typed it: `python -m dessin run` is `dessin run`."""
    return command.split(" -m ", 1)[1] if " -m dessin" in command else command


def _set_low_latency(port: str) -> None:
    """FTDI adapters buffer 16 ms by default; 1 ms makes reads fast (best effort)."""
    name = Path(os.path.realpath(port)).name
    knob = Path(f"/sys/bus/usb-serial/devices/{name}/latency_timer")
    try:
        if knob.exists() and knob.read_text().strip() != "1":
            knob.write_text("1")
    except OSError:
        pass


# ---------------------------------------------------------------- the bus


@dataclass
class Reply:
    data: list[int]
    error: int


class Bus:
    """One Protocol 2.0 bus. ``retries``: attempts per read before an ID counts as lost."""

    def __init__(self, port: str, baud_rate: int = 1_000_000, *, retries: int = 40):
        self.port_name = port
        self.baud_rate = baud_rate
        self.retries = retries
        self.port = sdk.PortHandler(port)
        self.ph = sdk.Protocol2PacketHandler()
        self.stats = {"reads": 0, "retries": 0, "writes": 0}
        self._in_doubt = False  # a reply may still be on its way: settle before the next transaction
        self._marker_id: int | None = None  # a device that answered: the settling marker asks it
        self._markers_sent = 0
        self._lock = _hold(port)
        try:
            ok = self.port.openPort()
        except Exception as e:  # pyserial raises SerialException / OSError
            why = getattr(e, "strerror", None) or str(e)
            self.close()
            raise UserError(f"cannot open ({why}); is it the U2D2's serial device?", where=port) from None
        if not ok:
            self.close()
            raise UserError(f"cannot open {port}")
        _set_low_latency(port)
        self.set_baud(baud_rate)

    def recover(self) -> None:
        """After an interrupted transaction (Ctrl-C inside the SDK): the port is
        left marked busy and may hold half a packet; free and drain it."""
        self.port.is_using = False
        try:
            self.port.clearPort()
        except Exception:
            pass
        self._in_doubt = True

    def close(self) -> None:
        try:
            self.port.closePort()
        except Exception:
            pass
        if self._lock is not None:
            os.close(self._lock)  # the lock goes with it
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def set_baud(self, baud_rate: int) -> None:
        if not self.port.setBaudRate(baud_rate):
            raise UserError(f"{self.port_name}: cannot set {baud_rate} baud")
        # The SDK opens the port non-blocking and polls it until a reply or its timeout: a scan
        # of absent IDs spun a core. A read that waits up to READ_WAIT_S for its bytes returns as
        # soon as they are there (no latency added) and sleeps in the kernel while none come.
        self.port.ser.timeout = READ_WAIT_S
        self.baud_rate = baud_rate
        self._marker_id = None  # who answers at one rate says nothing about another
        self._in_doubt = True

    # --- freshness ---

    def _heard(self, dxl_id: int) -> None:
        if dxl_id < sdk.BROADCAST_ID:
            self._marker_id = dxl_id

    def settle(self) -> None:
        """Before a transaction: if an earlier reply may still be on its way, let it
        arrive and discard it (the marker, see the module's docstring)."""
        if not self._in_doubt:
            return
        if self._marker_id is None or not self._marker_round_trip(self._marker_id):
            self._marker_id = None
            self._drain()
        self._in_doubt = False

    def _marker_round_trip(self, dxl_id: int) -> bool:
        """Send marker reads to ``dxl_id`` until one's reply is back; everything before it is dropped."""
        for _ in range(MARKER_TRIES):
            size = MARKER_SIZES[self._markers_sent % len(MARKER_SIZES)]
            self._markers_sent += 1
            tx = [0] * 14
            tx[sdk.PKT_ID] = dxl_id
            tx[sdk.PKT_LENGTH_L], tx[sdk.PKT_LENGTH_H] = 7, 0
            tx[sdk.PKT_INSTRUCTION] = sdk.INST_READ
            tx[sdk.PKT_PARAMETER0:sdk.PKT_PARAMETER0 + 4] = [0, 0, size, 0]
            if self.ph.txPacket(self.port, tx) != sdk.COMM_SUCCESS:
                continue
            self.port.setPacketTimeoutMillis(MARKER_QUIET_S * 1000)
            give_up = time.monotonic() + MARKER_WAIT_S
            while time.monotonic() < give_up:
                packet, result = self.ph.rxPacket(self.port, False)
                if result == sdk.COMM_SUCCESS:
                    length = sdk.DXL_MAKEWORD(packet[sdk.PKT_LENGTH_L], packet[sdk.PKT_LENGTH_H])
                    if packet[sdk.PKT_ID] == dxl_id and length == size + 4:
                        return True
                    # Older replies still streaming in: the marker is behind them, wait on.
                    self.port.packet_start_time = self.port.getCurrentTime()
                elif result == sdk.COMM_RX_TIMEOUT or self.port.isPacketTimeout():
                    break
            self.stats["retries"] += 1
        return False

    # --- single-device transactions (retried) ---

    def ping(self, dxl_id: int, tries: int = 10) -> int | None:
        """Model number of ``dxl_id``, or None when it does not answer."""
        for _ in range(tries):
            self.settle()
            model, result, _err = self.ph.ping(self.port, dxl_id)
            if result == sdk.COMM_SUCCESS:
                self._heard(dxl_id)
                return model
            self._in_doubt = True
        return None

    def read(self, dxl_id: int, address: int, size: int, *, signed: bool = False) -> int:
        for attempt in range(self.retries):
            self.settle()
            data, result, err = self.ph.readTxRx(self.port, dxl_id, address, size)
            if result != sdk.COMM_SUCCESS:
                self._in_doubt = True
            if result == sdk.COMM_SUCCESS and len(data) == size:
                self._heard(dxl_id)
                if err & 0x7F:
                    raise DollFault(f"device {dxl_id}: reading address {address}: {decode_status_error(err)}")
                value = int.from_bytes(bytes(data), "little")
                return to_signed(value, size) if signed else value
            self.stats["retries"] += 1
        raise DollFault(f"device {dxl_id} does not answer (read of address {address}, {self.retries} tries)")

    def write(self, dxl_id: int, address: int, size: int, value: int, *, tries: int | None = None) -> None:
        """Write and check the status reply (retried when lost, ``tries`` times, default ``retries``)."""
        data = to_bytes(value, size)
        check_unstuffed(data, f"write to device {dxl_id} at {address}")
        for _ in range(tries or self.retries):
            self.settle()
            result, err = self.ph.writeTxRx(self.port, dxl_id, address, size, data)
            self.stats["writes"] += 1
            if result != sdk.COMM_SUCCESS:
                self._in_doubt = True
            if result == sdk.COMM_SUCCESS:
                self._heard(dxl_id)
                if err & 0x7F:
                    raise DollFault(f"device {dxl_id}: writing {value} at address {address}: {decode_status_error(err)}")
                return
            self.stats["retries"] += 1
        raise DollFault(f"device {dxl_id} does not answer (write at address {address}, {tries or self.retries} tries)")

    def reboot(self, dxl_id: int) -> None:
        """The Reboot instruction: clears a latched hardware error (torque off, RAM reset)."""
        self.settle()
        result, _err = self.ph.reboot(self.port, dxl_id)
        if result != sdk.COMM_SUCCESS:
            self._in_doubt = True
            raise DollFault(f"device {dxl_id} did not answer the reboot ({self.ph.getTxRxResult(result)})")

    # --- group transactions ---

    def _sync_read_once(self, address: int, size: int, ids: list[int], got: dict[int, Reply], stretch: int = 1) -> None:
        """One Sync Read; every CRC-valid reply of a wanted ID is kept, whatever order.

        The SDK's own ``readRx(id)`` discards valid replies of other IDs while
        it looks for one that was lost, so one corrupted reply would cost all
        those after it; reading each status packet with ``rxPacket`` and
        sorting them by ID keeps them.
        """
        result = self.ph.syncReadTx(self.port, address, size, ids, len(ids), False)
        if result != sdk.COMM_SUCCESS:
            return
        if stretch > 1:  # a retry: give replies that are merely slow the time to come
            self.port.setPacketTimeoutMillis(self.port.packet_timeout * stretch)
        want = set(ids)
        while want:
            packet, result = self.ph.rxPacket(self.port, False)
            if result == sdk.COMM_SUCCESS:
                pid = packet[sdk.PKT_ID]
                length = sdk.DXL_MAKEWORD(packet[sdk.PKT_LENGTH_L], packet[sdk.PKT_LENGTH_H])
                if pid in want and length == size + 4:
                    data = packet[sdk.PKT_PARAMETER0 + 1: sdk.PKT_PARAMETER0 + 1 + size]
                    got[pid] = Reply(list(data), packet[sdk.PKT_ERROR])
                    want.discard(pid)
                    self._heard(pid)
                self.port.packet_start_time = self.port.getCurrentTime()  # replies still coming: wait on
            elif result == sdk.COMM_RX_TIMEOUT or self.port.isPacketTimeout():
                return

    def _drain(self) -> None:
        """Discard input until the line has been quiet for LATE_REPLY_GRACE_S (at most 10 times that)."""
        end = time.monotonic() + 10 * LATE_REPLY_GRACE_S
        quiet_since = time.monotonic()
        self.port.clearPort()
        while time.monotonic() < end:
            time.sleep(0.005)
            if self.port.ser.in_waiting:
                self.port.clearPort()
                quiet_since = time.monotonic()
            elif time.monotonic() - quiet_since >= LATE_REPLY_GRACE_S:
                return

    def sync_read(self, address: int, size: int, ids: list[int], *, retries: int | None = None) -> dict[int, Reply]:
        """Fresh replies of every ID, or :class:`DollFault` naming who did not answer.

        IDs that fail are asked again, in halving groups, at most ``retries``
        rounds, the first retries waiting longer. A late reply to an earlier
        round of this call still answers this call; the next call settles
        the line first (:meth:`settle`) so none can pass for its answer.
        """
        self.stats["reads"] += 1
        self.settle()
        got: dict[int, Reply] = {}
        pending = list(ids)
        group = len(pending)
        retries = retries or self.retries
        for attempt in range(retries):
            for start in range(0, len(pending), group):
                self._sync_read_once(address, size, pending[start:start + group], got, MAX_ROUND_STRETCH if 0 < attempt <= 2 else 1)
            pending = [i for i in pending if i not in got]
            if not pending:
                return got
            # Replies this call missed may come later; a late one within this
            # call is still an answer to it, but the next call must settle first.
            self._in_doubt = True
            self.stats["retries"] += 1
            group = max(1, group // 2)
        raise LostDevices(f"no reply from {', '.join(map(str, pending))} at address {address} after {retries} tries", pending)

    def broadcast_ping(self, wait_s: float) -> tuple[dict[int, int], bool]:
        """``({id: model number}, garbled)`` of every device that answers a broadcast
        Ping within ``wait_s``; ``garbled``: a reply was corrupt (two devices with one ID?)."""
        self.settle()
        tx = [0] * 10
        tx[sdk.PKT_ID] = sdk.BROADCAST_ID
        tx[sdk.PKT_LENGTH_L], tx[sdk.PKT_LENGTH_H] = 3, 0
        tx[sdk.PKT_INSTRUCTION] = sdk.INST_PING
        found: dict[int, int] = {}
        garbled = False
        if self.ph.txPacket(self.port, tx) != sdk.COMM_SUCCESS:
            return found, garbled
        self.port.setPacketTimeoutMillis(wait_s * 1000)
        while True:
            packet, result = self.ph.rxPacket(self.port, False)
            if result == sdk.COMM_SUCCESS:
                if sdk.DXL_MAKEWORD(packet[sdk.PKT_LENGTH_L], packet[sdk.PKT_LENGTH_H]) == 7:
                    found[packet[sdk.PKT_ID]] = sdk.DXL_MAKEWORD(packet[sdk.PKT_PARAMETER0 + 1], packet[sdk.PKT_PARAMETER0 + 2])
                    self._heard(packet[sdk.PKT_ID])
            elif result == sdk.COMM_RX_CORRUPT:  # bytes that made no packet: replies collided
                garbled = True
                if self.port.isPacketTimeout():
                    break
            else:
                break
        self._in_doubt = True  # a slow device may answer after the window
        return dict(sorted(found.items())), garbled

    def broadcast_torque_off(self) -> None:
        """Torque Enable 0 to every servo at this baud rate, whatever its ID (a broadcast Write:
        no reply), for a stop when the bus holds servos the doll file does not name yet."""
        self.recover()
        for address, size in {servo_models.model(name).item("torque_enable") for name in servo_models.servo_names()}:
            for _ in range(3):  # a corrupted one is dropped silently
                self.ph.writeTxOnly(self.port, sdk.BROADCAST_ID, address, size, [0] * size)

    def sync_write(self, address: int, size: int, values: dict[int, int]) -> None:
        """One Sync Write (no reply); callers that need certainty read back."""
        self.settle()
        params: list[int] = []
        for dxl_id, value in values.items():
            params += [dxl_id] + to_bytes(value, size)
        check_unstuffed(params, f"sync write at address {address}")
        result = self.ph.syncWriteTxOnly(self.port, address, size, params, len(params))
        self.stats["writes"] += 1
        if result != sdk.COMM_SUCCESS:
            raise DollFault(f"sync write at address {address} failed to send ({self.ph.getTxRxResult(result)})")

    def sync_write_verified(self, address: int, size: int, values: dict[int, int], *, signed: bool = False) -> None:
        """Sync Write, read the items back and write again what did not land (a
        corrupted Sync Write is silently dropped by the servos)."""
        todo = dict(values)
        group = len(todo)
        for _ in range(self.retries):
            items = list(todo.items())
            for start in range(0, len(items), group):
                self.sync_write(address, size, dict(items[start:start + group]))
            back = self.sync_read(address, size, list(todo))
            todo = {i: v for i, v in todo.items() if self._value(back[i], size, signed) != v}
            if not todo:
                return
            self.stats["retries"] += 1
            group = max(1, group // 2)  # a long packet is likelier to be hit: shorten them
        raise DollFault(f"write at address {address} did not take on {', '.join(map(str, todo))}")

    @staticmethod
    def _value(reply: Reply, size: int, signed: bool) -> int:
        v = int.from_bytes(bytes(reply.data[:size]), "little")
        return to_signed(v, size) if signed else v

    def read_values(self, address: int, size: int, ids: list[int], *, signed: bool = False,
                    retries: int | None = None) -> tuple[dict[int, int], dict[int, int]]:
        """``({id: value}, {id: error byte})`` from one fresh sync read (``retries``: the bus's by default)."""
        replies = self.sync_read(address, size, ids, retries=retries)
        return (
            {i: self._value(r, size, signed) for i, r in replies.items()},
            {i: r.error for i, r in replies.items()},
        )


SCAN_RECHECKS = 2  # broadcast pings after the ID-by-ID pass (each waits ~0.8 s for all 253 IDs)
SCAN_STEP = 64  # IDs pinged between two progress lines of a scan


def scan(bus: Bus, ids=range(0, 253), progress=lambda line: None) -> dict[int, int]:
    """{id: model number} of every device that answers a ping.

    Each ID is pinged once; then broadcast pings (one slot per ID, a generous
    timeout) catch a device a loaded bus answered too late, and an ID they
    find is pinged on its own again (retried) before it counts. ``progress``
    gets a line every :data:`SCAN_STEP` IDs and before the broadcasts (a scan
    takes seconds).
    """
    ids = list(ids)
    found = {}
    for k, i in enumerate(ids):
        model, result, _ = bus.ph.ping(bus.port, i)
        if result == sdk.COMM_SUCCESS:
            found[i] = model
        if (k + 1) % SCAN_STEP == 0 or k + 1 == len(ids):
            progress(f"scan: IDs {ids[0]}-{i} pinged at {bus.baud_rate} bps, {len(found)} answered")
    progress(f"scan: {SCAN_RECHECKS} broadcast pings for late replies")
    for _ in range(SCAN_RECHECKS):
        seen, _result = bus.ph.broadcastPing(bus.port)
        for i in sorted(set(seen) & set(ids) - set(found)):
            model = bus.ping(i)
            found[i] = seen[i][0] if model is None else model
    return dict(sorted(found.items()))


def baud_scan(port: str, doll: Doll, probe_ids: list[int]) -> "Bus":
    """Open ``port`` at the doll's baud rate, or find the rate its servos answer at."""
    rates = [doll.baud_rate] + [b for b in servo_models.baud_rates() if b != doll.baud_rate]
    bus = Bus(port, rates[0])
    for rate in rates:
        bus.set_baud(rate)
        if any(bus.ping(i, tries=2) is not None for i in probe_ids[:3]):
            return bus
    bus.close()
    raise UserError(f"{port}: no servo of the doll answers at any baud rate ({', '.join(map(str, rates))}); check power and cables")


def check_devices(bus: Bus, doll: Doll) -> None:
    """Ping every expected device; one error listing every missing or wrong one with its joint."""
    problems = []
    expected = [(s.id, s.model_number, s.label) for s in doll.servos]
    if doll.button_id is not None:
        expected.append((doll.button_id, servo_models.model("button").number, doll.label(doll.button_id)))
    for dxl_id, want, label in expected:
        got = bus.ping(dxl_id)
        if got is None:
            problems.append(f"{label} does not answer")
        elif got != want:
            problems.append(f"{label} is {a_model(got)}, expected {model_name(want)}")
    if problems:
        raise UserError(f"{bus.port_name}: " + "; ".join(problems) + "; check its cable and ID (`dessin scan`)")


def open_doll_bus(port: str | None, doll: Doll) -> Bus:
    """Find the port, the baud rate, and check that every device of the doll is there."""
    port = find_port(port)
    bus = baud_scan(port, doll, doll.ids)
    try:
        check_devices(bus, doll)
    except BaseException:
        bus.close()
        raise
    return bus


def wait_s(seconds: float) -> None:
    time.sleep(max(0.0, seconds))
