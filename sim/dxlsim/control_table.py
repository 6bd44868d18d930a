"""Control tables as data: the servo models' table the host reads too (``dessin/data/dynamixel.toml``).

The facts of a servo model live in one file, read through
:func:`dessin.servo_models.table` (which honours ``$DESSIN_SERVO_MODELS``).
A :class:`ControlTable` is the definition of a model's table (items with
address, size, area, access, default and range; the area is EEPROM below the
model's ``ram_start``, Model Number's default is its ``number``); :class:`Memory` is one servo's
bytes of that table.  Multi-byte items are little-endian; signed items are two's
complement.  Addresses that no item covers read as 0 and refuse writes.

Write checks follow the e-manual's error numbers, in this order: a write
reaching past the table's end -> Data Range; covering an undefined byte or a
read-only item -> Access; starting or ending inside an item -> Data Length;
touching EEPROM while Torque Enable is 1 -> Access; a value outside the item's
range (or not one of its ``values``) -> Data Range; beyond the item named by
``limit`` (e.g. Goal Current vs Current Limit) -> Data Limit.  A write is all or
nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from dessin import servo_models
from dxlsim import packet as P

TORQUE_ENABLE_ADDRESS = 64


@dataclass(frozen=True)
class Item:
    name: str
    address: int
    size: int
    area: str  # "EEPROM" or "RAM"
    access: str  # "R" or "RW"
    default: int = 0
    min: int | None = None
    max: int | None = None
    values: tuple[int, ...] | None = None
    limit: str | None = None
    signed: bool = False
    volatile: bool = False

    @property
    def writable(self) -> bool:
        return "W" in self.access

    def decode(self, raw: bytes) -> int:
        return int.from_bytes(raw, "little", signed=self.signed)

    def encode(self, value: int) -> bytes:
        if self.signed:
            value = ((value + (1 << (8 * self.size - 1))) % (1 << (8 * self.size))) - (1 << (8 * self.size - 1))
        else:
            value %= 1 << (8 * self.size)
        return int(value).to_bytes(self.size, "little", signed=self.signed)

    def check_range(self, value: int) -> bool:
        if self.values is not None:
            return value in self.values
        return (self.min is None or value >= self.min) and (self.max is None or value <= self.max)


class ControlTable:
    """One model's table: items by name and by address, defaults, physics constants."""

    def __init__(self, model: str, spec: dict, baud_codes: dict):
        self.model = model
        self.model_number: int = spec["number"]
        self.ticks_per_turn: int = spec["ticks_per_turn"]
        self.current_unit_ma: float | None = spec.get("current_unit_ma")  # None: no current control
        self.physics: dict = spec.get("physics", {})
        items = [_item(d, spec) for d in spec["items"]]
        ind = spec.get("indirect")
        # (first Indirect Address, first Indirect Data, count): Indirect Data k reads and writes
        # the byte at the address held in Indirect Address k (any item from 64 up).
        self.indirect: tuple[int, int, int] | None = None
        if ind:
            a0, d0, n = ind["address_start"], ind["data_start"], ind["count"]
            self.indirect = (a0, d0, n)
            for k in range(n):
                items.append(Item(f"Indirect Address {k + 1}", a0 + 2 * k, 2, "RAM", "RW", d0 + k, 64, d0 - 1))
                items.append(Item(f"Indirect Data {k + 1}", d0 + k, 1, "RAM", "RW", 0, 0, 255))
        self.items = tuple(sorted(items, key=lambda i: i.address))
        self.by_name = {i.name: i for i in self.items}
        self.volatile = tuple(i for i in self.items if i.volatile)
        self.size = max(i.address + i.size for i in self.items)
        self._owner: list[Item | None] = [None] * self.size
        for item in self.items:
            for a in range(item.address, item.address + item.size):
                if self._owner[a] is not None:
                    raise ValueError(f"{self.model}: {item.name} overlaps {self._owner[a].name}")
                self._owner[a] = item
        baud = self.by_name["Baud Rate"]
        self.baud_codes = {int(k): v for k, v in baud_codes.items() if baud.check_range(int(k))}

    @classmethod
    def load(cls, model: str) -> "ControlTable":
        """The table of a servo model ("XL330-M288", "XL430-W250", ...) from the servo models' table."""
        return _load(model, servo_models.source())

    def __contains__(self, name: str) -> bool:
        return name in self.by_name

    def item(self, name: str) -> Item:
        return self.by_name[name]

    def owner(self, address: int) -> Item | None:
        return self._owner[address] if 0 <= address < self.size else None

    def defaults(self) -> bytearray:
        mem = bytearray(self.size)
        for item in self.items:
            mem[item.address:item.address + item.size] = item.encode(item.default)
        return mem

    def items_in(self, address: int, length: int) -> tuple[int, list[Item]]:
        """Structural check of a write of ``length`` bytes at ``address``.

        Returns (error number or 0, the items covered, in address order).
        """
        if length <= 0:
            return P.ERR_DATA_LENGTH, []
        if address + length > self.size:
            return P.ERR_DATA_RANGE, []
        covered: list[Item] = []
        a = address
        while a < address + length:
            item = self._owner[a]
            if item is None or not item.writable:
                return P.ERR_ACCESS, []
            if item.address != a or item.address + item.size > address + length:
                return P.ERR_DATA_LENGTH, []
            covered.append(item)
            a += item.size
        return 0, covered


