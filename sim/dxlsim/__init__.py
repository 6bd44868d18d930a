"""dxlsim: a byte-exact Dynamixel Protocol 2.0 bus simulator on a pty.

The simulator is a serial device: it opens a pseudo-terminal and answers on it
as a bus of Dynamixel servos behind a U2D2 would, so the real
``dynamixel-sdk`` (or anything that opens a serial port) talks to it unmodified.

Quick start (embedding)::

    from dxlsim import Bus, PtyServer

    bus = Bus.from_models([(i, "XL330-M288") for i in range(1, 27)],
                          eeprom={"Return Delay Time": 0, "Baud Rate": 3})   # a configured doll
    # or: bus = Bus.from_doll("host/dessin/data/dolls/reference.toml")   # [[servo]] id+model, [button] id
    with PtyServer(bus, link="/tmp/dessin-doll") as server:
        print(server.port)              # "/dev/pts/N": give it to PortHandler(...)
        s = bus.servo(5)
        s.hand_set_angle(0.3)           # a hand bends the joint (torque off only, else TorqueOnError)
        s.set_present_ticks(2100)       # ... until Present Position reads 2100
        s.set_load_torque(0.12)         # N m the servo must hold (Present Current follows)
        s.block(2500)                   # an obstacle at Present Position 2500 (None removes it)
        bus.hand_set_present({1: 2100, 2: 1900})   # a whole pose by hand, all or nothing
        bus.hand_set_angles({1: 0.1, 2: -0.2})     # ... as shaft angles (rad)
        bus.snapshot()                  # [{"id", "model", "torque", "present", "goal", ...}, ...]
        bus.fault("drop", 0.1, 7)       # faults: see dxlsim.faults
        bus.press_button()              # press + release the button board, if there is one

Modules (one concept each):

- :mod:`dxlsim.crc` CRC-16 (0x8005); :mod:`dxlsim.packet` packets, stuffing,
  the resynchronising :class:`~dxlsim.packet.StreamParser`;
- :mod:`dxlsim.control_table` models' tables, from the servo models' table the host reads too (``dessin/data/dynamixel.toml``);
- :mod:`dxlsim.motion` velocity- and time-based profiles;
- :mod:`dxlsim.servo` :class:`Servo`: state, instructions, motion, load, stall, shutdown;
- :mod:`dxlsim.device` the protocol of raw devices (the button board);
- :mod:`dxlsim.doll` the doll's joints from its servos, read from its doll file (the hand, the reported pose);
- :mod:`dxlsim.usb_serial` the U2D2's FTDI chip: replies held by its latency timer;
- :mod:`dxlsim.bus` :class:`Bus`: dispatch, reply order, collisions, fast reads;
- :mod:`dxlsim.faults` seeded faults; :mod:`dxlsim.pty_transport` :class:`PtyServer`;
- :mod:`dxlsim.control` the control channel: text commands in, JSON lines out (``dessin sim``);
- :mod:`dessin.benchmarks.bus` ``python -m dessin.benchmarks.bus``: sync-read rate and idle CPU.

Conventions: ticks are Present Position units (4096 per turn, 2048 = 0 rad,
signed); a servo's ``angle_rad`` / ``hand_set_angle`` is its physical shaft
angle (0 rad = 2048 ticks before Homing Offset and Drive Mode reverse); time
is seconds on ``bus.clock`` (``time.monotonic`` by default); ``bus.lock``
guards all state (the pty thread and the embedding's threads share it; every
public method takes it).

Raw devices (the button board): any object with ``id`` and
``feed(packet: bytes, now_s: float) -> bytes`` (see :mod:`dxlsim.device`);
``Bus.from_doll`` adds :class:`dxlsim.button_board.ButtonBoard` for ``[button]``.

Command line: ``python -m dxlsim --servos 26 --button 100 --rdt 0 [--link PATH]``
(or ``--doll FILE``; ``--factory``, ``--usb-latency-ms N``) runs the bus with the control channel on stdin/stdout;
``python -m dessin.benchmarks.bus`` measures it.  More in sim/README.md.
"""

from dxlsim.bus import Bus, Reply, baud_code, read_doll
from dxlsim.device import Device, RawDevice
from dxlsim.faults import Faults
from dxlsim.packet import Packet, Rejected, StreamParser, encode, encode_status
from dxlsim.pty_transport import PtyServer
from dxlsim.servo import Response, Servo, TorqueOnError

__all__ = ["Bus", "Reply", "baud_code", "read_doll", "Device", "RawDevice", "Faults", "Packet", "Rejected",
           "StreamParser", "encode", "encode_status", "PtyServer", "Response", "Servo", "TorqueOnError"]
