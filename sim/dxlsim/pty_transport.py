"""The bus on a pseudo-terminal: any program that opens a serial port can talk to it.

``PtyServer(bus).start()`` opens a pty, sets it raw, and serves it from one
thread: it blocks in ``poll`` on the master side (no spinning: an idle
simulator costs no CPU), feeds the bytes to a :class:`~dxlsim.packet.StreamParser`,
hands each packet to the bus and writes the replies after their Return Delay
Time.  Whatever baud rate the client sets on the slave side is accepted (a pty
has no line speed); with ``byte_time=True`` replies are also paced at 10 bits
per byte at that baud rate (read from the slave's termios, else ``baud``), and
with ``enforce_baud=True`` only devices whose Baud Rate matches the client's
speed hear it (what a baud-rate scan meets on a real bus).  With
``usb_latency_s`` > 0 replies reach the client as the U2D2's FTDI chip with
that latency timer delivers them (:mod:`dxlsim.usb_serial`): held until the
timer runs out or a USB packet is full.

The server keeps its own handle on the slave side open, so clients may open
and close the port any number of times.

The link (``link=PATH``, a symlink to the pty) is claimed, never taken: a
running simulator holds a lock on it (a file per link path in a folder of
the temporary directory), a second one is refused (:class:`LinkError`), a
file or a foreign link already at PATH is never replaced, and on exit a
simulator removes the link only if it still points to its own pty.  Only a
link that an earlier, stopped simulator left (the pty it recorded) is
replaced.

In-process clients: the SDK busy-polls its port while it waits, holding the
GIL; at Python's default 5 ms switch interval the server thread can then miss
the SDK's ~34 ms status timeout on a loaded machine.  While it runs, the
server therefore lowers ``sys.setswitchinterval`` to ``switch_interval_s``
(0.5 ms; None leaves it alone) and restores it on close.  A client in another
process (``python -m dxlsim``) is not affected either way.

Time: ``clock`` (default ``time.monotonic``) times the replies: Return Delay
Time, byte time, the delay fault and the USB latency timer.  With a
:class:`~dxlsim.clock.ManualClock` they wait for simulated time: until the
test advances the clock, or, with ``auto=True``, not at all (the clock jumps
to the time the server waits for).  The parser's gap timer and the guard
against a full pty stay on wall time: they are about the real pty.
"""

from __future__ import annotations

import fcntl
import hashlib
import math
import os
import select
import sys
import tempfile
import termios
import threading
import time
import tty
from pathlib import Path

from dxlsim import packet as P
from dxlsim.clock import ManualClock
from dxlsim.usb_serial import LatencyBuffer


class LinkError(ValueError):
    """The link path cannot be used (one line: which path, why, what to do)."""


_SPEEDS = {getattr(termios, n): int(n[1:]) for n in dir(termios) if n.startswith("B") and n[1:].isdigit()}


