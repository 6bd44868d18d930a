"""Setting up a doll's devices from the box: `dessin setup`.

Servos ship as ID 1 at 57600 bps with a 500 us Return Delay Time, so 26 of
them cannot share a bus until each has its own ID. The walk takes the doll
file's devices in order (servos, then the button board). A device that
already answers at its ID and the doll's baud rate with the right model is
recognised (and its settings put right if they differ), so a walk stopped
half-way goes on where it stopped. Every other device is asked for by name:
the user connects it, alone among the devices not yet set up; it is found at
any ID and baud rate by broadcast pings; if none or more than one new device
answers, or the wrong model, nothing is written and the user is asked again.
Then its EEPROM gets the doll's settings (Return Delay Time, and for a servo
the operating mode, drive mode, Homing Offset and the Position Limits the
doll file implies), its ID and last its baud rate; every item is read back
at the new ID and rate before the walk goes on. Each write is announced
before it is made: a new device's, after the Enter that says it is
connected; a device already set up whose settings differ, only after a
[y/N] or --yes, as before driving (with no terminal nothing is written).
Before any write, a new device proves it is alone on its ID (:func:`proof`).
"""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass
from importlib import resources

from dessin import servo_models
from dessin.doll.bus import Bus, DollFault, item, model_name
from dessin.servo_models import a_model, with_article
from dessin.doll.calibration import file_position_limits
from dessin.doll.description import Doll
from dessin.doll.drive_settings import EepromChange, grouped
from dessin.errors import UserError


MOVE_TRIES = 5  # writes of the ID or the baud rate, each followed by a look where the device should be
PROOF_TRIES = 6  # pings (and reads) of a new device before any write: two colliding ones pass all 6 once in 10^9


@functools.cache
def rules() -> dict:
    """data/bringup.toml."""
    return tomllib.loads(resources.files("dessin").joinpath("data/bringup.toml").read_text(encoding="utf-8"))


def baud_rates(first: int) -> list[int]:
    """Every baud rate a device can be set to, ``first`` first."""
    rates = servo_models.baud_rates()
    return [first] + [r for r in rates if r != first]


def baud_code(baud: int) -> int:
    return servo_models.baud_code(baud)


def search_wait_s(baud: int) -> float:
    """How long a broadcast Ping at ``baud`` waits for the last of 253 IDs to answer."""
    r = rules()["search"]
    return 253 * (r["status_bytes"] * 10 / baud + r["max_return_delay_s"]) + r["margin_s"]


@dataclass(frozen=True)
class Device:
    """One device of the doll file as setup sees it."""

    id: int
    model: str  # control-table model: "XL330-M288", ..., "button"
    label: str  # "servo 18 (knee_l, Y)", "button board 100"
    settings: tuple[tuple[str, int], ...]  # (item, value) to hold besides ID and baud rate

    @property
    def model_number(self) -> int:
        return servo_models.model(self.model).number


def devices(doll: Doll) -> list[Device]:
    """The doll's devices in setup order, each with the EEPROM settings it must hold."""
    time_bit = servo_models.protocol()["time_based_bit"]
    delay = int(rules()["setup"]["return_delay_time"])
    out = []
    for s, lim in zip(doll.servos, file_position_limits(doll)):
        settings = [("return_delay_time", delay), ("operating_mode", int(servo_models.model(s.model).drive["operating_mode"])),
                    ("drive_mode", time_bit), ("homing_offset", 0)]
        if lim is not None:
            settings += [("min_position_limit", lim[0]), ("max_position_limit", lim[1])]
        out.append(Device(s.id, s.model, s.label, tuple(settings)))
    if doll.button_id is not None:
        out.append(Device(doll.button_id, "button", doll.label(doll.button_id), (("return_delay_time", delay),)))
    return out


def read_item(bus: Bus, dxl_id: int, model: str, name: str) -> int:
    address, size = item(model, name)
    return bus.read(dxl_id, address, size, signed=name == "homing_offset")


def differences(bus: Bus, dxl_id: int, dev: Device) -> list[tuple[str, int, int]]:
    """(item, value now, value wanted) of the settings ``dev`` does not hold yet."""
    return [(name, now, want) for name, want in dev.settings
            if (now := read_item(bus, dxl_id, dev.model, name)) != want]


@dataclass(frozen=True)
class Found:
    baud: int
    id: int
    model_number: int

    def __str__(self) -> str:
        return f"{model_name(self.model_number)} as ID {self.id} at {self.baud} bps"


def find_new(bus: Bus, doll_baud: int, known: set[tuple[int, int]]) -> tuple[list[Found], list[int]]:
    """Devices that answer at any baud rate and are not ``known`` ((baud, id) of those
    already set up); and the rates at which a reply came garbled (two devices on one ID)."""
    found, garbled = [], []
    for baud in baud_rates(doll_baud):
        bus.set_baud(baud)
        seen, bad = bus.broadcast_ping(search_wait_s(baud))
        found += [Found(baud, i, m) for i, m in seen.items() if (baud, i) not in known]
        if bad:
            garbled.append(baud)
    return found, garbled


