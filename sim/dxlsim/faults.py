"""Seeded fault injection on the bus.

Every random fault draws from one ``random.Random(seed)``, so a test that sets
the seed sees the same bytes every run.  Kinds (names as the control
channel's ``fault KIND ARGS`` uses them):

- ``corrupt FRACTION [SEED] [DIRECTION]``: flip one random bit in each byte with
  probability FRACTION; DIRECTION ``tx`` (replies, default), ``rx``
  (instructions on their way to the devices) or ``both``.
- ``drop FRACTION [SEED]``: a reply is lost with probability FRACTION.
- ``delay SECONDS [FRACTION] [SEED]``: a reply comes SECONDS late (with probability FRACTION, default 1);
  the replies after it in the same exchange keep their own times but cannot overtake it, so the
  delays do not add up.  The pty thread is busy meanwhile: a reply later than the host's timeout
  arrives during the host's next exchange, ahead of that exchange's own reply.
- ``missing ID``: that servo is unpowered: silent, ignores everything.
- ``model ID NUMBER``: that servo reports Model Number NUMBER (ping and reads).
- ``position ID TICKS [COUNT]``: that servo's next COUNT (default 1) replies carrying Present
  Position report TICKS, with a valid CRC: position bytes gone wrong where no check sees it.
- ``duplicate ID OTHER``: servo OTHER's ID is set to ID, so two servos answer as ID.
- ``hwerror ID [BITS]``: hardware error BITS (default 0x20, overload) on that servo:
  alert bit, torque off, held until reboot.
- ``supply VOLTS [OHMS]``: the shared supply gives VOLTS through OHMS (default: as
  before; ``dxlsim/data/supply.toml``): Present Input Voltage follows.
- ``clear``: the random faults off (the supply as in its data file, missing servos are powered again,
  model numbers and positions restored; IDs and latched hardware errors stay as the bus made them).
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field


@dataclass
class Faults:
    """The bus's random faults (the per-servo ones live on the servos; see :meth:`Bus.fault`)."""

    seed: int = 0
    corrupt_tx: float = 0.0
    corrupt_rx: float = 0.0
    drop: float = 0.0
    delay_s: float = 0.0
    delay_fraction: float = 0.0
    rng: random.Random = field(default_factory=random.Random, repr=False)

    def __post_init__(self):
        self.rng.seed(self.seed)

    def reseed(self, seed: int) -> None:
        self.seed = seed
        self.rng.seed(seed)

    def clear(self) -> None:
        self.corrupt_tx = self.corrupt_rx = self.drop = self.delay_s = self.delay_fraction = 0.0

    @property
    def active(self) -> bool:
        return bool(self.corrupt_tx or self.corrupt_rx or self.drop or self.delay_s)

    def corrupt(self, data: bytes, fraction: float) -> bytes:
        if not fraction or not data:
            return data
        out = bytearray(data)
        rng = self.rng
        for i in range(len(out)):
            if rng.random() < fraction:
                out[i] ^= 1 << rng.randrange(8)
        return bytes(out)

    def on_reply(self, data: bytes) -> tuple[bytes | None, float]:
        """(bytes to send or None if dropped, extra delay in s) for one reply."""
        if self.drop and self.rng.random() < self.drop:
            return None, 0.0
        extra = self.delay_s if self.delay_s and self.rng.random() < (self.delay_fraction or 1.0) else 0.0
        return self.corrupt(data, self.corrupt_tx), extra
