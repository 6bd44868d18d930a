"""Servo-model facts: the one table, ``data/dynamixel.toml``, that the host and the simulator read.

Per model (the file's header says what each field means): its Model Number,
ticks per turn, where RAM starts, whether it has current control and its
unit, the settings the host drives it with, and its control-table items.
The simulator (dxlsim) reads the same table through :func:`table`, so a fact
lives in one place. ``$DESSIN_SERVO_MODELS`` names another file to read
instead (the recipe's test adds a model to a copy).

Only the standard library is imported here: ``dessin --help`` and the
simulator stay light.
"""

from __future__ import annotations

import functools
import os
import tomllib
from dataclasses import dataclass
from importlib import resources

from dessin.errors import UserError

ENV = "DESSIN_SERVO_MODELS"


def source() -> str | None:
    """The file read: ``$DESSIN_SERVO_MODELS``, or None for the shipped one (a cache key)."""
    return os.environ.get(ENV) or None


def table() -> dict:
    """The whole parsed file: ``[protocol]`` and ``[model.NAME]``."""
    return _table(source())


@functools.cache
def _table(path: str | None) -> dict:
    """The shipped file (``path`` None) or the one ``$DESSIN_SERVO_MODELS`` names."""
    if path is None:
        return tomllib.loads(resources.files("dessin").joinpath("data/dynamixel.toml").read_text(encoding="utf-8"))
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise UserError(f"cannot read the servo models ({e.strerror}); fix ${ENV} or unset it", where=path) from None
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"not valid TOML ({e}); fix it or unset ${ENV}", where=path) from None


def snake(name: str) -> str:
    """The host's name of an item: "Present Position" -> "present_position"."""
    return name.lower().replace(" ", "_")


@dataclass(frozen=True)
class Model:
    """One device model as the host sees it."""

    name: str
    number: int
    ram_start: int
    items: dict[str, tuple[int, int]]  # snake_case name -> (address, size)
    ticks_per_turn: int | None  # None: not a servo (the button board)
    current_unit_ma: float | None  # None: no current control
    drive: dict
    no_load_speed_rpm: float | None = None  # the datasheet's (physics): how fast a reading can change

    @property
    def current_control(self) -> bool:
        return self.current_unit_ma is not None

    def current_units(self, ma: float) -> int:
        """mA -> the value of Goal Current (current control only)."""
        return round(ma / self.current_unit_ma)

    def current_ma(self, units: int) -> int:
        """Present Current's value -> mA, to the nearest (current control only)."""
        return round(units * self.current_unit_ma)

    def item(self, name: str) -> tuple[int, int]:
        try:
            return self.items[name]
        except KeyError:
            raise KeyError(f"{self.name} has no control-table item {name!r}") from None

    def has(self, name: str) -> bool:
        return name in self.items

    def in_eeprom(self, name: str) -> bool:
        """Whether an item lies in the EEPROM area (kept through power-off; torque off to write)."""
        return self.item(name)[0] < self.ram_start


def model(name: str) -> Model:
    """A model by name ("XL330-M288", "button")."""
    return _model(name, source())


@functools.cache
def _model(name: str, path: str | None) -> Model:
    spec = _table(path)["model"][name]
    return Model(
        name=name,
        number=int(spec["number"]),
        ram_start=int(spec["ram_start"]),
        items={snake(i["name"]): (int(i["address"]), int(i["size"])) for i in spec["items"]},
        ticks_per_turn=spec.get("ticks_per_turn"),
        current_unit_ma=spec.get("current_unit_ma"),
        drive=dict(spec.get("drive", {})),
        no_load_speed_rpm=spec.get("physics", {}).get("no_load_speed_rpm"),
    )


def servo_names() -> list[str]:
    """The servo models a doll file may name (those with ticks: not the button board)."""
    return [name for name, spec in table()["model"].items() if "ticks_per_turn" in spec]


def model_name(number: int) -> str:
    for name, spec in table()["model"].items():
        if spec["number"] == number:
            return name
    return f"model {number}"


def a_model(number: int) -> str:
    """The model's name after its article: "an XL430-W250" (said ex-el), "a model 1234"."""
    return with_article(model_name(number))


def with_article(name: str) -> str:
    """"an" before a vowel sound: a vowel, or a capital letter whose name starts with one (X: ex)."""
    vowel = name[0] in "aeiouAEIOU" or name[:2].isupper() and name[0] in "FHLMNRSX"
    return f"{'an' if vowel else 'a'} {name}"


def protocol() -> dict:
    """The vendor's facts shared by every model: status errors, hardware error bits, baud codes, ..."""
    return table()["protocol"]


def baud_rates() -> list[int]:
    """The rates dessin scans and a doll file may name."""
    return [int(b) for b in protocol()["dessin_baud_rates"]]


def baud_code(baud: int) -> int:
    """The Baud Rate item's value for ``baud`` bits per second."""
    return next(int(code) for code, rate in protocol()["baud_codes"].items() if rate == baud)