def proof(bus: Bus, found: Found, model: str) -> str | None:
    """Whether exactly one device answers as ``found``, before anything is written: None if so,
    else "several" or "gone". Two devices on one ID start their replies apart (each on its own
    clock) and their bytes collide; only when they start within half a bit do two identical
    replies merge into one that passes its CRC, so :data:`PROOF_TRIES` pings and as many reads of
    Present Position (where they differ, the replies do) must each come back clean or not at
    all, and at least one clean. A lost reply is only lost; garbage or another model number is
    a second device; nothing at all, the device left the bus."""
    import dynamixel_sdk as sdk

    bus.set_baud(found.baud)
    position = item(model, "present_position") if servo_models.model(model).has("present_position") else None
    clean = 0
    for _ in range(PROOF_TRIES):
        bus.settle()
        number, result, _err = bus.ph.ping(bus.port, found.id)
        if result == sdk.COMM_RX_CORRUPT or result == sdk.COMM_SUCCESS and number != found.model_number:
            return "several"
        clean += result == sdk.COMM_SUCCESS
        if position is not None:
            _data, result, _err = bus.ph.readTxRx(bus.port, found.id, *position)
            if result == sdk.COMM_RX_CORRUPT:
                return "several"
        if result != sdk.COMM_SUCCESS:
            bus.recover()
    return None if clean else "gone"


def describe(changes: list[tuple[str, int, int]]) -> str:
    return ", ".join(f"{name.replace('_', ' ')} {old} -> {new}" for name, old, new in changes)


def configure(bus: Bus, found: Found, dev: Device, doll_baud: int, say) -> None:
    """Write ``dev``'s settings, ID and baud rate into the device ``found``, then read them back."""
    bus.set_baud(found.baud)
    changes = differences(bus, found.id, dev)
    if found.id != dev.id:
        changes.append(("id", found.id, dev.id))
    if found.baud != doll_baud:
        changes.append(("baud_rate", found.baud, doll_baud))
    if not changes:
        return
    say(f"{dev.label}: writing to its EEPROM: {describe(changes)}")
    if dev.model != "button":
        address, size = item(dev.model, "torque_enable")
        bus.write(found.id, address, size, 0)  # EEPROM is locked while torque is on
    target = found.id
    for name, _old, new in changes:  # ID and then baud rate last: each reply comes as the device was
        if name == "id":
            _write_then_find(bus, dev, target, name, new, new, found.baud)
            target = new
        elif name == "baud_rate":
            _write_then_find(bus, dev, target, name, baud_code(new), target, new)
        else:
            address, size = item(dev.model, name)
            bus.write(target, address, size, new)
    bus.set_baud(doll_baud)
    left = differences(bus, dev.id, dev)
    if left:
        raise DollFault(f"{dev.label}: read back {describe(left)} after writing; run `dessin setup` again")


def _write_then_find(bus: Bus, dev: Device, dxl_id: int, name: str, value: int, then_id: int, then_baud: int) -> None:
    """Write the ID or the baud rate. Its status reply may be lost although the write took,
    and then the device no longer answers where it was: look for it where it should be
    before writing again."""
    address, size = item(dev.model, name)
    here = bus.baud_rate
    for _ in range(MOVE_TRIES):
        try:
            bus.write(dxl_id, address, size, value, tries=2)
            return
        except DollFault:
            bus.set_baud(then_baud)
            if bus.ping(then_id, tries=3) == dev.model_number:
                return
            bus.set_baud(here)
    raise DollFault(f"{dev.label}: writing its {name.replace('_', ' ')} did not take; run `dessin setup` again")


def recognise(bus: Bus, doll: Doll, devs: list[Device], say, confirm) -> set[tuple[int, int]]:
    """(baud, id) of the devices already at their ID and the doll's rate with their model
    (one broadcast Ping). Where their settings differ from the doll file's they are put right
    only if ``confirm(changes)`` (a list of :class:`EepromChange`) says yes, as before driving
    (``drive_settings``); otherwise a :class:`UserError` names them and nothing is written."""
    bus.set_baud(doll.baud_rate)
    seen, _garbled = bus.broadcast_ping(search_wait_s(doll.baud_rate))
    present = [dev for dev in devs if seen.get(dev.id) == dev.model_number]
    changes = [EepromChange(dev.id, dev.label, name, now, want)
               for dev in present for name, now, want in differences(bus, dev.id, dev)]
    if changes and not confirm(changes):
        raise UserError(f"EEPROM settings of servos already set up differ from the doll file: {grouped(changes)}. "
                        "Nothing was written; run `dessin setup` at a terminal to confirm them, or pass --yes")
    for dev in present:
        known_at = Found(doll.baud_rate, dev.id, dev.model_number)
        configure(bus, known_at, dev, doll.baud_rate, say)
    return {(doll.baud_rate, dev.id) for dev in present}