class PtyServer:
    def __init__(self, bus, *, link: str | os.PathLike | None = None, byte_time: bool = False,
                 baud: int = 1_000_000, enforce_baud: bool = False, gap_timeout_s: float = 0.02,
                 switch_interval_s: float | None = 0.0005, usb_latency_s: float = 0.0, clock=None):
        self.bus = bus
        self.clock = clock or time.monotonic
        self._manual = isinstance(clock, ManualClock)
        self.usb_latency_s = usb_latency_s
        self.usb: LatencyBuffer | None = None
        self.switch_interval_s = switch_interval_s
        self._saved_interval: float | None = None
        self.enforce_baud = enforce_baud
        self.link = Path(link) if link else None
        self.byte_time = byte_time
        self.baud = baud
        self.parser = P.StreamParser(gap_timeout_s=gap_timeout_s)
        self.port: str | None = None
        self.packets = 0  # instruction packets processed
        self.rejected = 0  # frames dropped (bad CRC, bad stuffing)
        self.dropped_bytes = 0  # times the pty was full and unread bytes were flushed
        self.errors: list[str] = []  # exceptions raised while serving a packet (the server goes on)
        self._master = self._slave = -1
        self._wake_r = self._wake_w = -1
        self._thread: threading.Thread | None = None
        self._stop = False
        self._link_lock = None  # the open lock file while this server holds its link
        self.error: BaseException | None = None

    def start(self) -> "PtyServer":
        if self.link:
            self._claim_link()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        if self.link:
            self.link.symlink_to(self.port)
            self._link_lock.seek(0)
            self._link_lock.truncate()
            self._link_lock.write(f"{os.getpid()} {self.port}\n")
            self._link_lock.flush()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        if self._manual:
            self.clock.subscribe(self._wake)
        if self.usb_latency_s > 0:
            self.usb = LatencyBuffer(self.usb_latency_s, self.clock())
        if self.switch_interval_s is not None and sys.getswitchinterval() > self.switch_interval_s:
            self._saved_interval = sys.getswitchinterval()
            sys.setswitchinterval(self.switch_interval_s)
        self._thread = threading.Thread(target=self._run, name="dxlsim-pty", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        if self._thread is None:
            return
        self._stop = True
        if self._manual:
            self.clock.unsubscribe(self._wake)
        self._wake()
        self._thread.join(timeout=2.0)
        self._thread = None
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._release_link()
        if self._saved_interval is not None and sys.getswitchinterval() == self.switch_interval_s:
            sys.setswitchinterval(self._saved_interval)
        self._saved_interval = None

    def _claim_link(self) -> None:
        """Lock the link path and clear the way for the symlink, or raise LinkError."""
        link = self.link
        if link.is_dir() and not link.is_symlink():
            raise LinkError(f"--link {link}: is a folder; give the path of the link to make, e.g. {link / 'doll'}")
        if not link.parent.is_dir():
            raise LinkError(f"--link {link}: the folder {link.parent} does not exist; create it or choose another path")
        lock = open(_lock_path(link), "a+")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.seek(0)
            pid = (lock.read().split() or ["?"])[0]
            lock.close()
            raise LinkError(f"--link {link}: a running simulator (pid {pid}) holds it; stop it or choose another path") from None
        lock.seek(0)
        left = lock.read().split()  # "pid port" of the last simulator that held this path
        if link.is_symlink() and left[1:] == [os.readlink(link)]:
            link.unlink()  # the link a stopped simulator made and could not remove
        elif link.is_symlink() or link.exists():
            lock.close()
            what = f"a link to {os.readlink(link)}" if link.is_symlink() else "a file"
            raise LinkError(f"--link {link}: {what} is already there and no simulator made it; "
                            "remove it or choose another path")
        self._link_lock = lock

    def _release_link(self) -> None:
        if self._link_lock is None:
            return
        try:
            if self.link.is_symlink() and os.readlink(self.link) == self.port:  # still ours
                self.link.unlink()
        finally:
            self._link_lock.close()  # releases the lock; the lock file stays (removing it would race)
            self._link_lock = None

    def __enter__(self) -> "PtyServer":
        return self.start() if self._thread is None else self

    def __exit__(self, *exc) -> None:
        self.close()

    def client_baud(self) -> int:
        """The line speed the client set on the slave side (``baud`` if it cannot be read)."""
        try:
            return _SPEEDS.get(termios.tcgetattr(self._slave)[5], self.baud) or self.baud
        except termios.error:
            return self.baud

    def _byte_s(self) -> float:
        return 10.0 / self.client_baud()

    def _run(self) -> None:
        poller = select.poll()
        poller.register(self._master, select.POLLIN)
        poller.register(self._wake_r, select.POLLIN)
        try:
            while not self._stop:
                events = poller.poll(self._poll_timeout_ms())
                if self._stop:
                    return
                if any(fd == self._wake_r for fd, _ in events):
                    self._drain_wake()
                self._usb_flush(self.clock())
                if not events:
                    if not self._auto_advance():
                        self._handle(self.parser.expire(time.monotonic()))
                    continue
                try:
                    data = os.read(self._master, 65536)
                except BlockingIOError:
                    continue
                except OSError:  # EIO: no slave open (should not happen: we hold one)
                    time.sleep(0.01)
                    continue
                if self.bus.faults.corrupt_rx:
                    with self.bus.lock:
                        data = self.bus.faults.corrupt(data, self.bus.faults.corrupt_rx)
                self._handle(self.parser.feed(data, time.monotonic()))
        except BaseException as e:  # keep the reason for the embedding to see
            self.error = e
            raise

    def _handle(self, frames) -> None:
        for frame in frames:
            if not isinstance(frame, P.Packet):
                self.rejected += 1
                continue
            if frame.is_status:
                continue  # our own kind of packet echoed back: not an instruction
            t_end = self.clock()  # before the count: a test that sees the count may move the clock
            self.packets += 1
            try:
                replies = self.bus.process(frame, baud=self.client_baud() if self.enforce_baud else None)
            except Exception as e:  # a model bug must not kill the bus: the packet goes unanswered
                self.errors.append(f"{type(e).__name__}: {e} (packet {frame.raw.hex(' ')})")
                print(f"dxlsim: error serving a packet: {self.errors[-1]}", file=sys.stderr)
                continue
            self._send(replies, t_end, len(frame.raw))

    def _send(self, replies, t_end: float, instruction_bytes: int = 0) -> None:
        """Write the replies at their times.

        Without byte time, replies due at once go out in one write.  With it,
        a packet becomes readable when its last byte would have arrived: the
        instruction's own bytes, then per reply its Return Delay Time and its
        bytes at 10 bits each.  A late reply (``late_s``) goes out that much
        after its time; the replies after it keep theirs but wait behind it.
        """
        byte_s = self._byte_s() if self.byte_time else 0.0
        t = t_end + instruction_bytes * byte_s
        sent = t  # when the previous reply went out
        pending = b""
        for r in replies:
            t += r.delay_s + len(r.data) * byte_s
            at = max(t + r.late_s, sent)
            if pending and at > sent:
                self._write(pending)  # flush what is due before waiting
                pending = b""
            self._wait_until(at)
            sent = at
            pending += r.data
        if pending:
            self._write(pending)

    def _wait_until(self, t: float) -> None:
        """Wait until ``t`` on the server's clock, meanwhile delivering what the USB chip's timer releases."""
        while not self._stop:
            now = self.clock()
            self._usb_flush(now)
            if now >= t:
                return
            usb = self._usb_deadline()
            until = min(t, usb) if usb is not None else t
            if not self._manual:
                time.sleep(until - now)
            elif self.clock.auto:
                self.clock.advance_to(until)
            else:
                select.select([self._wake_r], [], [])  # until the test advances the clock (or close)
                self._drain_wake()

    def _poll_timeout_ms(self) -> int | None:
        """Milliseconds to the next deadline, rounded up (never wake before one); None: no deadline.

        The parser's gap runs on wall time; the USB timer on the server's clock, whose
        advance wakes the server itself when it is manual (at once when it is auto)."""
        waits = []
        gap = self.parser.deadline()
        if gap is not None:
            waits.append(gap - time.monotonic())
        usb = self._usb_deadline()
        if usb is not None and not self._manual:
            waits.append(usb - self.clock())
        elif usb is not None and self.clock.auto:
            waits.append(0.0)
        return math.ceil(max(0.0, min(waits)) * 1000) if waits else None

    def _auto_advance(self) -> bool:
        """Nothing came in and an auto clock waits only for the USB timer: jump there and deliver."""
        usb = self._usb_deadline()
        if usb is None or not self._manual or not self.clock.auto:
            return False
        self.clock.advance_to(usb)
        self._usb_flush(self.clock())
        return True

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except BlockingIOError:
            pass  # the pipe is full: a wake-up is already pending

    def _drain_wake(self) -> None:
        try:
            while os.read(self._wake_r, 4096):
                pass
        except BlockingIOError:
            pass

    def _usb_deadline(self) -> float | None:
        return self.usb.deadline() if self.usb is not None else None

    def _usb_flush(self, now: float) -> None:
        if self.usb is not None:
            data = self.usb.due(now)
            if data:
                self._write_now(data)

    def _write(self, data: bytes) -> None:
        """Put reply bytes on the way to the client: through the USB chip's buffer, if there is one."""
        if self.usb is None:
            self._write_now(data)
            return
        for packet in self.usb.put(data, self.clock()):
            self._write_now(packet)

    def _write_now(self, data: bytes) -> None:
        """Write to the client; if it has stopped reading and the pty is full, drop the old bytes.

        A real bus does not queue either: a host that does not listen misses
        what was said.  Without this the server would block for ever.
        """
        view = memoryview(data)
        deadline = time.monotonic() + 0.1
        while view:
            try:
                n = os.write(self._master, view)
            except BlockingIOError:
                if time.monotonic() > deadline:
                    termios.tcflush(self._slave, termios.TCIFLUSH)
                    deadline = time.monotonic() + 0.1
                    self.dropped_bytes += 1
                select.select([], [self._master], [], 0.02)
                continue
            view = view[n:]


def _lock_path(link: Path) -> Path:
    """The lock file of a link path: one per absolute path, in this user's folder of the temporary directory."""
    folder = Path(tempfile.gettempdir()) / f"dxlsim-links-{os.getuid()}"
    folder.mkdir(mode=0o700, exist_ok=True)
    key = hashlib.sha1(str(link.absolute()).encode()).hexdigest()[:16]
    return folder / f"{key}.lock"