def _item(d: dict, spec: dict) -> Item:
    fields = {k: (tuple(v) if k == "values" else v) for k, v in d.items()}
    fields["area"] = "EEPROM" if d["address"] < spec["ram_start"] else "RAM"
    if d["name"] == "Model Number":
        fields["default"] = spec["number"]
    return Item(**fields)


@cache
def _load(model: str, source: str | None) -> ControlTable:
    """One table per model and file (``source``: which servo models' file)."""
    servos = servo_models.servo_names()
    if model not in servos:
        raise ValueError(f"unknown servo model {model!r}; known: {', '.join(servos)}")
    table = servo_models.table()
    return ControlTable(model, table["model"][model], table["protocol"]["baud_codes"])


class Memory:
    """One device's bytes of a :class:`ControlTable`, with typed access by item name."""

    def __init__(self, table: ControlTable):
        self.table = table
        self.bytes = table.defaults()

    def get(self, name: str) -> int:
        item = self.table.by_name[name]
        return item.decode(self.bytes[item.address:item.address + item.size])

    def set(self, name: str, value: int) -> None:
        item = self.table.by_name[name]
        self.bytes[item.address:item.address + item.size] = item.encode(value)

    def has(self, name: str) -> bool:
        return name in self.table.by_name

    def check_write(self, address: int, data: bytes) -> tuple[int, list[tuple[Item, int]]]:
        """Validate a write; returns (error number or 0, [(item, new value)])."""
        err, items = self.table.items_in(address, len(data))
        if err:
            return err, []
        torque_on = self.bytes[TORQUE_ENABLE_ADDRESS] != 0
        changes = []
        for item in items:
            if item.area == "EEPROM" and torque_on:
                return P.ERR_ACCESS, []
            off = item.address - address
            value = item.decode(bytes(data[off:off + item.size]))
            if not item.check_range(value):
                return P.ERR_DATA_RANGE, []
            changes.append((item, value))
        for item, value in changes:
            if item.limit and item.limit in self.table.by_name:
                bound = self._value_after(item.limit, changes)
                if abs(value) > bound:
                    return P.ERR_DATA_LIMIT, []
        return 0, changes

    def _value_after(self, name: str, changes: list[tuple[Item, int]]) -> int:
        for item, value in changes:
            if item.name == name:
                return value
        return self.get(name)

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """(error, data): reading past the end of the table is Data Range; gaps read 0."""
        if length <= 0:
            return P.ERR_DATA_LENGTH, b""
        if address + length > self.table.size:
            return P.ERR_DATA_RANGE, b""
        return 0, bytes(self.bytes[address:address + length])