def set_up(bus: Bus, doll: Doll, ask, say, confirm) -> int:
    """The walk; ``ask(line)`` shows a request and returns False when the user is gone
    (end of input), ``say(line)`` reports, ``confirm(changes)`` answers for the EEPROM changes
    of devices already set up (see :func:`recognise`); a new device's are confirmed by the Enter
    that says it is connected, and shown before they are written. Returns how many devices were
    set up now."""
    devs = devices(doll)
    known = recognise(bus, doll, devs, say, confirm)
    done_now = 0
    for k, dev in enumerate(devs, 1):
        if (doll.baud_rate, dev.id) in known:
            say(f"[{k}/{len(devs)}] {dev.label}: already set up (ID {dev.id}, {doll.baud_rate} bps)")
            continue
        aside = None  # a device set up before that the user took off the bus: the new one has its ID
        while True:
            kind = "" if dev.model == "button" else f" ({dev.model})"
            if not ask(f"[{k}/{len(devs)}] connect {dev.label}{kind} to the bus, "
                       f"powered, as the only device not yet set up; then press Enter"):
                raise EOFError(f"{dev.label} was not set up")
            found, garbled = find_new(bus, doll.baud_rate, known - {(doll.baud_rate, aside.id)} if aside else known)
            problem = _refusal(dev, found, garbled)
            if problem and not found and set(garbled) <= {doll.baud_rate} and aside is None:  # at a taken ID?
                aside = twin(bus, doll.baud_rate, [d for d in devs if (doll.baud_rate, d.id) in known])
                problem = _twin_refusal(dev, aside) or problem
            if problem is None:
                problem = _unproven(dev, found[0], proof(bus, found[0], dev.model))
            if problem is None:
                break
            say(problem)
        configure(bus, found[0], dev, doll.baud_rate, say)
        known.add((doll.baud_rate, dev.id))
        done_now += 1
        say(f"[{k}/{len(devs)}] {dev.label}: set up (ID {dev.id}, {doll.baud_rate} bps), read back")
        if aside:
            _put_back(bus, aside, ask)
    return done_now


def twin(bus: Bus, baud: int, set_up_devs: list[Device]) -> Device | None:
    """The device set up before whose ID a new device has too (its replies now come garbled; a
    broadcast ping does not show it, the SDK skips the garbage between the other replies): a
    servo taken from another doll, or re-IDed by hand."""
    import dynamixel_sdk as sdk

    bus.set_baud(baud)
    for dev in set_up_devs:
        for _ in range(PROOF_TRIES):
            bus.settle()
            if bus.ph.ping(bus.port, dev.id)[1] == sdk.COMM_RX_CORRUPT:
                return dev
    return None


def _twin_refusal(dev: Device, aside: Device | None) -> str | None:
    if aside is None:
        return None
    return (f"the device you connected answers as ID {aside.id}, the ID of {aside.label}, set up before: unplug "
            f"{aside.label} for a moment, leave the new one connected, and press Enter: setup gives the new one "
            f"ID {dev.id}; nothing was written")


def _put_back(bus: Bus, dev: Device, ask) -> None:
    """Ask for ``dev`` (taken off for its twin's re-ID) until it answers at its ID again."""
    while True:
        if not ask(f"connect {dev.label} again (it keeps ID {dev.id}); then press Enter"):
            raise EOFError(f"{dev.label} was not connected again")
        if bus.ping(dev.id, tries=3) == dev.model_number:
            return


def _unproven(dev: Device, found: Found, verdict: str | None) -> str | None:
    """What to do when :func:`proof` finds other than one device (None: it found one)."""
    if verdict == "several":
        return (f"more than one device answers as ID {found.id} at {found.baud} bps (their replies collide): "
                f"unplug one of the servos you just connected, leave {dev.label} alone on the bus among the "
                f"new ones, and press Enter again; nothing was written")
    if verdict == "gone":
        return (f"{dev.label} answered as ID {found.id} at {found.baud} bps, then stopped answering: it was "
                f"unplugged or lost its power; connect it again and press Enter; nothing was written")
    return None


def _refusal(dev: Device, found: list[Found], garbled: list[int]) -> str | None:
    """Why the search result cannot be set up as ``dev`` (None: it can)."""
    if garbled:
        return (f"garbled replies at {', '.join(map(str, garbled))} bps: two devices share an ID there; "
                f"unplug one of the servos you just connected, leave {dev.label} alone among the new ones, "
                f"and press Enter again; nothing was written")
    if not found:
        return (f"nothing new answers at any baud rate: check {dev.label}'s cable and the power, "
                f"then press Enter again")
    if len(found) > 1:
        return (f"{len(found)} new devices answer ({'; '.join(map(str, found))}): connect only {dev.label} "
                f"and press Enter again; nothing was written")
    if found[0].model_number != dev.model_number:
        return (f"found {with_article(str(found[0]))}, but {dev.label} is {a_model(dev.model_number)}: connect the right one; "
                f"nothing was written")
    return None
