"""The U2D2's USB-serial chip between the bus and the host: when replies reach the host.

The U2D2 is an FTDI FT232H (USB 0403:6014).  An FTDI chip does not pass each
byte it hears on the bus to the host at once (FTDI application note AN232B-04,
"Data Throughput, Latency and Handshaking"): it collects them in a buffer and
sends them in one USB packet when

- the buffer holds a full packet of user data: every packet carries 2 status
  bytes, so 62 data bytes in a full-speed chip's 64-byte packet, 510 in the
  512-byte bulk packet of a high-speed chip such as the FT232H; or
- its latency timer runs out.  The timer measures the time since the chip last
  sent anything to the host and restarts at every send; when it runs out the
  chip sends its status bytes and whatever data it holds, even none, so on an
  idle line the timer runs freely from send to send.

Linux's ftdi_sio driver leaves the timer at 16 ms unless
``/sys/bus/usb-serial/devices/ttyUSBn/latency_timer`` is set (1 ms is the
usual fix).  So a reply that took 0.3 ms on the wire reaches the host up to a
whole period later, and a request-reply loop runs at about one exchange per
period.

:class:`LatencyBuffer` is that chip's receive side; :class:`~dxlsim.pty_transport.PtyServer`
puts every reply through it when ``usb_latency_s`` > 0.
"""

from __future__ import annotations

import math

HIGH_SPEED_PACKET_DATA = 510  # FT232H: 512-byte bulk packets less the 2 status bytes


class LatencyBuffer:
    """Bytes heard on the bus -> chunks the host receives, at the chip's times (seconds, monotonic)."""

    def __init__(self, latency_s: float, now_s: float, packet_data: int = HIGH_SPEED_PACKET_DATA):
        if latency_s <= 0:
            raise ValueError("latency_s must be > 0 (no latency: write straight to the host)")
        self.latency_s = latency_s
        self.packet_data = packet_data
        self._sent_s = now_s  # the last time the chip sent a packet (timer restart)
        self._held = bytearray()

    def put(self, data: bytes, now_s: float) -> list[bytes]:
        """The chip hears ``data``; returns the full packets it sends at once."""
        self._idle_until(now_s)
        self._held += data
        out = []
        while len(self._held) >= self.packet_data:
            out.append(bytes(self._held[:self.packet_data]))
            del self._held[:self.packet_data]
            self._sent_s = now_s
        return out

    def deadline(self) -> float | None:
        """When the timer runs out with data held (None: nothing held)."""
        return self._sent_s + self.latency_s if self._held else None

    def due(self, now_s: float) -> bytes:
        """What the chip sends by ``now_s`` because its timer ran out (b"" if nothing yet)."""
        deadline = self.deadline()
        if deadline is None or now_s < deadline:
            return b""
        data, self._held = bytes(self._held), bytearray()
        self._sent_s = deadline
        return data

    def _idle_until(self, now_s: float) -> None:
        """With nothing held, each expiry sent only status bytes and restarted the timer."""
        if self._held:
            return
        periods = math.floor((now_s - self._sent_s) / self.latency_s)
        if periods > 0:
            self._sent_s += periods * self.latency_s
